"""Linkage geometry and forward kinematics of the tool point.

Frames: base frame z up, x along the crane's rest direction; the slew column turns by the
slew angle theta_s about z. In the column's vertical plane the main hinge sits at radius
``r0`` and height ``h0``; the main boom's elevation above horizontal is ``alpha1``, the
knuckle boom's absolute angle is ``alpha2 = alpha1 + q_k`` (q_k < 0: folded down).

Each cylinder drives its joint through a linkage, modelled as an equivalent pin triangle
with the pins at distances ``a`` and ``b`` from the joint: ``x^2 = a^2 + b^2 - 2ab cos(phi)``,
joint angle ``q = phi - phi0``. The effective torque arm of eq 2 is ``r = dx/dq = ab sin(phi)/x``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from kbcrane_base.jit import jit

if TYPE_CHECKING:
    from kbcrane_sim.sim_params import SimParams


@jit(inline=True)
def linkage_angle(x: float, a: float, b: float, phi0: float) -> tuple[float, float]:
    """Joint angle [rad] and dq/dx [rad/m] (1 / torque arm) for cylinder length ``x`` [m]."""
    c = (a * a + b * b - x * x) / (2.0 * a * b)
    if c > 1.0:
        c = 1.0
    elif c < -1.0:
        c = -1.0
    phi = math.acos(c)
    s = math.sin(phi)
    if s < 1e-6:
        s = 1e-6  # the triangle is never flat inside the stops (validated); guard only
    return phi - phi0, x / (a * b * s)


@jit(inline=True)
def linkage_trig(x: float, a: float, b: float) -> tuple[float, float, float]:
    """cos(phi), sin(phi) and dq/dx [rad/m] of the pin triangle, without trigonometric calls.

    phi is in [0, pi], so sin(phi) = sqrt(1 - cos^2(phi)); the joint angle's cosine and sine
    follow from those of ``phi0`` (mechanics.actuator_dynamics), which keeps the per-step
    kernel free of acos/sin/cos.
    """
    c = (a * a + b * b - x * x) / (2.0 * a * b)
    if c > 1.0:
        c = 1.0
    elif c < -1.0:
        c = -1.0
    s = math.sqrt(1.0 - c * c)
    if s < 1e-6:
        s = 1e-6  # the triangle is never flat inside the stops (validated); guard only
    return c, s, x / (a * b * s)


@jit(inline=True)
def linkage_length(q: float, a: float, b: float, phi0: float) -> float:
    """Cylinder length [m] for joint angle ``q`` [rad] (inverse of :func:`linkage_angle`)."""
    phi = q + phi0
    return math.sqrt(a * a + b * b - 2.0 * a * b * math.cos(phi))


def joint_angles(params: "SimParams", x: ArrayLike) -> np.ndarray:
    """Joint angles (theta_s, alpha1, q_k) [rad] for actuator positions ``x`` (..., 3)."""
    x = np.asarray(x, dtype=float)
    am, bm, pm = params.main_linkage
    ak, bk, pk = params.knuckle_linkage
    cm = np.clip((am * am + bm * bm - x[..., 1] ** 2) / (2 * am * bm), -1.0, 1.0)
    ck = np.clip((ak * ak + bk * bk - x[..., 2] ** 2) / (2 * ak * bk), -1.0, 1.0)
    return np.stack([x[..., 0], np.arccos(cm) - pm, np.arccos(ck) - pk], axis=-1)


def tool_point(params: "SimParams", x: ArrayLike) -> np.ndarray:
    """Tool point (x, y, z) [m] in the base frame for actuator positions ``x`` (..., 3)."""
    q = joint_angles(params, x)
    a1 = q[..., 1]
    a2 = a1 + q[..., 2]
    l1 = params.main_boom_length
    l2 = params.knuckle_boom_length
    r = params.main_hinge_offset + l1 * np.cos(a1) + l2 * np.cos(a2)
    z = params.main_hinge_height + l1 * np.sin(a1) + l2 * np.sin(a2)
    return np.stack([r * np.cos(q[..., 0]), r * np.sin(q[..., 0]), z], axis=-1)

"""Rigid-body mechanics in actuator space: inertia, gravity load, natural frequencies.

The main and knuckle booms are a two-link arm in the slew column's vertical plane (paper
eq 1 with the linkage of eq 2). With J = diag(dq/dx) from the linkage triangles the
actuator-space equation is ``J M(q) J x'' + J G(q) = F_c`` (F_c of eq 3). Coriolis,
centripetal and the dJ/dt terms are left out: the paper notes that crane accelerations and
speeds make them small beside gravity (Section 2.1; at 0.1 rad/s slew the centripetal
acceleration at 4 m reach is 0.04 m/s^2, 0.4 % of g). The slew sees the column's inertia
plus the booms' (and payload's) inertia about the vertical axis, which changes with reach.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from kbcrane_base.jit import jit
from kbcrane_sim.kinematics import linkage_trig
from kbcrane_sim.layout import (
    C_C1,
    C_C2,
    C_G,
    C_I1,
    C_I2,
    C_I_COLUMN,
    C_KNUCKLE_A,
    C_KNUCKLE_B,
    C_KNUCKLE_COS0,
    C_KNUCKLE_SIN0,
    C_L1,
    C_L2,
    C_M1,
    C_M2,
    C_MAIN_A,
    C_MAIN_B,
    C_MAIN_COS0,
    C_MAIN_SIN0,
    C_PAYLOAD,
    C_R0,
    C_ROPE_MASS,
)

if TYPE_CHECKING:
    from kbcrane_sim.sim_params import SimParams


@jit(inline=True)
def arm_dynamics(
    xm: float, xk: float, pc: np.ndarray
) -> tuple[float, float, float, float, float, float, float, float, float, float, float]:
    """:func:`actuator_dynamics` and :func:`arm_geometry` from one evaluation of the linkages
    (the kernel needs both when a payload hangs on the rope; unused results cost nothing once
    inlined).

    :param xm: main cylinder length [m].
    :param xk: knuckle cylinder length [m].
    :param pc: the crane's packed parameters (layout ``C_*``).
    :returns: ``(m11, m12, m22, g1, g2, i_slew, r, dr/dx_m, dr/dx_k, dz/dx_m, dz/dx_k)``.
    """
    c1p, s1p, j1 = linkage_trig(xm, pc[C_MAIN_A], pc[C_MAIN_B])
    c2p, s2p, j2 = linkage_trig(xk, pc[C_KNUCKLE_A], pc[C_KNUCKLE_B])
    # alpha1 = phi1 - phi0_main, q2 = phi2 - phi0_knuckle, alpha2 = alpha1 + q2.
    ca1 = c1p * pc[C_MAIN_COS0] + s1p * pc[C_MAIN_SIN0]
    sa1 = s1p * pc[C_MAIN_COS0] - c1p * pc[C_MAIN_SIN0]
    cq2 = c2p * pc[C_KNUCKLE_COS0] + s2p * pc[C_KNUCKLE_SIN0]
    sq2 = s2p * pc[C_KNUCKLE_COS0] - c2p * pc[C_KNUCKLE_SIN0]
    ca2 = ca1 * cq2 - sa1 * sq2
    m1 = pc[C_M1]
    l1 = pc[C_L1]
    c1 = pc[C_C1]
    m2 = pc[C_M2]
    l2 = pc[C_L2]
    c2 = pc[C_C2]
    mp = pc[C_PAYLOAD]
    i1h = pc[C_I1]
    i2h = pc[C_I2]
    # Two-link arm, inertias about the hinges (I_h = I_cog + m c^2), payload a point mass.
    m11q = i1h + i2h + m2 * l1 * l1 + 2.0 * m2 * l1 * c2 * cq2 + mp * (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * cq2)
    m12q = i2h + m2 * l1 * c2 * cq2 + mp * (l2 * l2 + l1 * l2 * cq2)
    m22q = i2h + mp * l2 * l2
    g = pc[C_G]
    g2q = g * (m2 * c2 + mp * l2) * ca2
    g1q = g * (m1 * c1 + (m2 + mp) * l1) * ca1 + g2q
    # Slew: column + each boom's mass at its centre's radius + its own inertia about a
    # vertical axis (slender boom: I_cog cos^2 of its angle) + payload at the tool radius.
    r0 = pc[C_R0]
    r1 = r0 + c1 * ca1
    rk = r0 + l1 * ca1
    r2 = rk + c2 * ca2
    rt = rk + l2 * ca2
    i_slew = (
        pc[C_I_COLUMN]
        + m1 * r1 * r1 + (i1h - m1 * c1 * c1) * ca1 * ca1
        + m2 * r2 * r2 + (i2h - m2 * c2 * c2) * ca2 * ca2
        + mp * rt * rt
    )
    sa2 = sa1 * cq2 + ca1 * sq2
    return (
        j1 * j1 * m11q, j1 * j2 * m12q, j2 * j2 * m22q, j1 * g1q, j2 * g2q, i_slew,
        rt, -j1 * (l1 * sa1 + l2 * sa2), -j2 * l2 * sa2, j1 * (l1 * ca1 + l2 * ca2), j2 * l2 * ca2,
    )


@jit(inline=True)
def actuator_dynamics(xm: float, xk: float, pc: np.ndarray) -> tuple[float, float, float, float, float, float]:
    """Actuator-space mass matrix of main/knuckle, their gravity forces and the slew inertia.

    :param xm: main cylinder length [m].
    :param xk: knuckle cylinder length [m].
    :param pc: the crane's packed parameters (layout ``C_*``).
    :returns: ``(m11, m12, m22, g1, g2, i_slew)``: [kg], [N] (force the cylinder must push
        to hold the load), [kg m^2]. A payload on a rope is not in them (see
        :func:`rope_hanging_terms` and the kernel's rope coupling).
    """
    m11, m12, m22, g1, g2, i_slew, _, _, _, _, _ = arm_dynamics(xm, xk, pc)
    return m11, m12, m22, g1, g2, i_slew


@jit(inline=True)
def arm_geometry(xm: float, xk: float, pc: np.ndarray) -> tuple[float, float, float, float, float]:
    """Tool point radius and its derivatives in the column plane, for the rope's coupling.

    :returns: ``(r, dr/dx_m, dr/dx_k, dz/dx_m, dz/dx_k)``: radius from the slew axis [m] and
        the tool point's radial / vertical motion per metre of main and knuckle cylinder [m/m].
        With alpha1 the main boom's elevation and alpha2 = alpha1 + q_k the knuckle boom's
        absolute angle: r = r0 + l1 cos(alpha1) + l2 cos(alpha2), z = h0 + l1 sin(alpha1) +
        l2 sin(alpha2), d(alpha1)/dx_m and d(q_k)/dx_k from the linkage (eq 2).
    """
    c1p, s1p, j1 = linkage_trig(xm, pc[C_MAIN_A], pc[C_MAIN_B])
    c2p, s2p, j2 = linkage_trig(xk, pc[C_KNUCKLE_A], pc[C_KNUCKLE_B])
    ca1 = c1p * pc[C_MAIN_COS0] + s1p * pc[C_MAIN_SIN0]
    sa1 = s1p * pc[C_MAIN_COS0] - c1p * pc[C_MAIN_SIN0]
    cq2 = c2p * pc[C_KNUCKLE_COS0] + s2p * pc[C_KNUCKLE_SIN0]
    sq2 = s2p * pc[C_KNUCKLE_COS0] - c2p * pc[C_KNUCKLE_SIN0]
    ca2 = ca1 * cq2 - sa1 * sq2
    sa2 = sa1 * cq2 + ca1 * sq2
    l1 = pc[C_L1]
    l2 = pc[C_L2]
    r = pc[C_R0] + l1 * ca1 + l2 * ca2
    return r, -j1 * (l1 * sa1 + l2 * sa2), -j2 * l2 * sa2, j1 * (l1 * ca1 + l2 * ca2), j2 * l2 * ca2


def rope_hanging_terms(xm: float, xk: float, pc: np.ndarray) -> tuple[float, float, float, float, float]:
    """What a payload hanging at rest on the rope adds to :func:`actuator_dynamics`.

    The rope pulls the tool point straight down with m g and carries the payload's inertia
    only along the rope (vertical): mass terms ``m dz/dx_i dz/dx_j`` and gravity forces
    ``m g dz/dx_i`` (the same load as a point mass at the tool point; zero without a rope).

    :returns: ``(dm11, dm12, dm22, dg1, dg2)`` [kg], [N].
    """
    m = pc[C_ROPE_MASS]
    if m == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    _, _, _, dz1, dz2 = arm_geometry(xm, xk, pc)
    g = pc[C_G]
    return m * dz1 * dz1, m * dz1 * dz2, m * dz2 * dz2, m * g * dz1, m * g * dz2


def pack_crane_geometry(params: "SimParams") -> np.ndarray:
    """The per-crane parameter row for one SimParams (see :mod:`kbcrane_sim.layout`)."""
    from kbcrane_sim.packing import pack_crane

    return pack_crane(params)


def mass_and_gravity(params: "SimParams", x: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Actuator-space mass matrix (3x3) and gravity force (3,) at actuator position ``x``.

    Units: [kg m^2] / [kg] blocks and [N m] / [N]; slew is decoupled (first row/column).
    A payload on a rope counts as hanging at rest (:func:`rope_hanging_terms`).
    """
    x = np.asarray(x, dtype=float)
    pc = pack_crane_geometry(params)
    m11, m12, m22, g1, g2, iz = actuator_dynamics(float(x[1]), float(x[2]), pc)
    # A payload on a rope (hanging at rest) instead of at the tool point.
    d11, d12, d22, dg1, dg2 = rope_hanging_terms(float(x[1]), float(x[2]), pc)
    m11, m12, m22, g1, g2 = m11 + d11, m12 + d12, m22 + d22, g1 + dg1, g2 + dg2
    mass = np.array([[iz, 0.0, 0.0], [0.0, m11, m12], [0.0, m12, m22]])
    return mass, np.array([0.0, g1, g2])


def chamber_volumes(params: "SimParams", x: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Chamber volumes V_a, V_b (3,) [m^3] at actuator position ``x`` (eqs 4-5)."""
    x = np.asarray(x, dtype=float)
    va = np.asarray(params.dead_volume_a) + np.asarray(params.area_out) * (x - np.asarray(params.stop_min))
    vb = np.asarray(params.dead_volume_b) + np.asarray(params.area_in) * (np.asarray(params.stop_max) - x)
    return va, vb


def hydraulic_stiffness(params: "SimParams", x: ArrayLike) -> np.ndarray:
    """Hydraulic spring rate per actuator with the valve closed [N m/rad, N/m, N/m].

    ``k = beta (A_a^2 / V_a + A_b^2 / V_b)`` (from eqs 3-6) over the chambers that are
    closed while holding: a chamber behind a counterbalance valve is trapped; one without
    is vented to tank through the neutral spool (motor spool) and adds no stiffness.
    """
    va, vb = chamber_volumes(params, x)
    aa = np.asarray(params.area_out)
    ab = np.asarray(params.area_in)
    side_a = np.asarray(params.cb_side_a, dtype=float)
    side_b = np.asarray(params.cb_side_b, dtype=float)
    return params.bulk_modulus * (side_a * aa**2 / va + side_b * ab**2 / vb)


def _coupled_modes(params: "SimParams", x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    mass, _ = mass_and_gravity(params, x)
    k = hydraulic_stiffness(params, x)
    m2 = mass[1:, 1:]
    # Symmetric form L^-1 K L^-T (M = L L^T) keeps the eigenproblem well conditioned.
    inv = np.linalg.inv(np.linalg.cholesky(m2))
    w2, vecs = np.linalg.eigh(inv @ np.diag(k[1:]) @ inv.T)
    modes = inv.T @ vecs  # columns: mass-normalised mode shapes in actuator coordinates
    return np.sqrt(w2), modes, m2, math.sqrt(k[0] / mass[0, 0])


def modal_frequencies(params: "SimParams", x: ArrayLike | None = None) -> np.ndarray:
    """Undamped natural frequencies with all valves closed [rad/s]: (slew, low, high).

    The slew is one degree of freedom, ``sqrt(k / I)``; main and knuckle are coupled
    through the arm's inertia: ``K phi = w^2 M phi`` in actuator space (K from
    :func:`hydraulic_stiffness`, M from :func:`mass_and_gravity`). ``x`` defaults to the
    initial position.
    """
    x = np.asarray(params.initial_position if x is None else x, dtype=float)
    w, _, _, w_slew = _coupled_modes(params, x)
    return np.array([w_slew, w[0], w[1]])


def natural_frequencies(params: "SimParams", x: ArrayLike | None = None) -> np.ndarray:
    """Natural frequency of each actuator (slew, main, knuckle) [rad/s], valves closed.

    Each of main and knuckle gets the coupled mode (:func:`modal_frequencies`) in which it
    carries the larger share of that mode's kinetic energy; the paper's Table 1 gives one
    (low) estimate per actuator in the same sense.
    """
    x = np.asarray(params.initial_position if x is None else x, dtype=float)
    w, modes, m2, w_slew = _coupled_modes(params, x)
    out = np.empty(3)
    out[0] = w_slew
    for i in (0, 1):
        share = [abs(modes[i, j] * (m2 @ modes[:, j])[i]) for j in (0, 1)]
        out[1 + i] = w[int(np.argmax(share))]
    return out


def locked_frequencies(params: "SimParams", x: ArrayLike | None = None) -> np.ndarray:
    """Per-actuator ``sqrt(k_i / M_ii)`` with the other actuators held rigid [rad/s]."""
    x = np.asarray(params.initial_position if x is None else x, dtype=float)
    mass, _ = mass_and_gravity(params, x)
    return np.sqrt(hydraulic_stiffness(params, x) / np.diag(mass))

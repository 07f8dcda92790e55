"""The crane's shape from its actuator positions: points of the column, booms, cylinders and payload.

Pure (numpy only; no rclpy, no foxglove). The geometry is the simulation's
(``kbcrane_sim.kinematics``): base frame z up, x along the crane's rest direction; the column
turns by the slew angle theta_s about z; in the column's vertical plane the main hinge is at
radius ``r0`` and height ``h0``, the main boom's elevation is ``alpha1``, the knuckle boom's
absolute angle ``alpha2 = alpha1 + q_k``.

The cylinders are drawn as the model's *equivalent pin triangles* (kbcrane_sim.kinematics: pins
at distances ``a`` and ``b`` from the joint, ``x^2 = a^2 + b^2 - 2ab cos(phi)``, ``q = phi - phi0``):

- main cylinder: one pin on the column at ``a`` from the main hinge, at the fixed angle
  ``-phi0`` (below the hinge, in front), the other on the main boom at ``b`` along it, so the angle
  between the two rays is ``alpha1 + phi0 = phi``;
- knuckle cylinder: one pin on the main boom at ``a`` from the knuckle hinge, at the angle
  ``alpha1 - phi0`` (fixed to the main boom), the other on the knuckle boom at ``b`` along it, so
  the angle between them is ``alpha2 - (alpha1 - phi0) = q_k + phi0 = phi``.

So a drawn cylinder is exactly as long as the measured one (a test checks it). The real linkage
(levers, the knuckle's link rods) is not modelled and not drawn.

The payload: with a rope (``rope_length`` > 0, the crane file's ``/**`` value) it hangs from the
tool point at the rope's angles from vertical that ``payload_state`` carries (the sim's pendulum,
or an inclinometer on the real hook): radial and tangential in the slew-fixed frame, each
``atan2(horizontal offset, depth below the tool point)``, as ``kbcrane_sim.plant.CraneSim.sway``
defines them. Without a rope a payload mass sits at the tool point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class CraneGeometry:
    """What the drawing needs of the crane, in m and rad (kbcrane_sim's SimParams names)."""

    main_hinge_offset: float  #: main hinge distance from the slew axis r0 [m]
    main_hinge_height: float  #: main hinge height h0 above the base frame [m]
    main_boom_length: float  #: main hinge to knuckle hinge [m]
    knuckle_boom_length: float  #: knuckle hinge to tool point [m]
    main_linkage: tuple[float, float, float]  #: (a, b, phi0) [m, m, rad]
    knuckle_linkage: tuple[float, float, float]
    payload_mass: float = 0.0  #: [kg]; > 0 draws the payload
    rope_length: float = 0.0  #: tool point to payload [m]; 0: the payload at the tool point

    @classmethod
    def from_sim_params(cls, params: Any, rope_length: float | None = None) -> CraneGeometry:
        """From a ``kbcrane_sim.sim_params.SimParams``; ``rope_length`` None: the params' own."""
        return cls(
            main_hinge_offset=float(params.main_hinge_offset),
            main_hinge_height=float(params.main_hinge_height),
            main_boom_length=float(params.main_boom_length),
            knuckle_boom_length=float(params.knuckle_boom_length),
            main_linkage=tuple(float(v) for v in params.main_linkage),  # type: ignore[arg-type]
            knuckle_linkage=tuple(float(v) for v in params.knuckle_linkage),  # type: ignore[arg-type]
            payload_mass=float(params.payload_mass),
            rope_length=float(params.rope_length if rope_length is None else rope_length),
        )

    @classmethod
    def load(cls, params_path: str | Path | None = None, rope_length: float | None = None) -> CraneGeometry:
        """From the crane's parameters file (the ``kbcrane_sim_node`` section, as the sim reads it).

        :raises kbcrane_base.param_values.ConfigError: a bad or missing value (names the key).
        """
        from kbcrane_base.params_file import load_node_params
        from kbcrane_sim.sim_params import SimParams

        return cls.from_sim_params(SimParams.from_params(load_node_params("kbcrane_sim_node", params_path)), rope_length)

    @property
    def reach(self) -> float:
        """Radius of a circle around the base that holds the whole crane [m] (view extents)."""
        return self.main_hinge_offset + self.main_boom_length + self.knuckle_boom_length


def _angle(x: float, a: float, b: float, phi0: float) -> float:
    c = (a * a + b * b - x * x) / (2.0 * a * b)
    return math.acos(min(1.0, max(-1.0, c))) - phi0


@dataclass(frozen=True)
class CranePose:
    """The crane's points for one set of actuator positions.

    ``plane`` holds (r, z) points in the column's vertical plane [m] (the side view: the booms'
    true shape whatever the slew); :meth:`to_base` turns them into (x, y, z) in the base frame.
    """

    slew: float  #: theta_s [rad]
    alpha1: float  #: main boom elevation [rad]
    alpha2: float  #: knuckle boom absolute angle [rad]
    plane: dict[str, tuple[float, float]]  #: named (r, z) points
    #: named points' offsets out of the column's plane, in the slew's positive direction [m]
    #: (only the payload's, when the rope swings sideways)
    tangential: dict[str, float] = field(default_factory=dict)

    #: The bodies as polylines of named points, in drawing order.
    BODIES = {
        "column": ("base", "column_top", "main_hinge"),
        "main_boom": ("main_hinge", "knuckle_hinge"),
        "knuckle_boom": ("knuckle_hinge", "tool"),
        "main_cylinder": ("main_cyl_base", "main_cyl_rod"),
        "knuckle_cylinder": ("knuckle_cyl_base", "knuckle_cyl_rod"),
        "rope": ("tool", "payload"),
    }

    def point(self, name: str) -> np.ndarray:
        """A named point in the base frame (x, y, z) [m]."""
        r, z = self.plane[name]
        t = self.tangential.get(name, 0.0)
        c, s = math.cos(self.slew), math.sin(self.slew)
        return np.array([r * c - t * s, r * s + t * c, z])

    def to_base(self) -> dict[str, np.ndarray]:
        """Every named point in the base frame."""
        return {name: self.point(name) for name in self.plane}

    @property
    def tool(self) -> np.ndarray:
        """Tool point (x, y, z) in the base frame [m]."""
        return self.point("tool")

    def bodies(self) -> dict[str, tuple[str, ...]]:
        """The bodies to draw (the rope only when there is one)."""
        return {k: v for k, v in self.BODIES.items() if all(p in self.plane for p in v)
                and (k != "rope" or self.plane["payload"] != self.plane["tool"])}

    def cylinder_length(self, which: str) -> float:
        """Drawn pin-to-pin length of ``main`` or ``knuckle`` cylinder [m]."""
        a = np.array(self.plane[f"{which}_cyl_base"])
        b = np.array(self.plane[f"{which}_cyl_rod"])
        return float(np.hypot(*(b - a)))


def crane_pose(geom: CraneGeometry, x: ArrayLike, sway: Sequence[float] = (0.0, 0.0)) -> CranePose:
    """The crane's points for actuator positions ``x`` = (slew [rad], main [m], knuckle [m]) and
    the rope's angles ``sway`` = (radial, tangential) [rad] (``payload_state``'s positions).

    The tool point is kbcrane_sim.kinematics.tool_point's (a test checks it). The payload hangs
    at ``depth (tan a_r, tan a_t, -1)`` from the tool point, ``depth = L / sqrt(1 + tan^2 a_r +
    tan^2 a_t)``: the rope vector whose angles are ``sway`` (kbcrane_sim's ``set_sway``).
    """
    slew, x_main, x_knuckle = (float(v) for v in np.asarray(x, dtype=float).reshape(-1)[:3])
    am, bm, pm = geom.main_linkage
    ak, bk, pk = geom.knuckle_linkage
    a1 = _angle(x_main, am, bm, pm)
    a2 = a1 + _angle(x_knuckle, ak, bk, pk)
    r0, h0 = geom.main_hinge_offset, geom.main_hinge_height
    l1, l2 = geom.main_boom_length, geom.knuckle_boom_length
    kr, kz = r0 + l1 * math.cos(a1), h0 + l1 * math.sin(a1)
    tr, tz = kr + l2 * math.cos(a2), kz + l2 * math.sin(a2)
    plane = {
        "base": (0.0, 0.0),
        "column_top": (0.0, h0),
        "main_hinge": (r0, h0),
        "knuckle_hinge": (kr, kz),
        "tool": (tr, tz),
        "main_cyl_base": (r0 + am * math.cos(-pm), h0 + am * math.sin(-pm)),
        "main_cyl_rod": (r0 + bm * math.cos(a1), h0 + bm * math.sin(a1)),
        "knuckle_cyl_base": (kr + ak * math.cos(a1 - pk), kz + ak * math.sin(a1 - pk)),
        "knuckle_cyl_rod": (kr + bk * math.cos(a2), kz + bk * math.sin(a2)),
    }
    tangential: dict[str, float] = {}
    if geom.rope_length > 0.0:
        tan_r, tan_t = math.tan(float(sway[0])), math.tan(float(sway[1]))
        depth = geom.rope_length / math.sqrt(1.0 + tan_r * tan_r + tan_t * tan_t)
        plane["payload"] = (tr + depth * tan_r, tz - depth)
        tangential["payload"] = depth * tan_t
    elif geom.payload_mass > 0.0:
        plane["payload"] = (tr, tz)
    return CranePose(slew=slew, alpha1=a1, alpha2=a2, plane=plane, tangential=tangential)


def side_view(pose: CranePose) -> dict[str, list[list[float]]]:
    """Each body as a polyline of (r, z) [m] in the column's plane (the page's side view)."""
    return {name: [_round2(pose.plane[p]) for p in pts] for name, pts in pose.bodies().items()}


def top_view(pose: CranePose) -> dict[str, list[list[float]]]:
    """Each body as a polyline of (x, y) [m] seen from above (the page's top view)."""
    out = {}
    for name, pts in pose.bodies().items():
        out[name] = [_round2(pose.point(p)[:2]) for p in pts]
    return out


def _round2(p: Any) -> list[float]:
    # millimetres are plenty for a drawing, and keep the page's JSON small
    return [round(float(p[0]), 4), round(float(p[1]), 4)]

"""The crane as a Foxglove 3D scene (``foxglove.SceneUpdate``), built from a :class:`CranePose`.

No rclpy: the scene depends on the pose, the trail and the plan only. Entities, all in frame
``base`` (the crane's base frame, z up; :func:`base_transform` places it in ``world``):

- ``crane``: the column, main and knuckle booms (cylinders between the joints), the two hydraulic
  cylinders (thinner, drawn as the model's equivalent pin triangles, kbcrane_view.scene), the
  joints (spheres), a base plate (cube), and the rope and payload when there is one;
- ``trail``: the measured tool point's recent path (line strip);
- ``plan``: the current goal's planned tool-point path as the setpoint stream unfolds it;
- ``tool``: a sphere at the tool point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from kbcrane_view.scene import CranePose

FRAME = "base"
WORLD = "world"

#: (diameter [m], RGBA) of each body.
BODY_STYLE = {
    "column": (0.30, (0.95, 0.65, 0.10, 1.0)),
    "main_boom": (0.22, (0.95, 0.65, 0.10, 1.0)),
    "knuckle_boom": (0.18, (0.95, 0.65, 0.10, 1.0)),
    "main_cylinder": (0.10, (0.55, 0.58, 0.62, 1.0)),
    "knuckle_cylinder": (0.08, (0.55, 0.58, 0.62, 1.0)),
    "rope": (0.02, (0.15, 0.15, 0.15, 1.0)),
}


def _color(rgba: Sequence[float]) -> Color:
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def quaternion_z_to(d: Sequence[float]) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) turning +z onto direction ``d`` (Foxglove's cylinders stand
    along their local z)."""
    v = np.asarray(d, dtype=float)
    n = float(np.linalg.norm(v))
    if n == 0.0:
        return (0.0, 0.0, 0.0, 1.0)
    v = v / n
    # axis = z x v = (-vy, vx, 0); angle = acos(vz)
    ax, ay = -v[1], v[0]
    s = math.hypot(ax, ay)
    if s < 1e-12:
        return (0.0, 0.0, 0.0, 1.0) if v[2] > 0 else (1.0, 0.0, 0.0, 0.0)
    half = 0.5 * math.atan2(s, v[2])
    k = math.sin(half) / s
    return (ax * k, ay * k, 0.0, math.cos(half))


def cylinder_between(p0: Sequence[float], p1: Sequence[float], diameter: float, rgba: Sequence[float]) -> CylinderPrimitive:
    """A cylinder of ``diameter`` from ``p0`` to ``p1`` (base frame, m)."""
    a, b = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    mid = 0.5 * (a + b)
    qx, qy, qz, qw = quaternion_z_to(b - a)
    return CylinderPrimitive(
        pose=Pose(position=Vector3(x=mid[0], y=mid[1], z=mid[2]), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw)),
        size=Vector3(x=diameter, y=diameter, z=float(np.linalg.norm(b - a))),
        bottom_scale=1.0,
        top_scale=1.0,
        color=_color(rgba),
    )


def _sphere(p: Sequence[float], d: float, rgba: Sequence[float]) -> SpherePrimitive:
    return SpherePrimitive(
        pose=Pose(position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])), orientation=Quaternion(w=1.0)),
        size=Vector3(x=d, y=d, z=d),
        color=_color(rgba),
    )


def _line(points: Sequence[Sequence[float]], rgba: Sequence[float], thickness: float) -> LinePrimitive:
    return LinePrimitive(
        type=LinePrimitiveLineType.LineStrip,
        pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)),
        thickness=thickness,
        scale_invariant=True,
        points=[Point3(x=p[0], y=p[1], z=p[2]) for p in points],
        color=_color(rgba),
    )


def timestamp(ns: int) -> Timestamp:
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def scene_update(
    pose: CranePose,
    trail: Sequence[Sequence[float]],
    plan: Sequence[Sequence[float]],
    stamp_ns: int,
    with_paths: bool = True,
) -> SceneUpdate:
    """The scene for one frame: entities replace those of an earlier frame by id, so the trail and
    plan, left out when not ``with_paths``, stay as last sent."""
    ts = timestamp(stamp_ns)
    pts = pose.to_base()
    cylinders = [cylinder_between(pts[names[0]], pts[names[-1]], *BODY_STYLE[body])
                 for body, names in pose.bodies().items() if body != "column"]
    # the column is two pieces: the mast and the short arm out to the main hinge
    cylinders.insert(0, cylinder_between(pts["base"], pts["column_top"], *BODY_STYLE["column"]))
    cylinders.insert(1, cylinder_between(pts["column_top"], pts["main_hinge"], 0.2, BODY_STYLE["column"][1]))
    joint = (0.2, 0.2, 0.22, 1.0)
    spheres = [_sphere(pts[n], 0.26, joint) for n in ("main_hinge", "knuckle_hinge")]
    cubes = [CubePrimitive(pose=Pose(position=Vector3(z=-0.1), orientation=Quaternion(w=1.0)),
                           size=Vector3(x=1.2, y=1.2, z=0.2), color=_color((0.3, 0.3, 0.33, 1.0)))]
    if "payload" in pts:
        p = pts["payload"]
        cubes.append(CubePrimitive(pose=Pose(position=Vector3(x=p[0], y=p[1], z=p[2] - 0.2),
                                             orientation=Quaternion(w=1.0)),
                                   size=Vector3(x=0.4, y=0.4, z=0.4), color=_color((0.2, 0.45, 0.85, 1.0))))
    entities = [
        SceneEntity(timestamp=ts, frame_id=FRAME, id="crane", cylinders=cylinders, spheres=spheres, cubes=cubes),
        SceneEntity(timestamp=ts, frame_id=FRAME, id="tool", spheres=[_sphere(pts["tool"], 0.12, (0.9, 0.1, 0.1, 1.0))]),
    ]
    if with_paths:  # sent empty too, so a cleared plan is cleared in the app
        entities.append(SceneEntity(timestamp=ts, frame_id=FRAME, id="trail",
                                    lines=[_line(trail, (0.9, 0.1, 0.1, 0.9), 3.0)]))
        entities.append(SceneEntity(timestamp=ts, frame_id=FRAME, id="plan",
                                    lines=[_line(plan, (0.1, 0.7, 0.2, 0.8), 2.0)]))
    return SceneUpdate(entities=entities)


def base_transform(stamp_ns: int) -> FrameTransform:
    """``world`` -> ``base``: the identity (the crane stands at the world origin)."""
    return FrameTransform(timestamp=timestamp(stamp_ns), parent_frame_id=WORLD, child_frame_id=FRAME,
                          translation=Vector3(), rotation=Quaternion(w=1.0))

"""What the live view knows of the crane, and the page's state as JSON. Pure: no rclpy, no foxglove.

The ROS shell (:mod:`kbcrane_view.view_node`) feeds the newest sample of each topic at about
30 Hz (:class:`RateLimiter`); the model keeps the crane's pose, the tool-point trail and the
current goal's planned tool-point path, and renders :meth:`ViewModel.page_state`, which both
the page and the Foxglove scene are drawn from.

**The planned path.** The path node publishes no topic with the whole plan (only ``setpoint``,
500 Hz, and ``path_status``), and the goal's waypoints travel in the ``move_waypoints`` request,
which a bystander does not see. So the view draws the plan *as the setpoint stream unfolds it*:
the tool point of ``x_ref`` (valve_command's ``position_reference``: the setpoint as the controller
used it, so the view needs no 500 Hz setpoint subscription of its own) while path_status says the
goal is MOVING or STOPPING, reset when a new goal starts. It shows where the controller is told
to go next to where the crane went; not the part of the goal not yet reached (a re-plan would
need the waypoints).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from kbcrane_view.scene import CraneGeometry, CranePose, crane_pose, side_view, top_view

#: path_status state names (kbcrane_msgs/msg/PathStatus.msg).
STATE_NAMES = {0: "IDLE", 1: "MOVING", 2: "STOPPING", 3: "DONE", 4: "ABORTED", 5: "REJECTED"}
MOVING, STOPPING = 1, 2
#: valve_command state names (kbcrane_msgs/msg/ValveCommand.msg).
VALVE_STATE_NAMES = {0: "RUN", 1: "HOLD", 2: "NEUTRAL"}
#: diagnostic_msgs/DiagnosticStatus levels.
DIAG_LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


class RateLimiter:
    """Says when the next frame is due, on absolute deadlines (no drift; missed frames are skipped,
    never caught up in a burst).

    :param rate_hz: frames per second (> 0).
    """

    def __init__(self, rate_hz: float) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        self.period = 1.0 / rate_hz
        self._next = -math.inf

    def due(self, now: float) -> bool:
        """True (and schedules the next frame) when a frame is due at ``now`` [s, monotonic]."""
        if now < self._next:
            return False
        if now - self._next > self.period:
            self._next = now + self.period  # late by more than a frame: restart the schedule
        else:
            self._next += self.period
        return True

    def wait_time(self, now: float) -> float:
        """Seconds until the next frame is due (0 when due)."""
        return max(0.0, self._next - now)


class PointTrail:
    """Recent points [m], a new one kept only when it is ``min_step`` from the last (a crane at
    rest adds none), at most ``max_points``."""

    def __init__(self, max_points: int = 600, min_step: float = 0.005) -> None:
        self.min_step = min_step
        self._points: deque[tuple[float, float, float]] = deque(maxlen=max_points)

    def add(self, p: Sequence[float]) -> bool:
        """Add ``p`` (x, y, z); returns True when it was kept."""
        pt = (float(p[0]), float(p[1]), float(p[2]))
        if not all(math.isfinite(v) for v in pt):
            return False
        if self._points and math.dist(self._points[-1], pt) < self.min_step:
            return False
        self._points.append(pt)
        return True

    def clear(self) -> None:
        self._points.clear()

    def __len__(self) -> int:
        return len(self._points)

    def points(self) -> list[tuple[float, float, float]]:
        return list(self._points)


@dataclass
class StatusInfo:
    """A path_status as plain data (``segment`` zero-based; ``elapsed``, ``planned`` [s])."""

    state: int
    goal_id: int
    segment: int = 0
    segment_count: int = 0
    elapsed: float = 0.0
    planned: float = 0.0
    message: str = ""

    @property
    def state_name(self) -> str:
        return STATE_NAMES.get(self.state, f"STATE_{self.state}")

    def as_json(self) -> dict[str, Any]:
        return {
            "state": self.state_name,
            "goal_id": self.goal_id,
            "segment": self.segment,
            "segment_count": self.segment_count,
            "elapsed": round(self.elapsed, 3),
            "planned": round(self.planned, 3),
            "message": self.message,
        }


@dataclass
class ViewModel:
    """The crane as the view knows it; update from the newest samples, then render.

    :param geom: the crane's drawing geometry.
    :param names: actuator names in the configured order.
    :param units: their units (``rad``, ``m``, ...), labels only.
    :param allow_commands: the page shows Stop / E-stop (``kbcrane view --allow-commands``).
    """

    geom: CraneGeometry
    names: tuple[str, ...] = ("slew", "main", "knuckle")
    units: tuple[str, ...] = ("rad", "m", "m")
    allow_commands: bool = False
    # 2 cm between kept points: finer than a pixel of the page's views of a 6 m crane, and the
    # demo path's 20 m of tool travel stays within the bound
    trail: PointTrail = field(default_factory=lambda: PointTrail(600, 0.02))
    plan: PointTrail = field(default_factory=lambda: PointTrail(1500, 0.02))
    position: list[float] | None = None
    velocity: list[float] | None = None
    state_time: float = -math.inf  #: monotonic [s] of the newest actuator_state
    setpoint: list[float] | None = None  #: x_ref of the newest valve_command
    plan_goal: int = 0  #: the goal the planned path belongs to
    u: list[float] | None = None
    error: list[float] | None = None
    valve_state: str = ""
    status: StatusInfo | None = None
    diagnostics: dict[str, dict[str, Any]] = field(default_factory=dict)
    pose: CranePose | None = None
    #: the rope's angles from vertical (radial, tangential) [rad] of the newest payload_state
    sway: tuple[float, float] = (0.0, 0.0)
    frames: int = 0

    # -- updates (plain data in) -------------------------------------------------------------
    def update_state(self, position: Sequence[float], velocity: Sequence[float] = (), now: float | None = None) -> None:
        """The newest actuator_state: positions [rad, m, m] in actuator order."""
        self.position = [float(v) for v in position]
        self.velocity = [float(v) for v in velocity] if len(velocity) else None
        self.state_time = time.monotonic() if now is None else now
        if len(self.position) >= 3 and all(math.isfinite(v) for v in self.position[:3]):
            self.pose = crane_pose(self.geom, self.position, self.sway)
            self.trail.add(self.pose.tool)

    def update_sway(self, angle: Sequence[float]) -> None:
        """The newest payload_state: the rope's angles (radial, tangential) [rad]; the payload is
        drawn there from the next actuator_state on. Non-finite angles are ignored."""
        if len(angle) >= 2 and all(math.isfinite(float(v)) for v in angle[:2]):
            self.sway = (float(angle[0]), float(angle[1]))

    def update_command(self, u: Sequence[float], position_error: Sequence[float], state: int,
                       position_reference: Sequence[float] = ()) -> None:
        """The newest valve_command: inputs u (-1..1), e = x_ref - x [rad, m], RUN/HOLD/NEUTRAL, and
        x_ref as the controller used it (the setpoint extrapolated to the cycle; NaN in NEUTRAL).

        While path_status says a goal is MOVING or STOPPING, x_ref's tool point extends that goal's
        planned path (a new goal id starts it afresh)."""
        self.u = [float(v) for v in u]
        self.error = [float(v) for v in position_error]
        self.valve_state = VALVE_STATE_NAMES.get(int(state), f"STATE_{int(state)}")
        self.setpoint = [float(v) for v in position_reference] if len(position_reference) else None
        st = self.status
        if st is None or st.state not in (MOVING, STOPPING) or self.setpoint is None:
            return
        if st.goal_id != self.plan_goal:
            self.plan.clear()
            self.plan_goal = st.goal_id
        if len(self.setpoint) >= 3 and all(math.isfinite(v) for v in self.setpoint[:3]):
            self.plan.add(crane_pose(self.geom, self.setpoint).tool)

    def update_status(self, status: StatusInfo) -> None:
        self.status = status

    def update_diagnostics(self, statuses: Sequence[dict[str, Any]]) -> None:
        """diagnostic_msgs/DiagnosticStatus as dicts (name, level, message, values); the newest per
        name is kept, at most 32 names."""
        for s in statuses:
            self.diagnostics[str(s["name"])] = {
                "name": str(s["name"]),
                "level": DIAG_LEVELS.get(int(s["level"]), str(s["level"])),
                "message": str(s.get("message", "")),
            }
        while len(self.diagnostics) > 32:
            self.diagnostics.pop(next(iter(self.diagnostics)))

    # -- rendering -----------------------------------------------------------------------------
    def page_state(self, now: float | None = None, with_paths: bool = True) -> dict[str, Any]:
        """The page's state: numbers for its text, polylines for its two views, one JSON object.

        Positions, setpoint, error and u are in actuator order; views in m: ``side`` (r, z) in the
        column's plane, ``top`` (x, y) from above; ``trail`` the measured tool point, ``plan`` the
        current goal's setpoint tool point (only ``with_paths``: they change slowly and are the
        bulk of the frame, so the server sends them a few times a second and the page keeps the
        last); ``state_age`` s since the newest actuator_state.
        """
        now = time.monotonic() if now is None else now
        self.frames += 1
        out: dict[str, Any] = {
            "frame": self.frames,
            "names": list(self.names),
            "units": list(self.units),
            "position": _rounded(self.position, 6),
            "velocity": _rounded(self.velocity, 5),
            "setpoint": _rounded(self.setpoint, 6),
            "error": _rounded(self.error, 6),
            "u": _rounded(self.u, 4),
            "valve_state": self.valve_state,
            "status": self.status.as_json() if self.status else None,
            "state_age": round(now - self.state_time, 3) if math.isfinite(self.state_time) else None,
            "reach": round(self.geom.reach, 3),
            "hinge_height": self.geom.main_hinge_height,
            "commands": self.allow_commands,
            "diagnostics": list(self.diagnostics.values()),
            "sway": [round(v, 4) for v in self.sway] if self.geom.rope_length > 0.0 else None,
        }
        if self.pose is not None:
            out["tool"] = [round(float(v), 4) for v in self.pose.tool]
            out["side"] = side_view(self.pose)
            out["top"] = top_view(self.pose)
        if with_paths:
            out["trail"] = _views(self.trail.points())
            out["plan"] = _views(self.plan.points())
        return out


def _rounded(values: Sequence[float] | None, digits: int) -> list[float | None] | None:
    if values is None:
        return None
    # JSON has no NaN: a NaN (the controller's x_ref in NEUTRAL) becomes null
    return [round(v, digits) if math.isfinite(v) else None for v in values]


def _views(points: Sequence[Sequence[float]]) -> dict[str, list[list[float]]]:
    if not points:
        return {"side": [], "top": []}
    p = np.asarray(points, dtype=float)
    r = np.hypot(p[:, 0], p[:, 1])
    return {
        "side": np.round(np.stack([r, p[:, 2]], axis=1), 4).tolist(),
        "top": np.round(p[:, :2], 4).tolist(),
    }

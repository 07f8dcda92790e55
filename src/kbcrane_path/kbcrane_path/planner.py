"""The paper's actuator-space point-to-point path generator (Jensen et al. 2020, Section 4.1).

A waypoint list is a chain of segments, standstill to standstill (velocity zero at every
waypoint, so no actuator reverses inside a segment: the paper's stiction argument). Per
segment and actuator i (eq 18, for any number N of actuators):

- eq 19  dx_i = |x_i,list - x_i|, direction sign(x_i,list - x_i) (eq 27);
- eq 9   v_i,max = u_threshold * v_max(direction) (Table 2), times the speed scale;
- eq 17  a_i,max = omega_n,i * v_i,max / 6 (Table 1), on the speed actually used, so the ramp
         time meets eq 15 (T_r >= 6 / omega_n) with equality;
- eq 20  T_r,i = v_i,max / a_i,max;   eq 21  T_i = (dx_i + T_r,i v_i,max) / v_i,max;
- eq 22, 23  triangle correction when T_r,i > T_i / 2;
- eq 24  T~ = max_i T^_i, optionally stretched to meet a pump-flow budget (:mod:`flow`);
- eq 25  v^_i = dx_i / (T~ - T^_r,i);   eq 26, 27  the signed trapezoid;
- eq 28  position in closed form (the integral of eq 26-27), anchored on the segment's start
         waypoint during the ramp up and on its end waypoint from the plateau on, so every
         waypoint is reached exactly (bit for bit) and nothing accumulates over segments.

Choices where the paper is silent (each tested in test_planner.py):

- eq 22/23 with T~ from another actuator: an actuator whose own profile is a triangle keeps
  T^_r,i = T^_i / 2 of eq 23 and gets v^_i from eq 25 with the longer T~, i.e. a low
  trapezoid. This is the literal reading (eq 23 is evaluated before T~ is known) and it stays
  within the limits: v^_i = dx_i / (T~ - T^_r,i) <= dx_i / T^_r,i = a_i,max T^_r,i <= v_i,max.
- eq 25 with dx_i = 0: 0 / 0 when every actuator stays; v^_i = 0 is used (the actuator holds),
  and a segment where no actuator moves takes zero time.
- speed scale s in (0, 1]: scales v_i,max; a_i,max follows from eq 17 on the scaled speed,
  so T_r = 6 / omega_n still holds (eq 15) and the motion is gentler, not just slower.

Sway suppression (beyond the paper, its future work: a payload on a rope of length L; option
``sway_suppression``, default off = the paper), for the pendulum period T_p = 2 pi sqrt(L / g).
The tool point's acceleration is (linearized over a segment) the sum of the actuators'
accelerations through the Jacobian, so a profile whose every actuator leaves an undamped
pendulum no residual swing leaves none in sum. ``sway_method`` picks how:

- ``zvd`` (default): each segment's profile (eqs 26-28, unchanged) convolved with the ZVD input
  shaper, impulses 1/4, 1/2, 1/4 at 0, T_p / 2, T_p (Singer and Seering 1990): a double zero
  of the residual at the pendulum's frequency, so it tolerates a period off by some percent
  (a swinging load moves a compliant crane: the coupled period is longer). +T_p per segment.
- ``zv``: the same with 1/2, 1/2 at 0, T_p / 2 (a single zero). +T_p / 2 per segment.
- ``ramps``: every moving actuator's acceleration and deceleration last a whole number n of
  periods; a constant acceleration a for t leaves a swing of 2 (a / g) |sin(pi t / T_p)|, zero
  at t = n T_p. Per actuator the n giving its shortest time T^_i(n) = max(2 n T_p,
  dx_i / v_i,max + n T_p, n T_p + dx_i / (a_i,max n T_p)) (eq 9, 17; ramps at most half the
  segment); T~ = max_i T^_i(n_i) (eq 24); each actuator then takes the gentlest n that fits T~,
  v^_i = dx_i / (T~ - n T_p) (eq 25). +0 to 2 T_p per segment (the limiting actuator's rounding).
- ``ramps+zv``: both (a double zero too).
- ``spacing``: each moving actuator's slow-down starts a whole number k of periods after its
  speed-up, T~ - T^_r,i = k T_p: the swings its two ramps leave cancel, whatever the ramp. The
  plateau speed dx_i / (k T_p) stays within v_i,max and the ramp dx_i / (a_i,max k T_p) within
  a_i,max; an actuator no spacing fits takes ``ramps``' option (:func:`sway_free_spacing`). Adds
  less time than any other method (the first spacing past the paper's plateau start), but it
  cancels between the segment's two ends, so whatever differs between them is left over
  (measured: the slew's held-back start is not the mirror of its stop; bench/results.md).
- ``spacing+zv``: both (a double zero).
- ``spacing+zv_booms``: the slew (the actuator named ``slew``: the tool's tangential motion) by
  ``spacing``; every other actuator (the boom cylinders: the tool's radial and vertical motion)
  by its own eq 22-25 trapezoid in T~ - T_p / 2, convolved with the ZV shaper, so it ends with
  the slew at T~ (eq 24 still holds: one segment time). Why: ``spacing`` cancels a ramp's swing
  against the other ramp's, and the tool's radial response to a cylinder's velocity (the
  linkage's Jacobian) differs between a segment's two ends, so a boom's two swings do not cancel
  (a linear pendulum driven by the planned tool motion keeps 0.026 rad radial after a list of
  short segments; bench/results.md); ZV cancels each ramp within T_p / 2. The slew's gain, the
  tool's radius, changes far less, and its tangential rest the controller's sway feedback damps.
  Adds T_p / 2 only where a boom, not the slew, limits the segment.
- ``spacing+zv_fit``: per segment ``spacing+zv`` or ``spacing+zv_booms``: ``spacing+zv`` on every
  segment while the plan's total time stays within ``sway_time_factor`` times the paper's (eq
  24's times); past that, the shortest segments by the paper take ``spacing+zv_booms`` first
  (:func:`zv_everywhere_within`). On a long boom move the tool's radial acceleration follows the
  changing Jacobian, whose swing ZV on the booms alone leaves and ``spacing+zv`` (spacing and
  ZV on every actuator) leaves less of (measured, bench/results.md), and T_p / 2 is a small
  share of the segment; on a short one the Jacobian barely changes and T_p / 2 costs the most.

Every method keeps eq 24's synchronization (all actuators share one segment time and one
shaper), v_max and a_max (a shaper's output is a convex combination of time-shifted copies of a
profile within them), and standstill at every waypoint, reached exactly. The choice is by
measurement on the ROS-free closed loop (sim core with the rope, controller core, this core):
bench/bench_sway.py, README 'Hanging payload'.

A controlled stop (:meth:`Plan.stop_at`) decelerates every actuator from its current velocity
at its own a_max of eq 17 (the unscaled, derated value: the shortest stop within the limit)
to standstill, then holds the reached point. It never passes the waypoint being approached.

Imports neither rclpy nor messages.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from kbcrane_base.limits import ActuatorLimits
from kbcrane_base.param_values import ConfigError, number
from kbcrane_path.flow import peak_flow, stretch_for_budget
from kbcrane_path.validation import (
    PlanError,
    check_speed_scale,
    check_start,
    check_waypoints,
)

__all__ = [
    "SWAY_METHODS", "ConfigError", "Plan", "PlanError", "PlannerConfig", "pendulum_period", "plan_waypoints",
    "zv_shaper", "zvd_shaper",
]

#: Default maximum number of waypoints per request (issue 3).
DEFAULT_MAX_WAYPOINTS = 10_000

#: Standard gravity [m/s^2] for the pendulum period (the sim's ``gravity`` default).
GRAVITY = 9.81

#: The ways sway_suppression can shape segments (module docstring); the first is the default.
SWAY_METHODS = ("zvd", "zv", "ramps", "ramps+zv", "spacing", "spacing+zv", "spacing+zv_booms", "spacing+zv_fit")

#: Methods that need the actuator named SLEW.
_SLEW_METHODS = ("spacing+zv_booms", "spacing+zv_fit")

#: The actuator ``spacing+zv_booms`` plans by spacing (the others it shapes by ZV).
SLEW = "slew"


def pendulum_period(rope_length: float, gravity: float = GRAVITY) -> float:
    """Small-angle period of a pendulum of ``rope_length`` [m]: 2 pi sqrt(L / g) [s]; 0 for L = 0."""
    return 2.0 * math.pi * math.sqrt(rope_length / gravity) if rope_length > 0.0 else 0.0


def zv_shaper(period: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Zero-vibration input shaper of an undamped pendulum (Singer and Seering 1990): impulses
    1/2, 1/2 at 0 and T_p / 2 ([s], [-]); a profile convolved with it leaves no residual sway."""
    return (0.0, 0.5 * period), (0.5, 0.5)


def zvd_shaper(period: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Zero-vibration-derivative shaper (Singer and Seering 1990): 1/4, 1/2, 1/4 at 0, T_p / 2,
    T_p: the ZV shaper convolved with itself, a double zero at the pendulum's frequency."""
    return (0.0, 0.5 * period, period), (0.25, 0.5, 0.25)


def _optional_floats(params: Mapping[str, Any], key: str, n: int) -> tuple[float, ...] | None:
    raw = params.get(key)
    if raw is None:
        return None
    if isinstance(raw, (str, bytes)) or not isinstance(raw, Sequence):
        raise ConfigError(f"parameter '{key}' must be a list of {n} numbers, got {raw!r}")
    try:
        values = tuple(float(v) for v in raw)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"parameter '{key}' must be a list of {n} numbers, got {raw!r}") from exc
    if len(values) == 0:
        return None
    return values


@dataclass(frozen=True)
class PlannerConfig:
    """Fixed configuration of the planner: limits, request size, optional pump-flow budget.

    Units: flows [m^3/s]; areas [m^2] for cylinders, [m^3/rad] for the slew (flow per rad/s).

    :raises ConfigError: on construction, naming the bad value (see :meth:`validate`).
    """

    limits: ActuatorLimits
    max_waypoints: int = DEFAULT_MAX_WAYPOINTS
    #: Pump flow available to the valves [m^3/s]; 0 disables the budget.
    pump_flow_max: float = 0.0
    #: Effective area per actuator when extending (positive velocity); None = unknown.
    area_out: tuple[float, ...] | None = None
    #: Effective area per actuator when retracting (negative velocity); None = unknown.
    area_in: tuple[float, ...] | None = None
    #: Rope from the tool point to a hanging payload [m] (``/**``); 0 = none.
    rope_length: float = 0.0
    #: Segments that leave a pendulum of ``rope_length`` no residual sway (module docstring); off = the paper.
    sway_suppression: bool = False
    #: How (one of SWAY_METHODS, module docstring).
    sway_method: str = SWAY_METHODS[0]
    #: ``spacing+zv_fit``: every segment takes ZV on every actuator while the plan's time stays
    #: within this many times the paper's (eq 24's times), else the shortest ZV on the booms
    #: only (:func:`zv_everywhere_within`) [-], >= 1.
    sway_time_factor: float = 1.2
    # Per-direction limit vectors (N,), derived in __post_init__ so planning does no lookups.
    _v_pos: np.ndarray = field(init=False, repr=False, compare=False)
    _v_neg: np.ndarray = field(init=False, repr=False, compare=False)
    _a_pos: np.ndarray = field(init=False, repr=False, compare=False)
    _a_neg: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        reason = self.validate()
        if reason is not None:
            raise ConfigError(reason)
        n = self.limits.n
        ones, zeros = np.ones(n, dtype=bool), np.zeros(n, dtype=bool)
        for name, value in (
            ("_v_pos", self.limits.v_ref_max(ones)),
            ("_v_neg", self.limits.v_ref_max(zeros)),
            ("_a_pos", self.limits.a_max(ones)),
            ("_a_neg", self.limits.a_max(zeros)),
        ):
            value = np.asarray(value, dtype=float)
            value.flags.writeable = False
            object.__setattr__(self, name, value)

    @property
    def has_areas(self) -> bool:
        """True when both area vectors are given, so flows can be reported."""
        return self.area_out is not None and self.area_in is not None

    @property
    def budget_enabled(self) -> bool:
        return self.pump_flow_max > 0.0

    def validate(self) -> str | None:
        """Return why this configuration is unusable, or None when it is fine."""
        reason = self.limits.validate()
        if reason is not None:
            return reason
        n = self.limits.n
        if isinstance(self.max_waypoints, bool) or not isinstance(self.max_waypoints, int) or self.max_waypoints < 1:
            return f"max_waypoints must be an integer >= 1, got {self.max_waypoints!r}"
        if not (math.isfinite(self.pump_flow_max) and self.pump_flow_max >= 0.0):
            return f"pump_flow_max must be >= 0 (0 disables the budget), got {self.pump_flow_max}"
        for key in ("area_out", "area_in"):
            values = getattr(self, key)
            if values is None:
                continue
            if len(values) != n:
                return f"{key} has {len(values)} values, expected {n} (one per actuator)"
            for name, v in zip(self.limits.names, values):
                if not (math.isfinite(v) and v > 0):
                    return f"{key} of '{name}' must be > 0, got {v}"
        if not (math.isfinite(self.rope_length) and self.rope_length >= 0.0):
            return f"rope_length must be >= 0 m (0 = no rope), got {self.rope_length}"
        if not isinstance(self.sway_suppression, bool):
            return f"sway_suppression must be true or false, got {self.sway_suppression!r}"
        if self.sway_method not in SWAY_METHODS:
            return f"sway_method must be one of {', '.join(SWAY_METHODS)}, got {self.sway_method!r}"
        if self.sway_method in _SLEW_METHODS and SLEW not in self.limits.names:
            return (f"sway_method {self.sway_method} needs an actuator named '{SLEW}', the actuators are "
                    f"{list(self.limits.names)}")
        if not (math.isfinite(self.sway_time_factor) and self.sway_time_factor >= 1.0):
            return f"sway_time_factor must be >= 1 (the plan's time over the paper's), got {self.sway_time_factor}"
        if self.pump_flow_max > 0 and not self.has_areas:
            return "pump_flow_max > 0 needs area_out and area_in (one value per actuator each)"
        return None

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> PlannerConfig:
        """Build from a node's parameters (``load_node_params("kbcrane_path_node")``).

        Keys: the shared limits (:meth:`ActuatorLimits.from_params`), ``max_waypoints``
        (default 10,000), ``pump_flow_max`` (default 0 = off), ``area_out`` / ``area_in``.

        :raises ConfigError: naming the bad parameter.
        """
        limits = ActuatorLimits.from_params(params)
        raw_max = params.get("max_waypoints", DEFAULT_MAX_WAYPOINTS)
        if isinstance(raw_max, bool):
            raise ConfigError(f"parameter 'max_waypoints' must be an integer >= 1, got {raw_max!r}")
        try:
            max_wp_f = float(raw_max)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"parameter 'max_waypoints' must be an integer >= 1, got {raw_max!r}") from exc
        if not (math.isfinite(max_wp_f) and max_wp_f == int(max_wp_f)):
            raise ConfigError(f"parameter 'max_waypoints' must be an integer >= 1, got {raw_max!r}")
        raw_flow = params.get("pump_flow_max", 0.0)
        try:
            flow = float(raw_flow)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"parameter 'pump_flow_max' must be a number, got {raw_flow!r}") from exc
        n = limits.n
        rope = number(params, "rope_length", 0.0)
        raw_sway = params.get("sway_suppression", False)
        if not isinstance(raw_sway, bool):
            raise ConfigError(f"parameter 'sway_suppression' must be true or false, got {raw_sway!r}")
        return cls(
            limits=limits,
            max_waypoints=int(max_wp_f),
            pump_flow_max=flow,
            area_out=_optional_floats(params, "area_out", n),
            area_in=_optional_floats(params, "area_in", n),
            rope_length=rope,
            sway_suppression=raw_sway,
            sway_method=str(params.get("sway_method", SWAY_METHODS[0])),
            sway_time_factor=number(params, "sway_time_factor", 1.2),
        )

    @property
    def sway_period(self) -> float:
        """The pendulum period the segments are timed for [s]; 0 when suppression is off or no rope."""
        return pendulum_period(self.rope_length) if self.sway_suppression else 0.0

    def v_limit(self, positive: np.ndarray) -> np.ndarray:
        """Derated top speed (eq 9) for the given directions, broadcast like ``positive``."""
        return np.where(positive, self._v_pos, self._v_neg)

    def a_limit(self, positive: np.ndarray) -> np.ndarray:
        """a_max of eq 17 for the given directions, broadcast like ``positive``."""
        return np.where(positive, self._a_pos, self._a_neg)

    def areas(self, positive: np.ndarray) -> np.ndarray | None:
        """Effective areas for the given directions, or None when not configured."""
        if not self.has_areas:
            return None
        return np.where(positive, np.asarray(self.area_out), np.asarray(self.area_in))


# Column order of the per-segment, per-actuator profile table (Plan._table, shape (M, N, 11)).
# Every segment of every plan kind is described by these numbers (local time tau from 0):
#   tau < t1        : speed v0 + a1 tau, position x0 + s (v0 tau + a1 tau^2 / 2)
#   t1 <= tau < t2  : speed vh,          position x1 - s (vh (t2 - tau) + d3)
#   t2 <= tau < t3  : speed a3 (t3-tau), position x1 - s a3 (t3 - tau)^2 / 2
#   tau >= t3       : speed 0,           position x1
# velocity = s * speed. A paper segment (eq 26) has v0 = 0, t1 = T^_r, t2 = T~ - T^_r,
# t3 = T~; a stop segment has v0 = vh = |v|, t1 = t2 = 0, t3 = |v| / a_max.
_X0, _X1, _S, _V0, _VH, _A1, _A3, _T1, _T2, _T3, _D3 = range(11)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class Plan:
    """A planned motion: segments back to back from t = 0 to :attr:`duration` [s].

    Build it with :func:`plan_waypoints`, :meth:`stop_at` or :meth:`hold`. Immutable;
    sampling is thread-safe (the per-segment cache is replaced atomically).

    :ivar kind: ``"path"`` (a waypoint list), ``"stop"`` (a controlled stop) or ``"hold"``.
    """

    __slots__ = (
        "_a_neg",
        "_a_pos",
        "_cache",
        "_has_areas",
        "_starts_list",
        "_table",
        "duration",
        "end",
        "kind",
        "min_times",
        "n",
        "ramp_times",
        "segment_peak_flow",
        "segment_start_times",
        "segment_times",
        "speed_scale",
        "start",
        "stopped_in_segment",
        "_shaper",
        "_shaper_rows",
        "sway_period",
        "unsuppressed_duration",
    )

    def __init__(
        self,
        kind: str,
        table: np.ndarray,
        segment_times: np.ndarray,
        a_pos: np.ndarray,
        a_neg: np.ndarray,
        speed_scale: float = 1.0,
        segment_peak_flow: np.ndarray | None = None,
        ramp_times: np.ndarray | None = None,
        stopped_in_segment: int | None = None,
        min_times: np.ndarray | None = None,
        sway_period: float = 0.0,
        unsuppressed_duration: float | None = None,
        shaper: tuple[tuple[float, ...], tuple[Any, ...]] | None = None,
    ) -> None:
        self.kind = kind
        #: Per-segment input shaper (impulse times [s] from 0, amplitudes summing to 1), or None:
        #: each segment's profile of the table is convolved with it, and ``segment_times``
        #: already include its length (the last impulse time). An amplitude may be one number
        #: per actuator (a tuple of N): ``spacing+zv_booms`` gives the slew 1, 0 and the booms
        #: 1/2, 1/2, the slew's row lasting the whole segment time; or one row per segment
        #: (M, N): ``spacing+zv_fit`` chooses per segment.
        self._table = _frozen(table)
        self._shaper = shaper
        # For the scalar sampler, per segment: one amplitude list (N,) per impulse. One number,
        # one per actuator (N,) or one per segment and actuator (M, N) all become this.
        self._shaper_rows: list[list[list[float]]] | None = None
        if shaper is not None:
            m, n = table.shape[0], table.shape[1]
            amps = np.stack([np.broadcast_to(np.asarray(a, dtype=float), (m, n)) for a in shaper[1]], axis=1)
            self._shaper_rows = amps.tolist()  # [segment][impulse][actuator]
        self.n = int(table.shape[1])
        self.segment_times = _frozen(np.asarray(segment_times, dtype=float))
        starts = np.empty(len(segment_times) + 1)
        starts[0] = 0.0
        np.cumsum(segment_times, out=starts[1:])
        #: Start time of each segment, plus the end time as the last entry (M + 1,) [s].
        self.segment_start_times = _frozen(starts)
        #: Total duration [s].
        self.duration = float(starts[-1])
        #: Start point (N,) and the point held after the end (N,) [rad or m].
        self.start = _frozen(table[0, :, _X0].copy())
        self.end = _frozen(table[-1, :, _X1].copy())
        self.speed_scale = float(speed_scale)
        #: Peak summed flow per segment (M,) [m^3/s], None when areas are not configured.
        self.segment_peak_flow = None if segment_peak_flow is None else _frozen(segment_peak_flow)
        #: Corrected ramp times T^_r of eq 23 (M, N) [s] (path plans; None otherwise).
        self.ramp_times = None if ramp_times is None else _frozen(ramp_times)
        #: Each actuator's own minimum time T^ of eq 22 (M, N) [s] (path plans; None otherwise);
        #: the common time T~ of eq 24 is their maximum unless the pump budget stretched it.
        self.min_times = None if min_times is None else _frozen(min_times)
        #: For a stop: the segment of the original plan it started in.
        self.stopped_in_segment = stopped_in_segment
        #: The pendulum period the ramps are whole multiples of [s]; 0 = the paper's ramps.
        self.sway_period = float(sway_period)
        #: What the paper's plan of the same goal takes [s] (= duration without sway suppression).
        self.unsuppressed_duration = self.duration if unsuppressed_duration is None else float(unsuppressed_duration)
        self._starts_list: list[float] | None = None
        self._cache: tuple[int, list[list[float]]] = (-1, [])
        self._a_pos = a_pos
        self._a_neg = a_neg

    # ------------------------------------------------------------------ construction
    @classmethod
    def hold(cls, position: Sequence[float] | np.ndarray, cfg: PlannerConfig) -> Plan:
        """A zero-duration plan that holds ``position`` (N,): one segment, no motion."""
        x = np.asarray(position, dtype=float)
        table = np.zeros((1, x.size, 11))
        table[0, :, _X0] = x
        table[0, :, _X1] = x
        return cls("hold", table, np.zeros(1), cfg._a_pos, cfg._a_neg)

    # ------------------------------------------------------------------ properties
    @property
    def segment_count(self) -> int:
        """Number of segments (a path plan: one per waypoint)."""
        return int(self._table.shape[0])

    @property
    def waypoints(self) -> np.ndarray:
        """The end point of every segment (M, N): for a path plan, the waypoints."""
        return self._table[:, :, _X1]

    @property
    def segment_peak_velocity(self) -> np.ndarray:
        """Signed plateau velocity per segment and actuator (M, N) [rad/s or m/s] (eq 25, 27)."""
        return self._table[:, :, _S] * self._table[:, :, _VH]

    @property
    def segment_acceleration(self) -> np.ndarray:
        """Magnitude of the largest acceleration per segment and actuator (M, N)."""
        return np.maximum(self._table[:, :, _A1], self._table[:, :, _A3])

    @property
    def limiting_actuator(self) -> np.ndarray | None:
        """Per segment (M,), the index of the actuator whose T^ sets the segment time (eq 24),
        or -1 where the pump-flow budget (:mod:`kbcrane_path.flow`, not in the paper) stretched
        it beyond every T^; None for a stop or
        hold. An all-still segment (T~ = 0) names actuator 0."""
        if self.min_times is None:
            return None
        slowest = self.min_times.max(axis=1)
        stretched = self.segment_times > slowest * (1.0 + 1e-9) + 1e-12
        return np.where(stretched, -1, self.min_times.argmax(axis=1))

    @property
    def peak_flow(self) -> float | None:
        """Largest summed flow over the whole plan [m^3/s], None when areas are unknown."""
        if self.segment_peak_flow is None:
            return None
        return float(self.segment_peak_flow.max()) if self.segment_peak_flow.size else 0.0

    # ------------------------------------------------------------------ sampling
    def segment_at(self, t: float) -> int:
        """Index of the segment running at time ``t`` (clamped to the plan)."""
        starts = self._starts_list
        if starts is None:
            starts = self._starts_list = self.segment_start_times[:-1].tolist()
        k = bisect_right(starts, t) - 1
        if k < 0:
            return 0
        return min(k, len(starts) - 1)

    def _rows(self, k: int) -> list[list[float]]:
        cache = self._cache
        if cache[0] == k:
            return cache[1]
        rows = self._table[k].tolist()
        self._cache = (k, rows)
        return rows

    @staticmethod
    def _row_at(r: list[float], tau: float) -> tuple[float, float]:
        """Position and signed velocity of one table row at local time ``tau`` (held before
        0 and after T3)."""
        s = r[_S]
        if tau >= r[_T3]:
            return r[_X1], 0.0
        if tau <= 0.0:
            return r[_X0], s * r[_V0]
        if tau >= r[_T2]:
            rem = r[_T3] - tau
            v = r[_A3] * rem
            return r[_X1] - s * 0.5 * v * rem, s * v
        if tau >= r[_T1]:
            v = r[_VH]
            return r[_X1] - s * (v * (r[_T2] - tau) + r[_D3]), s * v
        v = r[_V0] + r[_A1] * tau
        return r[_X0] + s * (r[_V0] + 0.5 * r[_A1] * tau) * tau, s * v

    def _sample_shaped(self, t: float, pos_out: np.ndarray, vel_out: np.ndarray) -> int:
        m = self._table.shape[0]
        if t >= self.duration:
            for i, r in enumerate(self._rows(m - 1)):
                pos_out[i] = r[_X1]
                vel_out[i] = 0.0
            return m - 1
        t = max(t, 0.0)
        k = self.segment_at(t)
        tau = t - self._starts_list[k]  # type: ignore[index]
        times = self._shaper[0]  # type: ignore[index]
        amps = self._shaper_rows[k]  # type: ignore[index]
        for i, r in enumerate(self._rows(k)):
            x = v = 0.0
            for tj, aj in zip(times, amps):
                a = aj[i]
                if a == 0.0:
                    continue
                xj, vj = self._row_at(r, tau - tj)
                x += a * xj
                v += a * vj
            pos_out[i] = x
            vel_out[i] = v
        return k

    def sample_into(self, t: float, pos_out: np.ndarray, vel_out: np.ndarray) -> int:
        """Write position (eq 28) and velocity (eq 27) at time ``t`` into the given (N,) arrays.

        ``t`` is clamped to [0, duration]; from the end on, the last point is held with v = 0.
        Cheap enough for a 1 kHz loop: a bisection over segment start times and scalar
        arithmetic on the cached rows of the current segment, no array allocation.

        :returns: the segment index.
        """
        if self._shaper is not None:
            return self._sample_shaped(t, pos_out, vel_out)
        m = self._table.shape[0]
        if t >= self.duration:
            rows = self._rows(m - 1)
            for i, r in enumerate(rows):
                pos_out[i] = r[_X1]
                vel_out[i] = 0.0
            return m - 1
        t = max(t, 0.0)
        k = self.segment_at(t)
        tau = t - self._starts_list[k]  # type: ignore[index]
        for i, r in enumerate(self._rows(k)):
            s = r[_S]
            if tau >= r[_T3]:
                x, v = r[_X1], 0.0
            elif tau >= r[_T2]:
                rem = r[_T3] - tau
                v = r[_A3] * rem
                x = r[_X1] - s * 0.5 * v * rem
            elif tau >= r[_T1]:
                v = r[_VH]
                x = r[_X1] - s * (v * (r[_T2] - tau) + r[_D3])
            else:
                v = r[_V0] + r[_A1] * tau
                x = r[_X0] + s * (r[_V0] + 0.5 * r[_A1] * tau) * tau
            pos_out[i] = x
            vel_out[i] = s * v
        return k

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, int]:
        """Position (N,), velocity (N,) and segment index at time ``t`` [s] (clamped)."""
        pos = np.empty(self.n)
        vel = np.empty(self.n)
        k = self.sample_into(t, pos, vel)
        return pos, vel, k

    def sample_many(self, ts: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorized :meth:`sample` over times (T,): positions (T, N), velocities (T, N)."""
        if self._shaper is not None:
            return self._sample_many_shaped(np.asarray(ts, dtype=float))
        t = np.clip(np.asarray(ts, dtype=float), 0.0, self.duration)
        starts = self.segment_start_times
        m = self._table.shape[0]
        k = np.clip(np.searchsorted(starts[:-1], t, side="right") - 1, 0, m - 1)
        tau = (t - starts[k])[:, None]
        g = self._table[k]  # (T, N, 11)
        s = g[..., _S]
        x0, x1, v0, vh = g[..., _X0], g[..., _X1], g[..., _V0], g[..., _VH]
        a1, a3, t1, t2, t3, d3 = g[..., _A1], g[..., _A3], g[..., _T1], g[..., _T2], g[..., _T3], g[..., _D3]
        rem = t3 - tau
        ph3 = tau >= t2
        ph2 = tau >= t1
        speed = np.where(ph3, a3 * rem, np.where(ph2, vh, v0 + a1 * tau))
        pos = np.where(
            ph3,
            x1 - s * 0.5 * a3 * rem * rem,
            np.where(ph2, x1 - s * (vh * (t2 - tau) + d3), x0 + s * (v0 + 0.5 * a1 * tau) * tau),
        )
        done = (tau >= t3) | (t >= self.duration)[:, None]
        pos = np.where(done, x1, pos)
        speed = np.where(done, 0.0, speed)
        return pos, s * speed

    def _sample_many_shaped(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.clip(ts, 0.0, self.duration)
        starts = self.segment_start_times
        m = self._table.shape[0]
        k = np.clip(np.searchsorted(starts[:-1], t, side="right") - 1, 0, m - 1)
        g = self._table[k]  # (T, N, 11)
        s = g[..., _S]
        x0, x1, v0, vh = g[..., _X0], g[..., _X1], g[..., _V0], g[..., _VH]
        a1, a3, t1, t2, t3, d3 = g[..., _A1], g[..., _A3], g[..., _T1], g[..., _T2], g[..., _T3], g[..., _D3]
        end = (t >= self.duration)[:, None]
        pos = np.zeros(g.shape[:2])
        vel = np.zeros(g.shape[:2])
        for tj, aj in zip(*self._shaper):  # type: ignore[misc]
            aj = np.asarray(aj, dtype=float)  # a number, one per actuator (N,), or (M, N)
            if aj.ndim == 2:
                aj = aj[k]  # (T, N)
            tau = np.maximum((t - starts[k] - tj)[:, None], 0.0)
            rem = t3 - tau
            ph3 = tau >= t2
            ph2 = tau >= t1
            speed = np.where(ph3, a3 * rem, np.where(ph2, vh, v0 + a1 * tau))
            p = np.where(
                ph3,
                x1 - s * 0.5 * a3 * rem * rem,
                np.where(ph2, x1 - s * (vh * (t2 - tau) + d3), x0 + s * (v0 + 0.5 * a1 * tau) * tau),
            )
            done = (tau >= t3) | end
            pos += aj * np.where(done, x1, p)
            vel += aj * np.where(done, 0.0, s * speed)
        return pos, vel

    # ------------------------------------------------------------------ stop
    def stop_at(self, t: float) -> Plan:
        """A controlled stop starting at time ``t`` of this plan (the new plan's t = 0).

        Every actuator moving at t decelerates at its a_max of eq 17 for its direction of
        motion (derated, not speed-scaled) to standstill and holds the reached point; the
        others hold. The reached point never passes the end of the segment being run.
        """
        pos, vel, k = self.sample(t)
        speed = np.abs(vel)
        positive = vel > 0
        a = np.where(positive, self._a_pos, self._a_neg)
        s = np.sign(vel)
        t_stop = speed / a
        dist = 0.5 * speed * t_stop
        x1 = pos + s * dist
        # Exactly: dist <= the distance left in the segment (the plan decelerates at most at
        # a_max). Clamp so rounding cannot put the hold point past the waypoint / a limit.
        target = self._table[k, :, _X1]
        x1 = np.where(s > 0, np.minimum(x1, np.maximum(target, pos)), np.where(s < 0, np.maximum(x1, np.minimum(target, pos)), pos))
        table = np.zeros((1, self.n, 11))
        row = table[0]
        row[:, _X0] = pos
        row[:, _X1] = x1
        row[:, _S] = s
        row[:, _V0] = speed
        row[:, _VH] = speed
        row[:, _A3] = np.where(speed > 0, a, 0.0)
        row[:, _T3] = t_stop
        row[:, _D3] = np.abs(x1 - pos)
        origin = self.stopped_in_segment if self.kind == "stop" else k
        return Plan(
            "stop", table, np.array([float(t_stop.max())]), self._a_pos, self._a_neg,
            speed_scale=self.speed_scale, stopped_in_segment=origin,
        )

    # ------------------------------------------------------------------ summary
    def summary(self) -> dict[str, Any]:
        """Whole-plan summary (plain Python types, JSON-ready).

        Keys: ``kind``, ``duration`` [s], ``segment_count``, ``segment_times`` [s],
        ``speed_scale``, ``peak_velocity_out`` / ``peak_velocity_in`` per actuator (largest
        extending / retracting speed, >= 0), ``segment_peak_velocity`` (M x N, signed),
        ``peak_flow`` [m^3/s] and ``segment_peak_flow`` (None without areas).
        """
        v = self.segment_peak_velocity
        return {
            "kind": self.kind,
            "duration": self.duration,
            "segment_count": self.segment_count,
            "segment_times": self.segment_times.tolist(),
            "speed_scale": self.speed_scale,
            "peak_velocity_out": np.maximum(v, 0.0).max(axis=0).tolist(),
            "peak_velocity_in": np.maximum(-v, 0.0).max(axis=0).tolist(),
            "segment_peak_velocity": v.tolist(),
            "peak_flow": self.peak_flow,
            "segment_peak_flow": None if self.segment_peak_flow is None else self.segment_peak_flow.tolist(),
        }

    def __repr__(self) -> str:
        return f"Plan(kind={self.kind!r}, segments={self.segment_count}, duration={self.duration:.6g} s)"


def segment_timing(
    dx: np.ndarray, v_max: np.ndarray, a_max: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eqs 20-24 for a batch of segments.

    :param dx: distances of eq 19 (M, N), >= 0.
    :param v_max: top speed per segment and actuator for its direction (M, N), > 0.
    :param a_max: acceleration limit likewise (M, N), > 0.
    :returns: ``(T^ (M, N), T^_r (M, N), T~ (M,))``.
    """
    t_ramp = v_max / a_max  # eq 20
    t_total = (dx + t_ramp * v_max) / v_max  # eq 21
    tri = t_ramp > 0.5 * t_total  # eq 22 condition, i.e. dx < T_r v_max
    t_hat = np.where(tri, 2.0 * np.sqrt(dx / a_max), t_total)  # eq 22
    tr_hat = np.where(tri, 0.5 * t_hat, t_ramp)  # eq 23
    t_common = t_hat.max(axis=1)  # eq 24
    return t_hat, tr_hat, t_common


def sway_free_timing(
    dx: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, period: float
) -> tuple[np.ndarray, np.ndarray]:
    """Segment times with every ramp a whole number of pendulum periods (module docstring).

    :param dx: distances of eq 19 (M, N); ``v_max``, ``a_max`` the limits (eq 9, 17) (M, N).
    :param period: pendulum period T_p [s], > 0.
    :returns: ``(T^ (M, N), T~ (M,))``: each actuator's shortest time with its best whole
        number of periods per ramp (0 where it stays), and the segment time (eq 24).
    """
    moving = dx > 0
    t_r = v_max / a_max  # eq 20: the paper's ramp; no more than ceil(T_r / T_p) + 1 periods help
    n_hi = int(min(1000, max(1, np.ceil((t_r / period).max(initial=1.0)) + 1)))
    best = np.full(dx.shape, np.inf)
    for n in range(1, n_hi + 1):
        ramp = n * period
        t_n = np.maximum(np.maximum(2.0 * ramp, dx / v_max + ramp), ramp + dx / (a_max * ramp))
        np.minimum(best, t_n, out=best)
    t_hat = np.where(moving, best, 0.0)
    return t_hat, t_hat.max(axis=1)


def sway_free_ramps(
    dx: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, period: float, t_common: np.ndarray
) -> np.ndarray:
    """Per segment and actuator (M, N), the ramp n T_p [s] that fits the segment time
    ``t_common`` (M,) within v_max and a_max with the least acceleration (0 where it stays)."""
    moving = dx > 0
    t = t_common[:, None] * (1.0 + 1e-12) + 1e-12
    n_hi = int(min(1000, max(1, np.floor((t_common.max(initial=0.0)) / (2.0 * period)) + 1)))
    ramp_out = np.zeros(dx.shape)
    best_acc = np.full(dx.shape, np.inf)
    for n in range(1, n_hi + 1):
        ramp = n * period
        fits = (2.0 * ramp <= t) & (dx / v_max + ramp <= t) & (ramp + dx / (a_max * ramp) <= t)
        with np.errstate(divide="ignore", invalid="ignore"):
            acc = dx / ((t_common[:, None] - ramp) * ramp)
        better = moving & fits & (acc < best_acc)
        ramp_out = np.where(better, ramp, ramp_out)
        best_acc = np.where(better, acc, best_acc)
    return ramp_out


#: Elements of one block of :func:`sway_free_spacing`'s fit test (booleans; a few such arrays live at once).
_SPACING_TEST_SIZE = 4_000_000


def _spacing_least_times(
    dx: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, spacing: np.ndarray
) -> np.ndarray:
    """Per segment, actuator and ramp spacing c ((K,) [s]), the least segment time with the
    slow-down starting c after the speed-up (M, N, K) [s]: c + dx / (a_max c) (eq 17 on the
    ramp T - c); inf where c < dx / v_max (eq 9 on the plateau speed dx / c) or c < sqrt(dx /
    a_max) (the ramp would outlast the spacing)."""
    c = spacing[None, None, :]
    d, v, a = dx[..., None], v_max[..., None], a_max[..., None]
    ok = (c * v >= d * (1.0 - 1e-12)) & (c * c * a >= d * (1.0 - 1e-12))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ok, c + d / (a * c), np.inf)


def _at_most(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a <= b up to the rounding of the time sums (relative and absolute 1e-9)."""
    return a <= b * (1.0 + 1e-9) + 1e-9


def _spacing_fits(least: np.ndarray, spacing: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Which spacings c (K,) fit a segment time ``t`` (broadcast against ``least`` (..., K)):
    least time <= t <= 2 c (a ramp t - c no longer than the spacing)."""
    return _at_most(least, t) & _at_most(t, 2.0 * spacing)


def sway_free_spacing(
    dx: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, period: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segment times and ramps for ``spacing`` (module docstring): each moving actuator's
    slow-down starts a whole number k of pendulum periods after its speed-up, or, where no
    spacing fits the common time, its ramps last whole periods (``ramps``).

    A trapezoid's acceleration is +a on [0, T_r] and -a on [T - T_r, T]; the swings the two
    pulses leave cancel exactly when T - T_r = k T_p, whatever T_r is. With spacing c = k T_p
    an actuator fits any segment time T in [c + dx / (a_max c), 2 c] with c >= dx / v_max (eq 9,
    17); with ramps n T_p any T from the least time of :func:`sway_free_timing` on. T~ (eq 24)
    is the least time at which every moving actuator has an option; each then takes the one with
    the least acceleration dx / (T_r (T~ - T_r)).

    :param dx: distances of eq 19 (M, N); ``v_max``, ``a_max`` the limits (eq 9, 17) (M, N).
    :param period: pendulum period T_p [s], > 0.
    :returns: ``(T^ (M, N), T~ (M,), T^_r (M, N))``: each actuator's own least time, the segment
        time, each actuator's ramp at T~ (0 where it stays).
    """
    moving = dx > 0
    t_ramps = np.where(moving, sway_free_timing(dx, v_max, a_max, period)[0], 0.0)
    # Past the ramps' least time every actuator fits anyway: no larger spacing is needed.
    k_hi = int(min(1000, max(1, np.ceil(t_ramps.max(initial=0.0) / period))))
    spacing = period * np.arange(1, k_hi + 1, dtype=float)
    least = _spacing_least_times(dx, v_max, a_max, spacing)  # (M, N, K)
    t_hat = np.where(moving, np.minimum(t_ramps, least.min(axis=2)), 0.0)
    m, n = dx.shape
    # T~ is one of the options' least times (the least point of an intersection of unions of
    # intervals is a left end): try them all, keep the least that every actuator fits. The
    # test is (segments, candidates, actuators, spacings): a block of segments at a time, so a
    # long list on a short rope stays within some tens of MB.
    cand = np.concatenate([t_ramps, least.reshape(m, -1)], axis=1)  # (M, C)
    cand = np.where(moving.any(axis=1, keepdims=True) & (cand >= t_hat.max(axis=1, keepdims=True)), cand, np.inf)
    t_common = np.zeros(m)
    block = max(1, _SPACING_TEST_SIZE // (cand.shape[1] * n * spacing.size))
    for i in range(0, m, block):
        sl = slice(i, i + block)
        t = cand[sl, :, None, None]  # (B, C, 1, 1)
        fits = (
            ~moving[sl, None]
            | _at_most(t_ramps[sl, None], t[..., 0])
            | _spacing_fits(least[sl, None], spacing, t).any(axis=3)
        ).all(axis=2) & np.isfinite(cand[sl])
        t_common[sl] = np.where(moving[sl].any(axis=1), np.where(fits, cand[sl], np.inf).min(axis=1), 0.0)
    tc = t_common[:, None, None]
    r_spacing = np.where(_spacing_fits(least, spacing, tc), tc - spacing, np.nan)  # (M, N, K)
    r_ramps = sway_free_ramps(dx, v_max, a_max, period, t_common)
    options = np.concatenate([r_spacing, np.where(r_ramps > 0, r_ramps, np.nan)[..., None]], axis=2)
    gentleness = np.where(np.isnan(options), -np.inf, options * (tc - options))
    best = np.take_along_axis(options, gentleness.argmax(axis=2)[..., None], axis=2)[..., 0]
    tr_hat = np.where(moving, np.minimum(best, 0.5 * t_common[:, None]), 0.0)
    return t_hat, t_common, tr_hat


def spacing_slew_zv_booms(
    dx: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, period: float, slew: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segment times and ramps for ``spacing+zv_booms`` (module docstring): the slew (column
    ``slew``) by :func:`sway_free_spacing`'s options over the whole segment time S; every other
    actuator by its eq 22-23 trapezoid in S - T_p / 2, to be convolved with the ZV shaper.

    S is the least time at or above every boom's T^_i (eq 22) + T_p / 2 at which the slew has an
    option (a spacing or whole-period ramps).

    :param dx: distances of eq 19 (M, N); ``v_max``, ``a_max`` the limits (eq 9, 17) (M, N).
    :param period: pendulum period T_p [s], > 0.
    :param slew: the slew's column.
    :returns: ``(T^ (M, N), S - T_p / 2 (M,), T^_r (M, N))`` in the booms' time (the slew's row
        lasts T_p / 2 longer): each actuator's own least time, the booms' row time, each
        actuator's ramp (0 where it stays).
    """
    half = 0.5 * period  # the ZV shaper's length
    moving = dx > 0
    t_hat, tr_hat, _ = segment_timing(dx, v_max, a_max)  # eqs 20-23, the booms' trapezoids
    t_hat = np.where(moving, t_hat, 0.0)
    boom = np.ones(dx.shape[1], dtype=bool)
    boom[slew] = False
    lower = np.where(moving[:, boom].any(axis=1), t_hat[:, boom].max(axis=1, initial=0.0) + half, 0.0)  # (M,)
    d, v, a = dx[:, slew:slew + 1], v_max[:, slew:slew + 1], a_max[:, slew:slew + 1]  # (M, 1)
    s_moving = moving[:, slew]
    t_ramps = np.where(s_moving, sway_free_timing(d, v, a, period)[0][:, 0], 0.0)  # (M,)
    k_hi = int(min(1000, max(1, np.ceil(max(t_ramps.max(initial=0.0), lower.max(initial=0.0)) / period))))
    spacing = period * np.arange(1, k_hi + 1, dtype=float)
    least = _spacing_least_times(d, v, a, spacing)[:, 0, :]  # (M, K)
    own = np.minimum(t_ramps, least.min(axis=1, initial=np.inf))  # the slew's least time
    m = dx.shape[0]
    # S: the least candidate (the lower bound, or a left end of one of the slew's options) at or
    # above both bounds that the slew fits; a block of segments at a time (as sway_free_spacing).
    cand = np.concatenate([lower[:, None], t_ramps[:, None], least], axis=1)  # (M, C)
    floor = np.maximum(lower, np.where(s_moving, own, 0.0))[:, None]
    cand = np.where(cand >= floor * (1.0 - 1e-12), cand, np.inf)
    seg = np.where(s_moving, np.inf, lower)
    block = max(1, _SPACING_TEST_SIZE // (cand.shape[1] * spacing.size))
    for i in range(0, m, block):
        sl = slice(i, i + block)
        t = cand[sl, :, None]  # (B, C, 1)
        fits = (_at_most(t_ramps[sl, None], t[..., 0]) | _spacing_fits(least[sl, None], spacing, t).any(axis=2))
        fits &= np.isfinite(cand[sl])
        seg[sl] = np.where(s_moving[sl], np.where(fits, cand[sl], np.inf).min(axis=1), seg[sl])
    # the slew's ramp at S: the gentlest of its options there (as sway_free_spacing)
    sc = seg[:, None]
    r_spacing = np.where(_spacing_fits(least, spacing, sc), sc - spacing, np.nan)  # (M, K)
    r_ramps = sway_free_ramps(d, v, a, period, seg)[:, 0]
    options = np.concatenate([r_spacing, np.where(r_ramps > 0, r_ramps, np.nan)[:, None]], axis=1)
    gentleness = np.where(np.isnan(options), -np.inf, options * (sc - options))
    best = np.take_along_axis(options, gentleness.argmax(axis=1)[:, None], axis=1)[:, 0]
    tr_hat = np.where(moving, tr_hat, 0.0)
    tr_hat[:, slew] = np.where(s_moving, np.minimum(best, 0.5 * seg), 0.0)
    t_hat[:, slew] = np.where(s_moving, own - half, 0.0)
    booms_time = np.where(moving.any(axis=1), seg - half, 0.0)
    return t_hat, booms_time, tr_hat


def zv_everywhere_within(every_time: np.ndarray, booms_time: np.ndarray, paper_time: np.ndarray,
                         factor: float, shaper_length: float) -> np.ndarray:
    """``spacing+zv_fit``'s choice per segment (M,): True where ZV shapes every actuator
    (``spacing+zv``, unshaped time ``every_time`` (M,) [s]), False where only the booms
    (``spacing+zv_booms``, ``booms_time`` (M,) [s]); both add the ZV shaper's ``shaper_length``
    [s] to each segment.

    Every segment takes ZV on all actuators while the plan's total time stays within ``factor``
    times the paper's (eq 24's times ``paper_time`` (M,)); past that, the shortest segments by
    the paper switch to ZV on the booms first, until the total fits (or none is left to switch).
    Why the shortest: on a short move the linkage's Jacobian changes little, so the booms' own
    ZV cancels their swing there (bench/results.md), and a shaper's fixed length costs most of
    a short segment; on a long move the tool's radial acceleration follows the changing
    Jacobian, which ZV on the booms in actuator space does not cancel, and the shaper's share
    of the segment is small.
    """
    every = np.ones(every_time.shape, dtype=bool)
    saving = np.maximum(every_time - booms_time, 0.0)
    excess = float(every_time.sum() + shaper_length * every_time.size - factor * paper_time.sum())
    if excess <= 0.0:
        return every
    order = [i for i in np.argsort(paper_time, kind="stable") if saving[i] > 0.0]
    for i in order:
        every[i] = False
        excess -= saving[i]
        if excess <= 0.0:
            break
    return every


def plan_waypoints(
    start: Sequence[float] | np.ndarray,
    waypoints: Any,
    cfg: PlannerConfig,
    speed_scale: float = 1.0,
) -> Plan:
    """Plan the chain of segments start -> waypoints[0] -> ... -> waypoints[M-1] (eqs 18-28).

    :param start: start point (N,) [rad or m], normally the measured position.
    :param waypoints: (M, N) array-like, configured actuator order.
    :param cfg: limits, request size, pump budget.
    :param speed_scale: scale of the derated top speeds, in (0, 1] (see module docstring).
    :raises PlanError: naming the waypoint index and the problem.
    """
    limits = cfg.limits
    scale = check_speed_scale(speed_scale)
    x_start = check_start(start, limits)
    wp = check_waypoints(waypoints, limits, cfg.max_waypoints)
    m, n = wp.shape
    x0 = np.empty_like(wp)
    x0[0] = x_start
    x0[1:] = wp[:-1]
    d = wp - x0
    positive = d > 0
    dx = np.abs(d)  # eq 19
    v = cfg.v_limit(positive) * scale  # eq 9 and the speed scale
    a = cfg.a_limit(positive) * scale  # eq 17 on the scaled speed
    t_hat, tr_hat, t_common = segment_timing(dx, v, a)
    unsuppressed = float(t_common.sum())
    period = cfg.sway_period
    shaper = None
    if period > 0.0:
        if cfg.sway_method.startswith("ramps"):
            t_hat, t_common = sway_free_timing(dx, v, a, period)
            tr_hat = sway_free_ramps(dx, v, a, period, t_common)
        elif cfg.sway_method in _SLEW_METHODS:
            slew = cfg.limits.names.index(SLEW)
            paper_time = t_common
            t_hat, t_common, tr_hat = spacing_slew_zv_booms(dx, v, a, period, slew)
            slew_whole = t_common > 0.0  # segments whose slew row lasts the whole segment
            if cfg.sway_method == "spacing+zv_fit":
                a_hat, a_common, a_tr = sway_free_spacing(dx, v, a, period)
                every = zv_everywhere_within(a_common, t_common, paper_time, cfg.sway_time_factor, 0.5 * period)
                t_hat = np.where(every[:, None], a_hat, t_hat)
                t_common = np.where(every, a_common, t_common)
                tr_hat = np.where(every[:, None], a_tr, tr_hat)
                slew_whole &= ~every
        elif cfg.sway_method.startswith("spacing"):
            t_hat, t_common, tr_hat = sway_free_spacing(dx, v, a, period)
        if cfg.sway_method in _SLEW_METHODS:
            # per segment and actuator: a slew planned over the whole segment 1, 0 (its spacing
            # profile unshaped); every other row 1/2, 1/2 (ZV)
            zt, za = zv_shaper(period)
            first = np.full((m, n), za[0])
            first[:, slew] = np.where(slew_whole, 1.0, za[0])
            shaper = (zt, (first, 1.0 - first))
        elif cfg.sway_method in ("zv", "ramps+zv", "spacing+zv"):
            shaper = zv_shaper(period)
        elif cfg.sway_method == "zvd":
            shaper = zvd_shaper(period)
    area = cfg.areas(positive)
    if cfg.budget_enabled and area is not None:
        t_common = stretch_for_budget(t_common, dx, tr_hat, area, cfg.pump_flow_max)
    moving = dx > 0
    # Each actuator's row lasts the segment's unshaped time; with spacing+zv_booms the slew's
    # lasts the whole segment (its shaper amplitudes are 1, 0).
    row_time = np.repeat(t_common[:, None], n, axis=1)
    if cfg.sway_method in _SLEW_METHODS and period > 0.0:
        row_time[:, slew] = np.where(slew_whole, t_common + shaper[0][-1], row_time[:, slew])  # type: ignore[index]
    # eq 25; dx = 0 gives v^ = 0 (the 0/0 of an all-still segment included).
    denom = np.where(moving, row_time - tr_hat, 1.0)
    v_hat = np.where(moving, dx / denom, 0.0)
    # Mathematically v^ <= v_max and v^ / T^_r <= a_max; clip the last-ulp excess of rounding.
    v_hat = np.minimum(v_hat, np.minimum(v, a * tr_hat))
    acc = np.where(moving, v_hat / np.where(moving, tr_hat, 1.0), 0.0)
    ramp = np.where(moving, tr_hat, 0.0)

    table = np.empty((m, n, 11))
    table[:, :, _X0] = x0
    table[:, :, _X1] = wp
    table[:, :, _S] = np.sign(d)  # eq 27
    table[:, :, _V0] = 0.0
    table[:, :, _VH] = v_hat
    table[:, :, _A1] = acc
    table[:, :, _A3] = acc
    table[:, :, _T1] = ramp
    table[:, :, _T2] = row_time - ramp
    table[:, :, _T3] = row_time
    table[:, :, _D3] = 0.5 * v_hat * ramp
    flow = None if area is None else peak_flow(v_hat, area)
    seg_times = t_common if shaper is None else t_common + shaper[0][-1]
    return Plan(
        "path", table, seg_times, cfg._a_pos, cfg._a_neg, speed_scale=scale,
        segment_peak_flow=flow, ramp_times=ramp, min_times=t_hat if shaper is None else t_hat + shaper[0][-1],
        sway_period=period, unsuppressed_duration=unsuppressed if period > 0.0 else None, shaper=shaper,
    )

"""Goal execution of the path node, as a pure state machine (no rclpy, no messages).

The node's setpoint loop thread owns a :class:`PathExecutive` and calls :meth:`tick` every
period; service and action callbacks (the executor thread) hand it requests through a
one-slot hand-off (:meth:`request_stop`, :meth:`start`, :meth:`init_hold`). Only the loop
thread changes the schedule, so the setpoint stream is continuous by construction: a stop is
computed by the loop at its own tick from the exact state it last published.

Behaviour (for users: the README, section "What happens to a goal"):

- Idle: the hold setpoint (the first measured position, then the end of the last goal or
  stop) is published continuously, so the controller always has a fresh one.
- A goal while idle starts at once from the measured position (planned by the caller).
- Stop: every actuator decelerates within its a_max (eq 17) to standstill (Plan.stop_at) and
  the reached setpoint is held (anchored to the setpoint, not to the measured position, since
  hydraulics track with large errors). The goal ends as ABORTED with the stop's reason.
- Preemption (a new goal while moving): the caller asks for a controlled stop, waits for the
  loop to compute it (one period), plans the new goal from the stop's end point and hands it
  over; the old goal keeps STOPPING until standstill, ends ABORTED "preempted by goal N", and
  the new goal starts from that very point (no jump in position or velocity).
- Cancel of a goal that waits behind a preemption stop drops it; cancel of the moving goal is
  a controlled stop.

Supervision of a running goal against the measured position (:class:`Tolerances`; what
joint_trajectory_controller users know as path / goal tolerances and goal_time). The caller
passes the newest measured position and its age into every :meth:`tick`:

- Path tolerance: while a goal runs (MOVING, settling included, or STOPPING) and the state is
  fresh, |setpoint - measured| above ``path`` on any actuator ends the goal ABORTED, naming the
  actuator, and the setpoint becomes a hold of the *measured* position with v = 0. Why not the
  setpoint, as after a stop: the crane did not follow (the controller's state watchdog sent the
  valves to 0, an e-stop, a stuck valve), the controller resumes only from a fresh setpoint near
  the measured position, and a hold there is reached without a jump. A goal queued behind a stop
  is dropped (its plan starts at that stop's end, where the crane is not).
- Stale state: no actuator_state within ``state_timeout`` while a goal runs ends it ABORTED and
  holds the last setpoint (nothing newer is known); once a fresh state arrives the hold is
  re-anchored to the measured position (the controller went neutral meanwhile, the crane is
  wherever it stopped).
- Goal tolerance: when the plan's time is over the goal stays MOVING ("settling") until every
  actuator is within ``goal`` of the last waypoint and, where ``stopped_velocity`` is set, moves
  slower than it (DONE: the crane is there *and* stopped, as JTC's stopped_velocity_tolerance; a
  boom still ringing on its oil columns is not done, and the next goal is planned from rest at
  the measured position), or ends ABORTED after ``goal_time`` naming the actuator; either way
  the last waypoint stays held (standard JTC behaviour: the crane is near it and the controller
  keeps closing the error).
- A tolerance of 0 turns that check off for that actuator; ``goal_time`` 0 waits without limit.

Thread safety: requests are put by one thread (the executor); the slot is lock-protected;
:attr:`snapshot` is an immutable object replaced atomically; events go through a deque and a
``notify`` callable (the node triggers a guard condition with it).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from kbcrane_base.slot import LatestSlot
from kbcrane_path.planner import Plan, PlannerConfig

_NS = 1_000_000_000


class PathState(IntEnum):
    """Values of kbcrane_msgs/PathStatus.state."""

    IDLE = 0
    MOVING = 1
    STOPPING = 2
    DONE = 3
    ABORTED = 4
    REJECTED = 5


class AbortKind(IntEnum):
    """Why the executive itself ended a goal (counted for diagnostics)."""

    PATH_TOLERANCE = 0
    STATE_TIMEOUT = 1
    GOAL_TOLERANCE = 2


@dataclass(frozen=True)
class Tolerances:
    """Supervision of a running goal against the measured position. Units: [rad, m], [s].

    The default supervises nothing (the pure planner tests, tools without a measurement).
    """

    #: Per actuator: max |setpoint - measured| while a goal runs; 0 = off; () = all off.
    path: tuple[float, ...] = ()
    #: Per actuator: max |last waypoint - measured| for DONE; 0 = off; () = all off (DONE when
    #: the plan's time is over, as before supervision existed).
    goal: tuple[float, ...] = ()
    #: Time after the plan's end to get within ``goal``; 0 = no limit (as in JTC).
    goal_time: float = 0.0
    #: The measured position is fresh up to this age; older while a goal runs: ABORTED.
    #: inf = never stale.
    state_timeout: float = math.inf
    #: Per actuator: max |measured velocity| for DONE [rad/s, m/s]; 0 = off; () = all off.
    stopped_velocity: tuple[float, ...] = ()


@dataclass
class Goal:
    """An accepted goal: its id, its plan (from the point it starts at), where it came from."""

    goal_id: int
    plan: Plan
    source: str = "service"  #: "service" or "action"
    started_ns: int = 0  #: monotonic time its motion started (0 = not yet)
    stop_reason: str = ""  #: why it is stopping / was stopped


@dataclass(frozen=True)
class Snapshot:
    """What the loop is doing, for status and feedback (immutable; replaced on every change).

    ``plan`` sampled at ``(now_ns - t0_ns) / 1e9`` gives the setpoint being published.
    """

    state: PathState  #: IDLE (holding), MOVING or STOPPING
    goal: Goal | None  #: the goal moving or stopping, None when holding
    plan: Plan | None  #: the plan being sampled (the goal's, a stop, or a hold); None before any state
    t0_ns: int  #: monotonic start time of ``plan``
    last_goal_id: int  #: the goal whose setpoint is published (0 before the first goal)
    queued: Goal | None  #: a goal waiting for the current stop to end
    settling: bool = False  #: MOVING past the plan's end, waiting for the goal tolerance

    @property
    def moving(self) -> bool:
        return self.state in (PathState.MOVING, PathState.STOPPING)


@dataclass(frozen=True)
class Event:
    """A goal's state change, for path_status and action results."""

    state: PathState
    goal: Goal
    message: str
    t_ns: int


@dataclass
class StopTicket:
    """A pending stop request; the loop fills it in and sets ``done``."""

    reason: str
    goal_id: int | None = None  #: cancel only this goal (None: whatever moves)
    done: threading.Event = field(default_factory=threading.Event)
    state_before: PathState = PathState.IDLE
    end: np.ndarray | None = None  #: where the stop (or the hold) ends
    stop_duration: float = 0.0  #: [s] from the request's tick to standstill
    stopped_goal: int = 0  #: goal that is now stopping (0 = none)
    dropped_goal: int = 0  #: queued goal that was dropped (0 = none)

    def wait(self, timeout: float) -> bool:
        """Wait until the loop handled the request; False on timeout."""
        return self.done.wait(timeout)


@dataclass(frozen=True)
class _Start:
    goal: Goal


@dataclass(frozen=True)
class _InitHold:
    position: np.ndarray


class PathExecutive:
    """The loop-side schedule: which plan is sampled, since when, for which goal.

    :param cfg: planner configuration (for hold plans; actuator names and units for messages).
    :param notify: called (from the loop thread) after events were queued; must be cheap
        and thread-safe (the node passes a guard condition's ``trigger``).
    :param tolerances: supervision of running goals (default: none).
    :raises ValueError: a tolerance list of the wrong length or with a negative entry.
    """

    def __init__(
        self, cfg: PlannerConfig, notify: Callable[[], None] | None = None, tolerances: Tolerances | None = None
    ) -> None:
        self.cfg = cfg
        self._notify = notify or (lambda: None)
        self._slot: LatestSlot[object] = LatestSlot()
        self.events: deque[Event] = deque(maxlen=1000)
        self._plan: Plan | None = None
        self._t0 = 0
        self._state = PathState.IDLE
        self._goal: Goal | None = None
        self._queued: Goal | None = None
        self._last_goal_id = 0
        self._segment = 0
        self.snapshot = Snapshot(PathState.IDLE, None, None, 0, 0, None)
        # Supervision. Off entries are inf so one vectorized comparison covers all actuators.
        n = cfg.limits.n
        self.tolerances = tol = tolerances or Tolerances()
        self._names = cfg.limits.names
        self._units = cfg.limits.units
        self._path_tol = self._tolerance_array(tol.path, n, "path")
        self._goal_tol = self._tolerance_array(tol.goal, n, "goal")
        self._stop_tol = self._tolerance_array(tol.stopped_velocity, n, "stopped velocity")
        self._path_on = bool(np.isfinite(self._path_tol).any())
        self._stop_on = bool(np.isfinite(self._stop_tol).any())
        #: a goal settles past the plan's end (goal tolerance or standstill checked)
        self._settles = bool(np.isfinite(self._goal_tol).any()) or self._stop_on
        if not (tol.goal_time >= 0.0 and tol.state_timeout > 0.0):
            raise ValueError(f"goal_time must be >= 0 and state_timeout > 0, got {tol.goal_time}, {tol.state_timeout}")
        self._goal_time_ns = round(tol.goal_time * _NS) if math.isfinite(tol.goal_time) else 0
        self._err = np.zeros(n)  # preallocated: the per-tick check allocates no array
        self._over = np.zeros(n, dtype=bool)
        self._speed = np.zeros(n)  # |measured velocity|, settling only
        self._fast = np.zeros(n, dtype=bool)
        self._settling = False
        self._settle_start_ns = 0
        self._settle_announced = False
        self._reanchor = False  #: after a stale-state abort: hold the measured position once fresh
        self._hold_segment = 0  #: segment reported while holding after an abort
        #: Goals ended by the executive itself, per :class:`AbortKind` (read by diagnostics).
        self.aborts = [0, 0, 0]
        self.last_abort = ""  #: message of the newest of those aborts

    @staticmethod
    def _tolerance_array(values: tuple[float, ...], n: int, what: str) -> np.ndarray:
        if len(values) == 0:
            return np.full(n, math.inf)
        if len(values) != n:
            raise ValueError(f"{what} tolerance has {len(values)} values, expected {n}")
        arr = np.array(values, dtype=float)
        if not np.all(arr >= 0.0):
            raise ValueError(f"{what} tolerance must be >= 0 (0 = off), got {list(values)}")
        return np.where(arr > 0.0, arr, math.inf)

    # ------------------------------------------------------------------ requests (any thread)
    def init_hold(self, position: np.ndarray) -> None:
        """Hold ``position`` (the first measured one) until the first goal; ignored later."""
        self._slot.put_if_empty(_InitHold(np.array(position, dtype=float)))

    def start(self, goal: Goal) -> None:
        """Run ``goal`` now, or after the stop in progress (its plan starts at that stop's end)."""
        self._slot.put(_Start(goal))

    def request_stop(self, reason: str, goal_id: int | None = None) -> StopTicket:
        """Ask for a controlled stop; ``ticket.wait(timeout)`` returns once the loop did it."""
        ticket = StopTicket(reason=reason, goal_id=goal_id)
        self._slot.put(ticket)
        return ticket

    # ------------------------------------------------------------------ loop thread
    def tick(
        self,
        now_ns: int,
        pos_out: np.ndarray,
        vel_out: np.ndarray,
        measured: np.ndarray | None = None,
        state_age: float = math.inf,
        measured_velocity: np.ndarray | None = None,
    ) -> bool:
        """Handle a pending request, advance the schedule, sample the setpoint at ``now_ns``,
        and supervise a running goal against ``measured``.

        :param now_ns: monotonic time of the tick [ns].
        :param measured: newest measured position (N,) [rad, m], or None when none is known;
            pass it on every tick (a goal handed over by a request is supervised from the
            tick that starts it).
        :param state_age: its age at ``now_ns`` [s] (inf when none).
        :param measured_velocity: the velocity (N,) [rad/s, m/s] of the same actuator_state, or
            None when it carries none (then a stopped-velocity check cannot pass).
        :returns: False while there is nothing to publish (no state yet), else True with
            ``pos_out`` / ``vel_out`` filled in; :attr:`segment`, :attr:`goal_id` and
            :attr:`moving` describe the sample.
        """
        req = self._slot.take()
        if req is not None:
            self._handle(req, now_ns)
        plan = self._plan
        if plan is None:
            return False
        if self._state != PathState.IDLE and not self._settling and now_ns - self._t0 >= plan.duration * _NS:
            if self._state == PathState.MOVING and self._settles:
                # The plan's time is over; the goal is over once the crane is there.
                self._settling = True
                self._settle_start_ns = self._t0 + round(plan.duration * _NS)
                self._settle_announced = False
                self._publish_snapshot()
            else:
                self._finish(now_ns)
                plan = self._plan
                assert plan is not None
        self._sample(plan, now_ns, pos_out, vel_out)
        if self._state != PathState.IDLE:
            self._supervise(now_ns, pos_out, vel_out, measured, state_age, measured_velocity)
        elif self._reanchor and measured is not None and state_age <= self.tolerances.state_timeout:
            # State is back after a stale-state abort: hold where the crane actually is.
            self._reanchor = False
            self._hold(measured, now_ns, pos_out, vel_out)
        return True

    @property
    def segment(self) -> int:
        """Segment of the goal the last sample belongs to."""
        return self._segment

    @property
    def goal_id(self) -> int:
        return self._last_goal_id

    @property
    def moving(self) -> bool:
        return self._state != PathState.IDLE

    @property
    def wants_state(self) -> bool:
        """True while :meth:`tick` uses the measured position (a goal runs, or a re-anchor waits)."""
        return self._state != PathState.IDLE or self._reanchor

    # ------------------------------------------------------------------ internals
    def _sample(self, plan: Plan, now_ns: int, pos_out: np.ndarray, vel_out: np.ndarray) -> None:
        k = plan.sample_into((now_ns - self._t0) / _NS, pos_out, vel_out)
        if plan.kind == "stop" and plan.stopped_in_segment is not None:
            k = plan.stopped_in_segment
        elif plan.kind == "hold":
            k = self._hold_segment
        self._segment = k

    def _supervise(
        self, now_ns: int, pos_out: np.ndarray, vel_out: np.ndarray, measured: np.ndarray | None, age: float,
        velocity: np.ndarray | None = None,
    ) -> None:
        """Path tolerance, stale state and (past the plan's end) goal tolerance and standstill of
        the running goal."""
        tol = self.tolerances
        goal = self._goal
        assert goal is not None
        if measured is None or not age <= tol.state_timeout:
            if age > tol.state_timeout:
                what = "no actuator_state received" if not math.isfinite(age) else f"actuator_state {age:.3f} s old"
                self._abort(AbortKind.STATE_TIMEOUT, now_ns, f"goal {goal.goal_id}: {what} (> state_timeout "
                            f"{tol.state_timeout:g} s); holding the last setpoint until it returns",
                            pos_out, pos_out, vel_out)
                self._reanchor = True
            elif self._settling and self._goal_time_ns and now_ns - self._settle_start_ns >= self._goal_time_ns:
                self._abort(AbortKind.GOAL_TOLERANCE, now_ns, f"goal {goal.goal_id}: no measured position to check "
                            f"the goal tolerance within goal_time {tol.goal_time:g} s")
            return
        if not (self._path_on or self._settling):
            return
        err, over = self._err, self._over
        np.subtract(pos_out, measured, out=err)
        np.abs(err, out=err)
        if self._path_on:
            np.greater(err, self._path_tol, out=over)
            if over.any():
                i = self._worst(self._path_tol)
                self._abort(AbortKind.PATH_TOLERANCE, now_ns, f"goal {goal.goal_id}: path tolerance exceeded on "
                            f"{self._describe(i, self._path_tol)}; holding the measured position",
                            measured, pos_out, vel_out)
                return
        if not self._settling:
            return
        np.greater(err, self._goal_tol, out=over)
        still = self._still(velocity)
        settle = (now_ns - self._settle_start_ns) / _NS
        if not over.any() and still:
            what = "within goal_tolerance and stopped" if self._stop_on else "within goal_tolerance"
            self._finish(now_ns, f" ({what} {settle:.3f} s after the plan's end)")
        elif self._goal_time_ns and now_ns - self._settle_start_ns >= self._goal_time_ns:
            if over.any():
                i = self._worst(self._goal_tol)
                why = f"goal tolerance not reached within goal_time {tol.goal_time:g} s on {self._describe(i, self._goal_tol)}"
            else:
                why = f"not stopped within goal_time {tol.goal_time:g} s: {self._describe_motion(velocity)}"
            self._abort(AbortKind.GOAL_TOLERANCE, now_ns, f"goal {goal.goal_id}: {why}; holding the last waypoint")
        elif not self._settle_announced:
            self._settle_announced = True
            if over.any():
                why = self._describe(self._worst(self._goal_tol), self._goal_tol)
            else:
                why = f"within goal_tolerance, {self._describe_motion(velocity)}"
            self._event(PathState.MOVING, goal, f"goal {goal.goal_id}: settling, {why}", now_ns)
            self._notify()

    def _still(self, velocity: np.ndarray | None) -> bool:
        """Every checked actuator slower than its stopped-velocity tolerance (True when off)."""
        if not self._stop_on:
            return True
        if velocity is None:
            return False
        np.abs(velocity, out=self._speed)
        np.greater(self._speed, self._stop_tol, out=self._fast)
        return not self._fast.any()

    def _describe_motion(self, velocity: np.ndarray | None) -> str:
        if velocity is None:
            return "no measured velocity in actuator_state to check stopped_velocity_tolerance"
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.isfinite(self._stop_tol), self._speed / self._stop_tol, -1.0)
        i = int(np.argmax(ratio))
        unit = f"{self._units[i]}/s" if i < len(self._units) else ""
        return f"{self._names[i]} still moving: |v| = {self._speed[i]:.4g} {unit} > {self._stop_tol[i]:.4g} {unit}"

    def _worst(self, tolerance: np.ndarray) -> int:
        """The actuator furthest beyond its tolerance (by ratio), from the last check's errors."""
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.isfinite(tolerance), self._err / tolerance, -1.0)
        return int(np.argmax(ratio))

    def _describe(self, i: int, tolerance: np.ndarray) -> str:
        unit = self._units[i] if i < len(self._units) else ""
        rel = ">" if self._err[i] > tolerance[i] else "<="
        return f"{self._names[i]}: |e| = {self._err[i]:.4g} {unit} {rel} {tolerance[i]:.4g} {unit}"

    def _hold(self, position: np.ndarray, now_ns: int, pos_out: np.ndarray, vel_out: np.ndarray) -> None:
        """Hold ``position`` (copied) from now on, v = 0, and write it into the outputs already."""
        self._plan = Plan.hold(position, self.cfg)
        self._t0 = now_ns
        self._hold_segment = self._segment
        self._sample(self._plan, now_ns, pos_out, vel_out)
        self._publish_snapshot()

    def _abort(
        self, kind: AbortKind, now_ns: int, message: str, hold_at: np.ndarray | None = None,
        pos_out: np.ndarray | None = None, vel_out: np.ndarray | None = None,
    ) -> None:
        """End the running goal (and drop a queued one), then hold ``hold_at`` from this tick on
        (None: keep sampling the finished plan, i.e. hold its last waypoint)."""
        goal = self._goal
        assert goal is not None
        self._event(PathState.ABORTED, goal, message, now_ns)
        queued, self._queued = self._queued, None
        if queued is not None:
            # Planned from the stop's end, where the crane is not: it cannot start.
            self._event(PathState.ABORTED, queued, f"goal {queued.goal_id}: dropped before it started, goal "
                        f"{goal.goal_id} aborted", now_ns)
        self.aborts[kind] += 1
        self.last_abort = message
        self._goal = None
        self._state = PathState.IDLE
        self._settling = False
        if hold_at is not None:
            assert pos_out is not None and vel_out is not None
            self._hold(hold_at, now_ns, pos_out, vel_out)
        self._publish_snapshot()
        self._notify()

    def _publish_snapshot(self) -> None:
        self.snapshot = Snapshot(self._state, self._goal, self._plan, self._t0, self._last_goal_id, self._queued,
                                 self._settling)

    def _event(self, state: PathState, goal: Goal, message: str, now_ns: int) -> None:
        self.events.append(Event(state, goal, message, now_ns))

    def _begin(self, goal: Goal, t0: int, now_ns: int) -> None:
        self._plan = goal.plan
        self._t0 = t0
        self._goal = goal
        goal.started_ns = t0
        self._state = PathState.MOVING
        self._settling = False
        self._reanchor = False  # the goal starts from the measured position
        self._last_goal_id = goal.goal_id
        self._event(PathState.MOVING, goal, f"goal {goal.goal_id}: moving, {goal.plan.segment_count} segments, "
                    f"{goal.plan.duration:.3f} s", now_ns)

    def _stop_now(self, now_ns: int, reason: str) -> None:
        assert self._plan is not None and self._goal is not None
        self._plan = self._plan.stop_at((now_ns - self._t0) / _NS)
        self._t0 = now_ns
        self._state = PathState.STOPPING
        self._settling = False
        self._goal.stop_reason = reason
        self._event(PathState.STOPPING, self._goal, f"goal {self._goal.goal_id}: stopping ({reason}), "
                    f"standstill in {self._plan.duration:.3f} s", now_ns)

    def _handle(self, req: object, now_ns: int) -> None:
        if isinstance(req, _InitHold):
            if self._plan is None:
                self._plan = Plan.hold(req.position, self.cfg)
                self._t0 = now_ns
                self._publish_snapshot()
        elif isinstance(req, _Start):
            if self._state == PathState.STOPPING:
                if self._queued is not None:
                    self._event(PathState.ABORTED, self._queued, f"goal {self._queued.goal_id}: preempted by goal "
                                f"{req.goal.goal_id} before it started", now_ns)
                self._queued = req.goal
            elif self._state == PathState.MOVING:
                # Callers stop first; should a goal still arrive while moving, stop now and
                # queue it (its plan then starts where it was planned from, after the stop).
                self._stop_now(now_ns, f"preempted by goal {req.goal.goal_id}")
                self._queued = req.goal
            else:
                self._begin(req.goal, now_ns, now_ns)
            self._publish_snapshot()
            self._notify()
        elif isinstance(req, StopTicket):
            self._handle_stop(req, now_ns)
            self._publish_snapshot()
            req.done.set()
            self._notify()

    def _handle_stop(self, req: StopTicket, now_ns: int) -> None:
        req.state_before = self._state
        queued = self._queued
        cancel_only_queued = req.goal_id is not None and queued is not None and queued.goal_id == req.goal_id
        if queued is not None and (req.goal_id is None or cancel_only_queued):
            self._event(PathState.ABORTED, queued, f"goal {queued.goal_id}: {req.reason} before it started", now_ns)
            self._queued = None
            req.dropped_goal = queued.goal_id
        goal = self._goal
        targeted = req.goal_id is None or (goal is not None and goal.goal_id == req.goal_id)
        if self._state == PathState.MOVING and targeted and not cancel_only_queued:
            self._stop_now(now_ns, req.reason)
        if self._state == PathState.STOPPING and goal is not None:
            req.stopped_goal = goal.goal_id
        plan = self._plan
        if plan is not None:
            req.end = plan.end.copy()
            req.stop_duration = max(0.0, plan.duration - (now_ns - self._t0) / _NS) if self._state != PathState.IDLE else 0.0

    def _finish(self, now_ns: int, note: str = "") -> None:
        """The current state is over: DONE (``note`` says how it settled), or the end of a stop
        (then a queued goal starts)."""
        plan = self._plan
        goal = self._goal
        assert plan is not None
        end_ns = self._t0 + round(plan.duration * _NS)
        if self._state == PathState.MOVING and goal is not None:
            self._event(PathState.DONE, goal, f"goal {goal.goal_id}: done, reached waypoint "
                        f"{goal.plan.segment_count - 1}{note}", now_ns)
        elif self._state == PathState.STOPPING and goal is not None:
            self._event(PathState.ABORTED, goal, f"goal {goal.goal_id}: {goal.stop_reason}; stopped in segment "
                        f"{plan.stopped_in_segment}", now_ns)
        self._goal = None
        self._state = PathState.IDLE
        self._settling = False
        queued, self._queued = self._queued, None
        if queued is not None:
            # The queued plan starts at this stop's end point, at the instant the stop ended.
            self._begin(queued, min(end_ns, now_ns), now_ns)
        self._publish_snapshot()
        self._notify()

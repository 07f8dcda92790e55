"""kbcrane_path_node: the paper's point-to-point path generator (Section 4.1) as a ROS 2 node.

Thin shell: messages <-> arrays, the planning core (:mod:`kbcrane_path.planner`), the goal
state machine (:mod:`kbcrane_path.executive`). All names are relative, so
``--ros-args -r __ns:=/crane2`` runs a second crane.

- ``actuator_state`` (sensor_msgs/JointState, by name): read on demand
  (:class:`~kbcrane_path.state_input.StateInput`, taken by the executor thread when a goal
  arrives and by the 10 Hz status timer, and by the loop thread at ``STATE_POLL_RATE_HZ`` while
  a goal runs), so the 1 kHz state stream costs this node no Python callback per message.
- Goal supervision (:class:`~kbcrane_path.executive.Tolerances`): ``path_tolerance``,
  ``goal_tolerance``, ``stopped_velocity_tolerance``, ``goal_time`` and ``state_timeout``; an abort holds the measured
  position so the controller can resume (see :mod:`kbcrane_path.executive`).
- ``move_waypoints`` (kbcrane_msgs/srv/MoveWaypoints) and ``follow_waypoints``
  (kbcrane_msgs/action/FollowWaypoints, feedback at 10 Hz, cancel = controlled stop).
- ``stop`` (std_srvs/srv/Trigger): controlled stop, then the reached setpoint is held.
- A new goal while moving: controlled stop of the current goal, then the new goal is planned
  from the stop's end point (see :mod:`kbcrane_path.executive`).
- ``setpoint`` (kbcrane_msgs/ActuatorSetpoint) at ``publish_rate_hz`` from a dedicated loop
  thread (:class:`~kbcrane_base.realtime.PeriodicLoop`), stamped with the time it refers to
  (system clock; the plan is sampled at that instant); the hold setpoint when idle.
- ``path_status`` on every change and at 10 Hz; ``/diagnostics`` at 1 Hz.

Threads: the executor thread runs services, the action server, timers and the events guard
condition; the loop thread only samples the current plan and publishes. Callbacks hand plans
to the loop through the executive's one-slot hand-off.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.node import Node
from rclpy.task import Future
from std_srvs.srv import Trigger

from kbcrane_base.diagnostics import OK, WARN, DiagnosticsPublisher, diagnostic_status
from kbcrane_base.limits import LIMIT_PARAMS
from kbcrane_base.loop_settings import REALTIME_PARAMS
from kbcrane_base.node_params import declare_params, fixed_parameter_refusal
from kbcrane_base.node_runner import run_node
from kbcrane_base.param_values import ConfigError, number
from kbcrane_base.qos import SERVICE_QOS, STATUS_QOS, STREAM_QOS
from kbcrane_base.realtime import PeriodicLoop, freeze_long_lived
from kbcrane_base.stamps import StampClock, stamp_from_ns
from kbcrane_msgs.action import FollowWaypoints
from kbcrane_msgs.msg import ActuatorSetpoint, PathStatus
from kbcrane_msgs.srv import MoveWaypoints
from kbcrane_path.executive import AbortKind, Event, Goal, PathExecutive, PathState, Tolerances
from kbcrane_path.path_settings import NODE_NAME, STATE_POLL_RATE_HZ, STATUS_RATE_HZ, NodeSettings
from kbcrane_path.planner import PlanError, PlannerConfig, plan_waypoints
from kbcrane_path.state_input import StateInput
from kbcrane_path.validation import check_speed_scale, check_waypoints

_NS = 1_000_000_000
#: Longest wait of a callback for the loop to carry out a stop (one period normally) [s].
_STOP_REPLY_TIMEOUT = 0.25

PARAMS: dict[str, str] = {
    **LIMIT_PARAMS,
    "max_waypoints": "goals with more waypoints are rejected (default 10000)",
    "pump_flow_max": "pump flow budget [m^3/s]: segments are stretched so sum A|v| stays below; 0 = off",
    "area_out": "effective area extending per actuator [m^2; slew m^3/rad] (flow budget, reports)",
    "area_in": "effective area retracting per actuator [m^2; slew m^3/rad] (flow budget, reports)",
    "publish_rate_hz": "setpoint stream rate [Hz]",
    "state_timeout": "no actuator_state within this time [s]: goals are rejected, a running goal is aborted",
    "path_tolerance": "per actuator: max |setpoint - measured| while a goal runs, else ABORTED and hold the "
                      "measured position [rad, m]; 0 = off",
    "goal_tolerance": "per actuator: max |last waypoint - measured| for DONE [rad, m]; 0 = off",
    "goal_time": "time after the plan's end to get within goal_tolerance, else ABORTED [s]; 0 = no limit",
    "stopped_velocity_tolerance": "per actuator: max |measured velocity| for DONE, checked with goal_tolerance "
                                  "[rad/s, m/s]; 0 = off",
    "rope_length": "rope from the tool point to a hanging payload [m] (/**); 0 = none; may change at run time "
                   "(a winch), taking effect at the next goal",
    "sway_suppression": "plan segments that leave a pendulum of rope_length no residual sway (default false = "
                        "the paper); may change at run time, taking effect at the next goal",
    "sway_method": "how sway_suppression shapes segments: zvd (default), zv, ramps, ramps+zv, spacing, spacing+zv, "
                   "spacing+zv_booms, spacing+zv_fit (kbcrane_path.planner); may change at run time, taking effect "
                   "at the next goal",
    "sway_time_factor": "spacing+zv_fit: ZV on every actuator while the plan stays within this many times the "
                        "paper's time, else on the booms of the shortest segments [-], >= 1; may change at run time",
    **REALTIME_PARAMS,
}
#: Parameters a running node takes (from the next goal on); the others are read at start.
_CHANGEABLE = frozenset({"rope_length", "sway_suppression", "sway_method", "sway_time_factor"})


@dataclass
class _ActionGoal:
    handle: ServerGoalHandle
    done: Future
    goal: Goal | None


class PathNode(Node):
    """The path generator node; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        params = declare_params(self, PARAMS)
        # Read once here (a change would not take effect), but for the rope's: the next goal plans with them.
        self._fixed = frozenset(PARAMS) - _CHANGEABLE
        self._cfg = PlannerConfig.from_params(params)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._names = list(self._cfg.limits.names)
        self._n = len(self._names)
        self._settings = s = NodeSettings.from_params(params, self._n)
        self._ids = itertools.count(1)
        self._next_id = next(self._ids)
        self.accepted = 0
        self.rejected = 0
        self.last_plan_ms = 0.0
        self.max_plan_ms = 0.0
        self.last_request_ms = 0.0
        self.max_request_ms = 0.0
        self._last_outcome: tuple[PathState, int, str, int, float] = (PathState.IDLE, 0, "waiting for a goal", 0, 0.0)
        self._actions: dict[int, _ActionGoal] = {}
        self._pending_action: dict[int, tuple[np.ndarray, float]] = {}

        self._state = StateInput(self, self._names,
                                 with_velocity=any(v > 0.0 for v in self._settings.stopped_velocity_tolerance))
        self._events_gc = self.create_guard_condition(self._on_events)
        self._exec = PathExecutive(self._cfg, notify=self._events_gc.trigger, tolerances=Tolerances(
            path=s.path_tolerance, goal=s.goal_tolerance, goal_time=s.goal_time, state_timeout=s.state_timeout,
            stopped_velocity=s.stopped_velocity_tolerance))
        self._poll_period_ns = round(_NS / STATE_POLL_RATE_HZ)
        self._next_poll_ns = 0
        self._sp_pub = self.create_publisher(ActuatorSetpoint, "setpoint", STREAM_QOS)
        self._status_pub = self.create_publisher(PathStatus, "path_status", STATUS_QOS)
        self.create_service(MoveWaypoints, "move_waypoints", self._on_move, qos_profile=SERVICE_QOS)
        self.create_service(Trigger, "stop", self._on_stop, qos_profile=SERVICE_QOS)
        self._action = ActionServer(
            self, FollowWaypoints, "follow_waypoints", execute_callback=self._execute_action,
            goal_callback=self._on_action_goal, handle_accepted_callback=self._on_action_accepted,
            cancel_callback=self._on_action_cancel,
            # Goals, cancels and result requests of a burst are kept as move_waypoints' (ros_io).
            goal_service_qos_profile=SERVICE_QOS, cancel_service_qos_profile=SERVICE_QOS,
            result_service_qos_profile=SERVICE_QOS,
        )
        self.create_timer(1.0 / STATUS_RATE_HZ, self._on_status_timer)
        self._diag = DiagnosticsPublisher(self, self._diagnostics, 1.0)

        self._pos = np.zeros(self._n)
        self._vel = np.zeros(self._n)
        self._sp_msg = ActuatorSetpoint()
        self._stamps = StampClock()
        self.published = 0
        self._loop = PeriodicLoop(
            s.loop.period_s, self._tick, name="kbcrane_path", rt_priority=s.loop.rt_priority,
            cpu=s.loop.cpu_affinity, overrun_s=max(0.002, 2.0 * s.loop.period_s),
        )
        # Everything built so far lives as long as the node: keep it out of the collector's
        # gen-2 passes, which otherwise stall the loop thread (docs ros-from-pypi).
        freeze_long_lived()
        self._loop.start()
        self.get_logger().info(
            f"path generator for {self._names}: setpoints at {s.loop.rate_hz:g} Hz, "
            f"max_waypoints {self._cfg.max_waypoints}, pump budget "
            f"{self._cfg.pump_flow_max if self._cfg.budget_enabled else 'off'}; "
            f"path_tolerance {self._tolerance_text(s.path_tolerance)}, goal_tolerance "
            f"{self._tolerance_text(s.goal_tolerance)}, stopped_velocity_tolerance "
            f"{self._tolerance_text(s.stopped_velocity_tolerance, '/s')}, goal_time {s.goal_time:g} s, "
            f"state_timeout {s.state_timeout:g} s; sway_suppression "
            + (f"{self._cfg.sway_method} for a {self._cfg.rope_length:g} m rope (period {self._cfg.sway_period:.3f} s)"
               if self._cfg.sway_period > 0.0 else "off")
        )
        if not any(v > 0.0 for v in s.path_tolerance):
            self.get_logger().warning("path_tolerance is off: a crane that stops following the setpoint "
                                      "(controller watchdog, e-stop) is not detected")

    def _on_set_parameters(self, changes: list[Any]) -> SetParametersResult:
        """rope_length / sway_suppression / sway_method / sway_time_factor: validated, then the next goal plans with them (a
        running goal keeps its plan); every other parameter is refused (read at start)."""
        refusal = fixed_parameter_refusal(changes, self._fixed)
        if refusal is not None:
            return refusal
        values = {c.name: c.value for c in changes}
        try:
            for key in ("rope_length", "sway_time_factor"):
                if key in values:
                    values[key] = number(values, key)
            cfg = dataclasses.replace(self._cfg, **values)
        except (ConfigError, TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._cfg = cfg  # one reference swap; _start_goal reads it once per goal
        self.get_logger().info(
            f"next goals: rope_length {cfg.rope_length:g} m, sway_suppression "
            f"{cfg.sway_method if cfg.sway_suppression else 'off'}"
            + (f" (pendulum period {cfg.sway_period:.3f} s)" if cfg.sway_period > 0.0 else ""))
        return SetParametersResult(successful=True)

    def _tolerance_text(self, values: tuple[float, ...], per: str = "") -> str:
        if not any(v > 0.0 for v in values):
            return "off"
        units = self._cfg.limits.units
        return "[" + ", ".join(f"{v:g} {u}{per}" if v > 0.0 else "off" for v, u in zip(values, units)) + "]"

    # -- setpoint loop (its own thread) ---------------------------------------------------
    def _tick(self, now_ns: int) -> None:
        ex = self._exec
        clock = self._stamps
        clock.update()
        if ex.wants_state and now_ns >= self._next_poll_ns:
            # A running goal is supervised against the newest measured position (path
            # tolerance, stale state, goal tolerance): taken here at STATE_POLL_RATE_HZ, not
            # every tick; idle, the executor thread's takes suffice.
            self._next_poll_ns = now_ns + self._poll_period_ns
            self._state.update()
        # Passed on every tick, also idle: a goal handed over in this very tick is supervised
        # from its first sample (with the state its acceptance was checked against).
        latest = self._state.latest
        measured = velocity = None
        age = math.inf
        if latest is not None:
            measured, received, velocity = latest
            age = (clock.system_ns(now_ns) - received) / _NS
        if not ex.tick(now_ns, self._pos, self._vel, measured, age, velocity):
            return  # no actuator_state yet: nothing to hold
        msg = self._sp_msg
        # Stamp = the instant the plan was sampled at, on the system clock.
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_from_ns(clock.system_ns(now_ns))
        msg.position = self._pos.tolist()
        msg.velocity = self._vel.tolist()
        msg.goal_id = ex.goal_id
        msg.segment = ex.segment
        msg.moving = ex.moving
        self._sp_pub.publish(msg)
        self.published += 1

    # -- goals -----------------------------------------------------------------------------
    def _check_request(self, waypoints: Any, speed_scale: float) -> tuple[np.ndarray, float]:
        """Validate a request (no planning yet). :raises PlanError: with the reason."""
        scale = 1.0 if speed_scale == 0.0 else speed_scale  # the messages: 0 means 1
        scale = check_speed_scale(scale)
        rows = [w.position for w in waypoints]
        wps = check_waypoints(rows, self._cfg.limits, self._cfg.max_waypoints)
        self._state.update()
        if self._state.age(time.time_ns()) > self._settings.state_timeout:
            why = self._state.problem or "no fresh one"
            raise PlanError(f"no actuator_state within {self._settings.state_timeout:g} s ({why})")
        return wps, scale

    def _start_goal(self, wps: np.ndarray, scale: float, source: str) -> tuple[Goal, str]:
        """Stop what moves (if anything), plan from the right point, hand the goal to the loop.

        :raises PlanError: when the loop does not answer or planning fails.
        """
        t0 = time.perf_counter()
        gid = self._next_id
        note = ""
        snap = self._exec.snapshot
        if snap.moving:
            ticket = self._exec.request_stop(f"preempted by goal {gid}")
            if not ticket.wait(_STOP_REPLY_TIMEOUT) or ticket.end is None:
                raise PlanError("the setpoint loop did not answer the stop request; goal not started")
            start = ticket.end
            if ticket.stopped_goal:
                note = f", after a controlled stop of goal {ticket.stopped_goal} ({ticket.stop_duration:.3f} s)"
        else:
            assert self._state.position is not None
            start = self._state.position
        cfg = self._cfg  # rope_length / sway_suppression may change between goals
        plan = plan_waypoints(start, wps, cfg, speed_scale=scale)
        plan.segment_at(0.0)  # builds the segment-time list here, not in the loop's first tick
        goal = Goal(gid, plan, source)
        self._exec.start(goal)
        self._next_id = next(self._ids)
        self.accepted += 1
        self.last_plan_ms = (time.perf_counter() - t0) * 1e3
        self.max_plan_ms = max(self.max_plan_ms, self.last_plan_ms)
        if plan.sway_period > 0.0:
            note += f", {plan.duration - plan.unsuppressed_duration:.3f} s of it for sway suppression"
        message = f"goal {gid}: {plan.segment_count} waypoints, {plan.duration:.3f} s{note}"
        return goal, message

    def _reject(self, reason: str) -> None:
        self.rejected += 1
        self.get_logger().warning(f"goal rejected: {reason}")
        self._last_outcome = (PathState.REJECTED, 0, reason, 0, 0.0)
        self._publish_status(PathState.REJECTED, 0, reason, 0, 0, 0.0, 0.0)

    def _on_move(self, request: MoveWaypoints.Request, response: MoveWaypoints.Response) -> MoveWaypoints.Response:
        t0 = time.perf_counter()
        try:
            wps, scale = self._check_request(request.waypoints, request.speed_scale)
            goal, message = self._start_goal(wps, scale, "service")
        except PlanError as exc:
            self._reject(str(exc))
            response.accepted = False
            response.message = str(exc)
        else:
            response.accepted = True
            response.message = message
            response.goal_id = goal.goal_id
            response.duration = goal.plan.duration
        self._timed_request(t0)
        return response

    def _timed_request(self, t0: float) -> None:
        """Record a request's time in this node (validation, stop hand-off, planning) [ms]."""
        self.last_request_ms = (time.perf_counter() - t0) * 1e3
        self.max_request_ms = max(self.max_request_ms, self.last_request_ms)

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._exec.snapshot.plan is None:
            response.success = False
            response.message = "no setpoint yet: no actuator_state received"
            return response
        ticket = self._exec.request_stop("stopped by the stop service")
        if not ticket.wait(_STOP_REPLY_TIMEOUT) or ticket.end is None:
            response.success = False
            response.message = "the setpoint loop did not answer the stop request"
            return response
        where = "[" + ", ".join(f"{v:.5g}" for v in ticket.end) + "]"
        if ticket.state_before == PathState.MOVING:
            response.message = f"goal {ticket.stopped_goal}: stopping, standstill in {ticket.stop_duration:.3f} s at {where}"
        elif ticket.state_before == PathState.STOPPING:
            response.message = f"goal {ticket.stopped_goal}: already stopping, standstill in {ticket.stop_duration:.3f} s at {where}"
        else:
            response.message = f"idle: holding {where}"
        if ticket.dropped_goal:
            response.message += f"; goal {ticket.dropped_goal} dropped before it started"
        response.success = True
        return response

    # -- action ----------------------------------------------------------------------------
    def _on_action_goal(self, goal_request: FollowWaypoints.Goal) -> GoalResponse:
        t0 = time.perf_counter()
        try:
            self._pending_action[id(goal_request)] = self._check_request(goal_request.waypoints, goal_request.speed_scale)
        except PlanError as exc:
            self._reject(str(exc))
            return GoalResponse.REJECT
        finally:
            self._timed_request(t0)
        return GoalResponse.ACCEPT

    def _on_action_accepted(self, handle: ServerGoalHandle) -> None:
        wps, scale = self._pending_action.pop(id(handle.request))
        done = Future()
        try:
            goal, message = self._start_goal(wps, scale, "action")
        except PlanError as exc:
            done.set_result((PathState.ABORTED, str(exc)))
            self._actions[-id(handle)] = _ActionGoal(handle, done, None)
        else:
            self.get_logger().info(f"action {message}")
            self._actions[goal.goal_id] = _ActionGoal(handle, done, goal)
        handle.execute()

    def _find_action(self, handle: ServerGoalHandle) -> tuple[int, _ActionGoal] | None:
        for gid, rec in self._actions.items():
            if rec.handle is handle:
                return gid, rec
        return None

    def _on_action_cancel(self, handle: ServerGoalHandle) -> CancelResponse:
        found = self._find_action(handle)
        if found is None or found[1].done.done():
            return CancelResponse.REJECT
        ticket = self._exec.request_stop("canceled", goal_id=found[0])
        ticket.wait(_STOP_REPLY_TIMEOUT)
        return CancelResponse.ACCEPT

    async def _execute_action(self, handle: ServerGoalHandle) -> FollowWaypoints.Result:
        found = self._find_action(handle)
        result = FollowWaypoints.Result()
        if found is None:
            handle.abort()
            result.message = "internal error: unknown goal"
            return result
        gid, rec = found
        state, message = await rec.done
        self._actions.pop(gid, None)
        result.message = message
        if rec.goal is not None:
            self._state.update()
            if self._state.position is not None:
                result.final_error = (rec.goal.plan.end - self._state.position).tolist()
        if state == PathState.DONE:
            result.success = True
            handle.succeed()
        elif handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        return result

    def _publish_feedback(self, snap_goal: Goal, segment: int, elapsed: float, setpoint: np.ndarray) -> None:
        rec = self._actions.get(snap_goal.goal_id)
        if rec is None or rec.done.done():
            return
        fb = FollowWaypoints.Feedback()
        fb.segment = segment
        fb.segment_count = snap_goal.plan.segment_count
        planned = snap_goal.plan.duration
        fb.progress = 1.0 if planned <= 0 else min(1.0, max(0.0, elapsed / planned))
        if self._state.position is not None and self._state.age(time.time_ns()) <= self._settings.state_timeout:
            fb.position_error = (setpoint - self._state.position).tolist()
        rec.handle.publish_feedback(fb)

    # -- events, status, feedback ----------------------------------------------------------
    def _on_events(self) -> None:
        while self._exec.events:
            ev: Event = self._exec.events.popleft()
            g = ev.goal
            elapsed = (ev.t_ns - g.started_ns) / _NS if g.started_ns else 0.0
            seg = g.plan.segment_count - 1 if ev.state == PathState.DONE else 0
            if ev.state in (PathState.DONE, PathState.ABORTED):
                self._last_outcome = (ev.state, g.goal_id, ev.message, g.plan.segment_count, g.plan.duration)
                rec = self._actions.get(g.goal_id)
                if rec is not None and not rec.done.done():
                    rec.done.set_result((ev.state, ev.message))
                self.get_logger().info(ev.message)
            self._publish_status(ev.state, g.goal_id, ev.message, seg, g.plan.segment_count, elapsed, g.plan.duration)

    def _publish_status(
        self, state: PathState, goal_id: int, message: str, segment: int, count: int, elapsed: float, planned: float
    ) -> None:
        msg = PathStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.state = int(state)
        msg.goal_id = goal_id
        msg.segment = max(0, segment)
        msg.segment_count = count
        msg.elapsed = max(0.0, elapsed)
        msg.planned = planned
        msg.message = message
        self._status_pub.publish(msg)

    def _on_status_timer(self) -> None:
        self._state.update()
        snap = self._exec.snapshot
        if snap.plan is None:
            if self._state.position is not None and self._state.age(time.time_ns()) <= self._settings.state_timeout:
                self._exec.init_hold(self._state.position)
            self._publish_status(PathState.IDLE, 0, self._state.problem or "waiting for the first setpoint", 0, 0, 0.0, 0.0)
            return
        now = time.monotonic_ns()
        goal = snap.goal
        if snap.moving and goal is not None:
            t = (now - snap.t0_ns) / _NS
            setpoint, _, seg = snap.plan.sample(t)
            if snap.plan.kind == "stop" and snap.plan.stopped_in_segment is not None:
                seg = snap.plan.stopped_in_segment
            elapsed = (now - goal.started_ns) / _NS
            if snap.state == PathState.STOPPING:
                what = f"stopping ({goal.stop_reason})"
            else:
                what = "settling (waiting for goal_tolerance)" if snap.settling else "moving"
            self._publish_status(snap.state, goal.goal_id, f"goal {goal.goal_id}: {what}", seg,
                                 goal.plan.segment_count, elapsed, goal.plan.duration)
            if goal.source == "action":
                self._publish_feedback(goal, seg, elapsed, setpoint)
        else:
            state, gid, message, count, planned = self._last_outcome
            seg = max(0, count - 1) if state == PathState.DONE else 0
            self._publish_status(state, gid, message, seg, count, planned if state == PathState.DONE else 0.0, planned)

    def _diagnostics(self) -> list[DiagnosticStatus]:
        timing = self._loop.stats.snapshot()
        snap = self._exec.snapshot
        age = self._state.age(time.time_ns())
        level, problems = OK, []
        if age > self._settings.state_timeout:
            level = WARN
            problems.append(f"actuator_state stale ({self._state.problem or f'{age:.2f} s old'})")
        if timing.ticks > 100 and timing.rate_hz < 0.9 * self._settings.loop.rate_hz:
            level = WARN
            problems.append(f"setpoint rate {timing.rate_hz:.0f} Hz < 90 % of {self._settings.loop.rate_hz:g} Hz")
        if timing.errors:
            level = WARN
            problems.append(f"{timing.errors} loop errors")
        state = snap.state.name if snap.plan is not None else "NO_SETPOINT"
        values: dict[str, Any] = {
            "state": state,
            "goal_id": snap.last_goal_id,
            **timing.as_dict(),
            "setpoints_published": self.published,
            "publish_rate_hz_set": self._settings.loop.rate_hz,
            "state_age_s": age if math.isfinite(age) else -1.0,
            "state_messages": self._state.messages,
            "goals_accepted": self.accepted,
            "goals_rejected": self.rejected,
            "path_tolerance_aborts": self._exec.aborts[AbortKind.PATH_TOLERANCE],
            "state_timeout_aborts": self._exec.aborts[AbortKind.STATE_TIMEOUT],
            "goal_tolerance_aborts": self._exec.aborts[AbortKind.GOAL_TOLERANCE],
            "last_abort": self._exec.last_abort or "none",
            "last_plan_ms": self.last_plan_ms,
            "max_plan_ms": self.max_plan_ms,
            "last_request_ms": self.last_request_ms,
            "max_request_ms": self.max_request_ms,
            "realtime": self._loop.rt_status,
        }
        message = "; ".join(problems) if problems else f"{state}, setpoints at {timing.rate_hz:.0f} Hz"
        return [diagnostic_status(f"{self.get_fully_qualified_name()}: path generator", "kbcrane", level, message, values)]

    def close(self) -> None:
        """Stop the loop thread (the controller then holds its last setpoint until its timeout)."""
        self._loop.stop()
        self._action.destroy()


def main(args: list[str] | None = None) -> int:
    """Console script ``kbcrane_path_node``."""
    return run_node(PathNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

"""kbcrane_control_node: the 1 kHz controller (paper eq 29 + eq 34) as a ROS 2 node.

Thin shell around :class:`kbcrane_control.controller.Controller`:

- subscribes ``actuator_state`` (sensor_msgs/JointState) and ``setpoint``
  (kbcrane_msgs/ActuatorSetpoint); the 1 kHz loop takes the newest of each itself on its tick,
  as serialized bytes decoded by :mod:`kbcrane_base.cdr` (``input_mode: take_raw``, default;
  ~18 us per take instead of ~90 us for a message object). ``take`` uses
  :class:`kbcrane_base.PolledSubscription` (message objects) and ``callback`` executor
  callbacks into a one-slot hand-off; both kept for the measurement in the README;
- publishes ``valve_command`` (kbcrane_msgs/ValveCommand: u, u_raw, state, and the reference
  and error the cycle used) every cycle;
- runs the loop on a dedicated thread on absolute deadlines
  (:class:`kbcrane_base.realtime.PeriodicLoop`, optional SCHED_FIFO + affinity; ``loop_mode:
  timer`` switches to an rclpy timer, kept for the measurement);
- gains and deadbands are parameters changeable at runtime (validated as a whole, applied
  atomically between two cycles); timeouts, rates and the actuator set are fixed at start;
- ``/diagnostics`` at 1 Hz: rate, period p50/p99/max, overruns (> 2 ms), compute time, state-to-
  command latency, watchdog trips, the real-time scheduling status.

Clocks: the controller runs on the monotonic clock. Receive times (middleware timestamps,
system clock) and setpoint stamps (system clock of the path node on the same machine) enter it
as ages measured against the system clock at the tick, so a system-clock step cannot make a
stale state look fresh for longer than one tick. A setpoint whose stamp is not within
[-10 ms, setpoint_timeout] of its receive time (another clock, e.g. sim time) is extrapolated
from its receive time instead, and counted (``stamp_mismatch``).
"""

from __future__ import annotations

import gc
import math
import time
from typing import Any

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from kbcrane_base.cdr import CdrError, decode_actuator_setpoint, decode_joint_state
from kbcrane_base.diagnostics import DiagnosticsPublisher, diagnostic_status
from kbcrane_base.limits import LIMIT_PARAMS, ActuatorLimits
from kbcrane_base.node_params import declare_params
from kbcrane_base.node_runner import run_node
from kbcrane_base.param_values import ConfigError
from kbcrane_base.polled import PolledSubscription
from kbcrane_base.qos import STREAM_QOS
from kbcrane_base.realtime import LoopStats, PeriodicLoop
from kbcrane_base.slot import LatestSlot
from kbcrane_base.stamps import stamp_from_ns, stamp_to_ns
from kbcrane_msgs.msg import ActuatorSetpoint, ValveCommand

from .controller import (
    NODE_NAME,
    Controller,
    ControllerConfig,
    ControlOutput,
    Reason,
    SetpointSample,
    StateSample,
    Status,
    severity,
)

_NS = 1_000_000_000

#: Parameters and their descriptions (defaults and validation live in the cores).
PARAMS: dict[str, str] = {
    **LIMIT_PARAMS,
    "k_p": "eq 29 proportional gain per actuator [1/rad, 1/m]; runtime-changeable",
    "deadband_out": "eq 34 deadband u+ per actuator, [0, 1); runtime-changeable",
    "deadband_in": "eq 34 deadband u- per actuator, (-1, 0]; runtime-changeable",
    "u_tilde": "eq 34 small deadband; runtime-changeable",
    "deadband_compensation": "eq 34 on per actuator (false: the valve driver compensates); runtime-changeable",
    "extrapolation_horizon": "longest setpoint extrapolation [s]",
    "setpoint_timeout": "setpoint older than this: HOLD, P only, WARN [s]",
    "state_timeout": "actuator state older than this: every valve 0, ERROR [s]",
    "resume_tolerance": "max |x_ref - x| to resume after a state fault [rad, m]",
    "control_rate_hz": "loop rate [Hz]",
    "rt_priority": "SCHED_FIFO priority of the loop thread, 0 = normal scheduling",
    "cpu_affinity": "CPU to pin the loop thread to, -1 = none",
    "loop_mode": "'thread' (dedicated thread, absolute deadlines; default) or 'timer' (rclpy timer)",
    "input_mode": "'take_raw' (loop takes the newest sample as bytes; default), 'take' (as objects) or 'callback'",
    "stats_window": "ticks in the timing / latency statistics window of /diagnostics (default 4096)",
    "input_reliability": "QoS reliability of the actuator_state / setpoint subscriptions: 'best_effort' or 'reliable'",
}

#: Reliability of the input subscriptions unless the parameter says otherwise (see README).
DEFAULT_INPUT_RELIABILITY = "best_effort"

#: Parameters that may change while running (all of them feed eq 29 / eq 34 only).
RUNTIME_PARAMS = frozenset({"k_p", "deadband_out", "deadband_in", "u_tilde", "deadband_compensation"})


def input_qos(reliability: str) -> QoSProfile:
    """QoS of the 1 kHz input subscriptions: keep-last 1, volatile, the given reliability.

    Both match the reliable keep-last-1 writers of the sim / hw / path nodes (STREAM_QOS); a
    best-effort reader asks for no retransmission of samples the loop would drop anyway.
    """
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.BEST_EFFORT if reliability == "best_effort" else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def _node_settings(params: dict[str, Any]) -> tuple[float, int, int, str, str, int]:
    """Loop settings from parameters; :raises ConfigError: naming the bad one."""
    try:
        rate = float(params.get("control_rate_hz", 1000.0))
        prio = int(params.get("rt_priority", 0))
        cpu = int(params.get("cpu_affinity", -1))
        window = int(params.get("stats_window", 4096))
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"control_rate_hz / rt_priority / cpu_affinity / stats_window must be numbers: {exc}") from exc
    if not 16 <= window <= 10_000_000:
        raise ConfigError(f"parameter 'stats_window' must be in [16, 1e7], got {window}")
    if not (math.isfinite(rate) and 1.0 <= rate <= 10_000.0):
        raise ConfigError(f"parameter 'control_rate_hz' must be in [1, 10000], got {rate}")
    if not 0 <= prio <= 99:
        raise ConfigError(f"parameter 'rt_priority' must be in [0, 99], got {prio}")
    loop_mode = str(params.get("loop_mode", "thread"))
    if loop_mode not in ("thread", "timer"):
        raise ConfigError(f"parameter 'loop_mode' must be 'thread' or 'timer', got {loop_mode!r}")
    input_mode = str(params.get("input_mode", "take_raw"))
    if input_mode not in ("take_raw", "take", "callback"):
        raise ConfigError(f"parameter 'input_mode' must be 'take_raw', 'take' or 'callback', got {input_mode!r}")
    reliability = str(params.get("input_reliability", DEFAULT_INPUT_RELIABILITY))
    if reliability not in ("best_effort", "reliable"):
        raise ConfigError(f"parameter 'input_reliability' must be 'best_effort' or 'reliable', got {reliability!r}")
    return rate, prio, cpu, loop_mode, input_mode, window


class _NeverExecuted(CallbackGroup):
    """A callback group the executor never executes: the loop thread owns the subscription."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


class RawPolledSubscription:
    """Like :class:`kbcrane_base.PolledSubscription`, but takes serialized bytes.

    ``take_latest`` drains the reader and returns ``(bytes, received_ns)`` of the newest, or
    None. Decoding is left to :mod:`kbcrane_base.cdr` (only the needed fields).
    """

    def __init__(self, node: Node, msg_type: type, topic: str, qos: QoSProfile = STREAM_QOS) -> None:
        self._group = _NeverExecuted()
        self._sub = node.create_subscription(msg_type, topic, lambda _m: None, qos, callback_group=self._group)
        self._type = msg_type
        self.taken = 0

    def take_latest(self, max_drain: int = 64) -> tuple[bytes, int] | None:
        newest = None
        handle = self._sub.handle
        try:
            with handle:
                for _ in range(max_drain):
                    got = handle.take_message(self._type, True)
                    if got is None:
                        break
                    newest = got
                    self.taken += 1
        except Exception:  # noqa: BLE001 - handle destroyed at shutdown: nothing new
            return None
        if newest is None:
            return None
        data, info = newest
        received = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
        return data, int(received) if received else time.time_ns()


class _CallbackInput:
    """Executor-callback input: each message goes into a one-slot hand-off with its receive time."""

    def __init__(self, node: Node, msg_type: type, topic: str, qos: QoSProfile = STREAM_QOS) -> None:
        self._slot: LatestSlot[tuple[Any, int]] = LatestSlot()
        self.taken = 0
        node.create_subscription(msg_type, topic, self._on_msg, qos)

    def _on_msg(self, msg: Any) -> None:
        self.taken += 1
        self._slot.put((msg, time.time_ns()))

    def take_latest(self) -> tuple[Any, int] | None:
        return self._slot.take()


class ControlNode(Node):
    """The controller node; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        params = declare_params(self, PARAMS)
        limits = ActuatorLimits.from_params(params)
        cfg = ControllerConfig.from_params(params, limits)
        rate, prio, cpu, self._loop_mode, self._input_mode, window = _node_settings(params)
        self._lat_window = window
        self._names = list(limits.names)
        self._n = limits.n
        self._controller = Controller(cfg)
        self._desired = cfg  # the latest accepted configuration (may still be pending)
        self._out = ControlOutput.zeros(self._n)
        self._state: StateSample | None = None
        self._setpoint: SetpointSample | None = None
        self._state_stamp_ns = 0  # header stamp of the state in use (system clock)
        self._index: np.ndarray | None = None  # JointState order -> configured order
        self._index_for: list[str] | None = None
        self.stamp_mismatch = 0
        self.bad_state_msgs = 0
        self.bad_setpoint_msgs = 0
        self.commands = 0
        self._latency = np.zeros(window, dtype=np.int64)
        self._lat_i = 0
        self._lat_n = 0
        self._msg = ValveCommand()
        self._last_status = Status.NEUTRAL
        self._last_reason = Reason.NO_STATE

        self._pub = self.create_publisher(ValveCommand, "valve_command", STREAM_QOS)
        self._raw = self._input_mode == "take_raw"
        self._reliability = str(params.get("input_reliability", DEFAULT_INPUT_RELIABILITY))
        qos = input_qos(self._reliability)
        self._state_in: Any
        self._sp_in: Any
        if self._raw:
            self._state_in = RawPolledSubscription(self, JointState, "actuator_state", qos)
            self._sp_in = RawPolledSubscription(self, ActuatorSetpoint, "setpoint", qos)
        elif self._input_mode == "take":
            self._state_in = PolledSubscription(self, JointState, "actuator_state", qos)
            self._sp_in = PolledSubscription(self, ActuatorSetpoint, "setpoint", qos)
        else:
            self._state_in = _CallbackInput(self, JointState, "actuator_state", qos)
            self._sp_in = _CallbackInput(self, ActuatorSetpoint, "setpoint", qos)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._diag = DiagnosticsPublisher(self, self._diagnostics, 1.0)

        period = 1.0 / rate
        self._loop: PeriodicLoop | None = None
        self._timer = None
        if self._loop_mode == "thread":
            self._loop = PeriodicLoop(
                period, self._tick, name="kbcrane_control", rt_priority=prio, cpu=cpu, window=window
            )
            self._stats = self._loop.stats
        else:
            self._stats = LoopStats(window=window)
            self._timer_last = 0
            self._timer = self.create_timer(period, self._on_timer)
        # Everything built so far lives as long as the node: move it out of the collector's
        # sight so a gen-2 pass does not walk it while the loop runs (docs ros-from-pypi).
        gc.collect()
        gc.freeze()
        self.gc_collections = [0, 0, 0]
        self.gc_max_pause_ms = 0.0
        self._gc_t0 = 0
        gc.callbacks.append(self._on_gc)
        if self._loop is not None:
            self._loop.start()
        self.get_logger().info(
            f"controller at {rate:g} Hz ({self._loop_mode}, inputs by {self._input_mode}); k_p {list(cfg.k_p)}, "
            f"deadband compensation {list(cfg.deadband_compensation)}"
        )

    def _on_gc(self, phase: str, info: dict[str, int]) -> None:
        """Count collections per generation and keep the longest pause (for /diagnostics)."""
        if phase == "start":
            self._gc_t0 = time.perf_counter_ns()
        else:
            self.gc_collections[info.get("generation", 0)] += 1
            pause = (time.perf_counter_ns() - self._gc_t0) / 1e6
            self.gc_max_pause_ms = max(self.gc_max_pause_ms, pause)

    # -- the 1 kHz cycle -------------------------------------------------------------------
    def _on_timer(self) -> None:
        start = time.monotonic_ns()
        self._tick(start)
        end = time.monotonic_ns()
        if self._timer_last:
            self._stats.record(start - self._timer_last, end - start)
        self._timer_last = start

    def _tick(self, now_ns: int) -> None:
        """Take the newest inputs, step the controller, publish the command. Never raises
        on bad messages (they are counted and ignored)."""
        now_sys = time.time_ns()
        now = now_ns / _NS
        got = self._state_in.take_latest()
        if got is not None:
            self._take_state(got[0], got[1], now, now_sys)
        got = self._sp_in.take_latest()
        if got is not None:
            self._take_setpoint(got[0], got[1], now, now_sys)
        out = self._controller.step(now, self._state, self._setpoint, out=self._out)
        msg = self._msg
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_from_ns(now_sys)
        msg.u = out.u.tolist()
        msg.u_raw = out.u_raw.tolist()
        msg.state = int(out.status)
        msg.position_reference = out.x_ref.tolist()
        msg.velocity_reference = out.v_ref.tolist()
        msg.position_error = out.error.tolist()
        self._pub.publish(msg)
        self.commands += 1
        self._last_status = out.status
        self._last_reason = out.reason
        if self._state_stamp_ns and out.status != Status.NEUTRAL:
            # State-to-command latency: from the measurement instant (sim / hw stamp) to publish.
            self._latency[self._lat_i] = time.time_ns() - self._state_stamp_ns
            self._lat_i = (self._lat_i + 1) % self._lat_window
            if self._lat_n < self._lat_window:
                self._lat_n += 1

    @staticmethod
    def _age(now_sys: int, then_sys: int) -> float:
        """now - then [s] on the system clock, clipped to [0, 1 s] (bounded effect of clock steps)."""
        return min(max((now_sys - then_sys) / _NS, 0.0), 1.0)

    def _take_state(self, msg: Any, rx_ns: int, now: float, now_sys: int) -> None:
        if self._raw:
            try:
                stamp, names, position, _velocity = decode_joint_state(msg)
            except CdrError:
                self.bad_state_msgs += 1
                return
        else:
            stamp, names, position = stamp_to_ns(msg.header.stamp), msg.name, msg.position
        if len(position) < self._n:
            self.bad_state_msgs += 1
            return
        pos = np.array(position)
        if names != self._names:
            if names != self._index_for:
                try:
                    self._index = np.array([list(names).index(a) for a in self._names])
                except ValueError:
                    self._index = None
                self._index_for = list(names)
            if self._index is None or len(pos) != len(names):
                self.bad_state_msgs += 1  # an actuator is missing: the state counts as absent
                return
            pos = pos[self._index]
        elif len(pos) != self._n:
            self.bad_state_msgs += 1
            return
        self._state = StateSample(received=now - self._age(now_sys, rx_ns), position=pos)
        self._state_stamp_ns = stamp if stamp > 0 else rx_ns

    def _take_setpoint(self, msg: Any, rx_ns: int, now: float, now_sys: int) -> None:
        if self._raw:
            try:
                stamp_ns, position, velocity, _moving, _goal = decode_actuator_setpoint(msg)
            except CdrError:
                self.bad_setpoint_msgs += 1
                return
        else:
            stamp_ns, position, velocity = stamp_to_ns(msg.header.stamp), msg.position, msg.velocity
        if len(position) != self._n or len(velocity) != self._n:
            self.bad_setpoint_msgs += 1
            return
        received = now - self._age(now_sys, rx_ns)
        lag = (rx_ns - stamp_ns) / _NS
        if -0.01 <= lag <= self._controller.config.setpoint_timeout:
            stamp = received - max(lag, 0.0)
        else:
            stamp = received
            self.stamp_mismatch += 1
        self._setpoint = SetpointSample(
            received=received, position=np.array(position), velocity=np.array(velocity), stamp=stamp
        )

    # -- parameters at runtime -------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes: dict[str, Any] = {}
        for p in params:
            if p.name not in RUNTIME_PARAMS:
                return SetParametersResult(
                    successful=False, reason=f"'{p.name}' is fixed while running; restart the node to change it"
                )
            value = p.value
            if p.name == "deadband_compensation":
                if not isinstance(value, (list, tuple)) or not all(isinstance(b, bool) for b in value):
                    return SetParametersResult(successful=False, reason=f"'deadband_compensation' must be booleans, got {value!r}")
                changes[p.name] = tuple(value)
            elif p.name == "u_tilde":
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    return SetParametersResult(successful=False, reason=f"'u_tilde' must be a number, got {value!r}")
                changes[p.name] = float(value)
            else:
                try:
                    changes[p.name] = tuple(float(v) for v in value)
                except (TypeError, ValueError):
                    return SetParametersResult(successful=False, reason=f"'{p.name}' must be a list of numbers, got {value!r}")
        new = self._desired.replace(**changes)
        reason = self._controller.request_config(new)
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
        self._desired = new
        self.get_logger().info(f"parameters changed (applied at the next cycle): {changes}")
        return SetParametersResult(successful=True)

    # -- diagnostics -----------------------------------------------------------------------
    def _diagnostics(self) -> list[Any]:
        timing = self._stats.snapshot()
        c = self._controller.counters
        level = severity(self._last_status, self._last_reason)
        n = self._lat_n
        lat = self._latency[:n] if n else np.zeros(1, dtype=np.int64)
        lat_p50, lat_p99 = (float(v) / 1e6 for v in np.percentile(lat, [50, 99]))
        rt = self._loop.rt_status if self._loop is not None else "rclpy timer (no real-time settings)"
        if "refused" in rt and level == 0:
            level = 1
        message = f"{self._last_status.name} ({self._last_reason.name.lower().replace('_', ' ')})"
        values: dict[str, Any] = {
            "state": self._last_status.name,
            "reason": self._last_reason.name,
            **timing.as_dict(),
            "latency_state_to_command_p50_ms": lat_p50,
            "latency_state_to_command_p99_ms": lat_p99,
            "state_watchdog_trips": c.state_trips,
            "setpoint_watchdog_trips": c.setpoint_trips,
            "resumes": c.resumes,
            "rejected_states": c.rejected_states + self.bad_state_msgs,
            "rejected_setpoints": c.rejected_setpoints + self.bad_setpoint_msgs,
            "stamp_mismatch": self.stamp_mismatch,
            "config_changes": c.config_changes,
            "k_p": list(self._controller.config.k_p),
            "commands": self.commands,
            "gc_collections_gen0_1_2": list(self.gc_collections),
            "gc_max_pause_ms": self.gc_max_pause_ms,
            "states_taken": self._state_in.taken,
            "setpoints_taken": self._sp_in.taken,
            "loop_mode": self._loop_mode,
            "input_mode": self._input_mode,
            "input_reliability": self._reliability,
            "realtime": rt,
        }
        return [diagnostic_status(f"{self.get_fully_qualified_name()}: controller", "kbcrane", level, message, values)]

    def close(self) -> None:
        """Stop the loop thread, then command neutral once (the valve watchdogs downstream
        would do it after their timeout; this makes a clean stop immediate)."""
        if self._loop is not None:
            self._loop.stop()
        if self._on_gc in gc.callbacks:
            gc.callbacks.remove(self._on_gc)
        if self._timer is not None:
            self.destroy_timer(self._timer)
        try:
            msg = ValveCommand()
            msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_from_ns(time.time_ns())
            msg.u = [0.0] * self._n
            msg.u_raw = [0.0] * self._n
            msg.state = int(Status.NEUTRAL)
            msg.position_reference = msg.position_error = [math.nan] * self._n
            msg.velocity_reference = [0.0] * self._n
            self._pub.publish(msg)
        except Exception as exc:  # noqa: BLE001 - shutting down: the context may already be gone
            print(f"[kbcrane_control_node] final neutral command not sent: {exc}", flush=True)


def main(args: list[str] | None = None) -> int:
    """Console script ``kbcrane_control_node``."""
    return run_node(ControlNode, args)


if __name__ == "__main__":
    raise SystemExit(main())

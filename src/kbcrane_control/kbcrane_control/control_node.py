"""kbcrane_control_node: the 1 kHz controller (paper eq 29 + eq 34) as a ROS 2 node.

Thin shell around :class:`kbcrane_control.controller.Controller`:

- subscribes ``actuator_state`` (sensor_msgs/JointState) and ``setpoint``
  (kbcrane_msgs/ActuatorSetpoint) as :class:`kbcrane_base.polled.PolledSubscription` s: the
  loop thread takes the newest of each itself on its tick, as serialized bytes, and decodes
  only the fields it needs (:mod:`kbcrane_base.cdr`); building message objects per take cost
  several times more (the comparison is in ``bench/results.md``);
- with the sway feedback on (``sway_feedback_gain`` > 0, issue 18), takes ``payload_state``
  (sensor_msgs/JointState, the rope's angles, ~100 Hz) every :data:`SWAY_TAKE_EVERY` th cycle
  and hands its ``sway_tangential`` entry to the controller, which drops the feedback when the
  sample is older than ``sway_timeout`` (``/diagnostics`` WARN while it is missing);
- publishes ``valve_command`` (kbcrane_msgs/ValveCommand: u, u_raw, state, and the reference
  and error the cycle used) every cycle;
- runs the loop on a dedicated thread on absolute deadlines
  (:class:`kbcrane_base.realtime.PeriodicLoop`, optional SCHED_FIFO + affinity from
  :class:`kbcrane_base.loop_settings.LoopSettings`);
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

Imports neither numba nor kbcrane_sim (``test_control_node_imports.py``): the tuning
subpackage, which needs them, is not part of the robot's runtime.
"""

from __future__ import annotations

import gc
import math
import time
from typing import Any

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from kbcrane_base.cdr import CdrError, decode_actuator_setpoint, decode_joint_state
from kbcrane_base.diagnostics import DiagnosticsPublisher, diagnostic_status
from kbcrane_base.limits import LIMIT_PARAMS, ActuatorLimits
from kbcrane_base.loop_settings import REALTIME_PARAMS, LoopSettings
from kbcrane_base.node_params import declare_params
from kbcrane_base.node_runner import run_node
from kbcrane_base.polled import PolledSubscription
from kbcrane_base.qos import STREAM_QOS
from kbcrane_base.realtime import PeriodicLoop, freeze_long_lived
from kbcrane_base.stamps import stamp_from_ns
from kbcrane_msgs.msg import ActuatorSetpoint, ValveCommand

from .controller import (
    NODE_NAME,
    OPTION_PARAMS,
    Controller,
    ControllerConfig,
    ControlOutput,
    Reason,
    SetpointSample,
    StateSample,
    Status,
    severity,
)
from .sway_feedback import SWAY_PARAMS, TANGENTIAL, SwaySample

_NS = 1_000_000_000

#: Parameters that may change while running (all of them feed eq 29 / eq 34 only).
RUNTIME_PARAMS: dict[str, str] = {
    "k_p": "eq 29 proportional gain per actuator [1/rad, 1/m]; runtime-changeable",
    "deadband_out": "eq 34 deadband u+ per actuator, [0, 1); runtime-changeable",
    "deadband_in": "eq 34 deadband u- per actuator, (-1, 0]; runtime-changeable",
    "u_tilde": "eq 34 small deadband; runtime-changeable",
    "deadband_compensation": "eq 34 on per actuator (false: the valve driver compensates); runtime-changeable",
    **{key: text + "; runtime-changeable" for key, text in OPTION_PARAMS.items()},
    "sway_feedback_gain": SWAY_PARAMS["sway_feedback_gain"],
    "sway_feedback_limit": SWAY_PARAMS["sway_feedback_limit"],
    "sway_feedback_max_angle": SWAY_PARAMS["sway_feedback_max_angle"],
}

#: Runtime parameters that are one number, not one per actuator.
SCALAR_PARAMS = frozenset({"u_tilde", "sway_feedback_gain", "sway_feedback_limit", "sway_feedback_max_angle"})

#: Every parameter the node declares, with its description (defaults and validation live in
#: the cores' ``from_params``, so the ROS-free tools read the crane file the same way).
PARAMS: dict[str, str] = {
    **LIMIT_PARAMS,
    **RUNTIME_PARAMS,
    "extrapolation_horizon": "longest setpoint extrapolation [s]",
    "setpoint_timeout": "setpoint older than this: HOLD, P only, WARN [s]",
    "state_timeout": "actuator state older than this: every valve 0, ERROR [s]",
    "resume_tolerance": "max |x_ref - x| to resume after a state fault [rad, m]",
    "sway_timeout": SWAY_PARAMS["sway_timeout"],
    "control_rate_hz": "loop rate [Hz]",
    **REALTIME_PARAMS,
}

#: payload_state (100 Hz) is taken on every n-th cycle only: a take costs rclpy about as much
#: when nothing waits as when a sample does, and a rope angle 10 ms old changes nothing on a
#: pendulum of seconds.
SWAY_TAKE_EVERY = 10

#: Ticks in the timing and latency statistics of /diagnostics (about 4 s at 1 kHz).
STATS_WINDOW = 4096

#: The input subscriptions: keep-last 1, volatile, best effort. They match the reliable
#: keep-last-1 writers of the sim / hw / path nodes (STREAM_QOS), and a best-effort reader asks
#: for no retransmission of samples the loop would drop anyway.
INPUT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)


class ControlNode(Node):
    """The controller node; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        params = declare_params(self, PARAMS)
        limits = ActuatorLimits.from_params(params)
        cfg = ControllerConfig.from_params(params, limits)
        loop = LoopSettings.from_params(params, "control_rate_hz", 1000.0)
        self._lat_window = STATS_WINDOW
        self._names = list(limits.names)
        self._n = limits.n
        self._controller = Controller(cfg)
        self._desired = cfg  # the latest accepted configuration (may still be pending)
        self._out = ControlOutput.zeros(self._n)
        self._state: StateSample | None = None
        self._setpoint: SetpointSample | None = None
        self._sway: SwaySample | None = None
        self.bad_sway_msgs = 0
        self._state_stamp_ns = 0  # header stamp of the state in use (system clock)
        self._index: np.ndarray | None = None  # JointState order -> configured order
        self._index_for: list[str] | None = None
        self.stamp_mismatch = 0
        self.bad_state_msgs = 0
        self.bad_setpoint_msgs = 0
        self.commands = 0
        self._latency = np.zeros(STATS_WINDOW, dtype=np.int64)
        self._lat_i = 0
        self._lat_n = 0
        self._msg = ValveCommand()
        self._last_status = Status.NEUTRAL
        self._last_reason = Reason.NO_STATE

        self._pub = self.create_publisher(ValveCommand, "valve_command", STREAM_QOS)
        self._state_in = PolledSubscription(self, JointState, "actuator_state", INPUT_QOS, raw=True)
        self._sp_in = PolledSubscription(self, ActuatorSetpoint, "setpoint", INPUT_QOS, raw=True)
        # Always subscribed, so the sway feedback can be turned on while running.
        self._sway_in = PolledSubscription(self, JointState, "payload_state", INPUT_QOS, raw=True)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._diag = DiagnosticsPublisher(self, self._diagnostics, 1.0)
        self._loop = PeriodicLoop(
            loop.period_s, self._tick, name="kbcrane_control", rt_priority=loop.rt_priority,
            cpu=loop.cpu_affinity, window=STATS_WINDOW,
        )
        self._stats = self._loop.stats
        # Everything built so far lives as long as the node: move it out of the collector's
        # sight so a gen-2 pass does not walk it while the loop runs (docs ros-from-pypi).
        freeze_long_lived()
        self.gc_collections = [0, 0, 0]
        self.gc_max_pause_ms = 0.0
        self._gc_t0 = 0
        gc.callbacks.append(self._on_gc)
        self._loop.start()
        self.get_logger().info(
            f"controller at {loop.rate_hz:g} Hz; k_p {list(cfg.k_p)}, "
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
        if self.commands % SWAY_TAKE_EVERY == 0 and self._controller.config.sway_feedback:
            got = self._sway_in.take_latest()
            if got is not None:
                self._take_sway(got[0], got[1], now, now_sys)
        out = self._controller.step(now, self._state, self._setpoint, out=self._out, sway=self._sway)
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

    def _take_state(self, data: bytes, rx_ns: int, now: float, now_sys: int) -> None:
        try:
            stamp, names, position, _velocity = decode_joint_state(data)
        except CdrError:
            self.bad_state_msgs += 1
            return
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

    def _take_sway(self, data: bytes, rx_ns: int, now: float, now_sys: int) -> None:
        try:
            _stamp, names, position, _velocity = decode_joint_state(data)
        except CdrError:
            self.bad_sway_msgs += 1
            return
        if TANGENTIAL not in names or len(position) != len(names):
            self.bad_sway_msgs += 1  # no sway_tangential entry: the feedback treats it as missing
            return
        tangential = float(position[list(names).index(TANGENTIAL)])
        self._sway = SwaySample(received=now - self._age(now_sys, rx_ns), tangential=tangential)

    def _take_setpoint(self, data: bytes, rx_ns: int, now: float, now_sys: int) -> None:
        try:
            stamp_ns, position, velocity, _moving, _goal = decode_actuator_setpoint(data)
        except CdrError:
            self.bad_setpoint_msgs += 1
            return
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
            elif p.name in SCALAR_PARAMS:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    return SetParametersResult(successful=False, reason=f"'{p.name}' must be a number, got {value!r}")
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
        rt = self._loop.rt_status
        if "refused" in rt and level == 0:
            level = 1
        message = f"{self._last_status.name} ({self._last_reason.name.lower().replace('_', ' ')})"
        cfg = self._controller.config
        sway_active = self._controller.sway_feedback_active
        if cfg.sway_feedback and self._controller.sway_feedback_stopped:
            level = max(level, 2)
            message += (f"; sway feedback stopped: rope angle above {cfg.sway_feedback_max_angle:g} rad "
                        "(check the hook sensor's sign); set its parameters again to restart it")
        elif cfg.sway_feedback and self._last_status == Status.RUN and not sway_active:
            level = max(level, 1)
            message += f"; sway feedback off: no payload_state within {cfg.sway_timeout:g} s"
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
            "realtime": rt,
            "sway_feedback_gain": cfg.sway_feedback_gain,
            "sway_feedback_active": sway_active,
            "sway_feedback_trips": c.sway_trips,
            "sway_feedback_angle_trips": c.sway_angle_trips,
            "rejected_sway": c.rejected_sway + self.bad_sway_msgs,
            "sway_taken": self._sway_in.taken,
        }
        return [diagnostic_status(f"{self.get_fully_qualified_name()}: controller", "kbcrane", level, message, values)]

    def close(self) -> None:
        """Stop the loop thread, then command neutral once (the valve watchdogs downstream
        would do it after their timeout; this makes a clean stop immediate)."""
        self._loop.stop()
        if self._on_gc in gc.callbacks:
            gc.callbacks.remove(self._on_gc)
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

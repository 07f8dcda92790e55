"""kbcrane_sim_node: the crane simulation in real time, with the hardware node's topics.

Thin shell around :class:`kbcrane_sim.plant.CraneSim` and :class:`kbcrane_base.command_gate.CommandGate`:

- a dedicated loop thread (:class:`kbcrane_base.realtime.PeriodicLoop`, ``publish_rate_hz``)
  takes the newest ``valve_command`` (kbcrane_msgs/ValveCommand, field ``u``) itself
  (:class:`kbcrane_base.PolledSubscription`), advances the simulation to the wall
  clock (one 1 ms step per tick; after a late tick it catches up, at most 50 steps), and
  publishes ``actuator_state`` (sensor_msgs/JointState: names in configured order, the
  sensors' position, filtered-difference velocity and effort = cylinder force);
- the valve-command rules of the hw node, through the same gate: no valve_command for
  ``command_timeout`` (50 ms), an invalid one, or more than one publisher on valve_command (an
  executor timer counts them, off the loop) means neutral and ERROR;
  ``estop`` / ``reset_estop`` (std_srvs/Trigger): neutral at once, latched until reset;
- ``reset_state`` (std_srvs/Trigger): back to rest at ``initial_position`` (a parameter that
  may be changed at run time, so a test can put the crane anywhere);
- with ``rope_length`` > 0 (the payload hangs on a rope, :mod:`kbcrane_sim.integrator`):
  ``payload_state`` (sensor_msgs/JointState) at ``PAYLOAD_STATE_RATE_HZ``: name
  ``[sway_radial, sway_tangential]``, position = the rope's angle from vertical in the
  slew-fixed radial and tangential directions [rad], velocity [rad/s] (true values,
  :meth:`CraneSim.sway`). ``rope_length`` may change at run time (a winch; 0 <-> > 0 too);
- ``/diagnostics`` at 1 Hz: valve state, achieved rate, real-time factor, loop timing.

Start: ``kbcrane_sim_node --ros-args --params-file config/hmf2020k4.yaml``.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from kbcrane_base.command_gate import CommandGate, Fault, describe, headline, severity
from kbcrane_base.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher, diagnostic_status
from kbcrane_base.limits import LIMIT_PARAMS
from kbcrane_base.loop_settings import REALTIME_PARAMS, LoopSettings
from kbcrane_base.node_params import declare_params, fixed_parameter_refusal
from kbcrane_base.node_runner import run_node
from kbcrane_base.param_values import ConfigError
from kbcrane_base.polled import PolledSubscription
from kbcrane_base.qos import SERVICE_QOS, STREAM_QOS
from kbcrane_base.realtime import PeriodicLoop, freeze_long_lived
from kbcrane_base.services import add_estop_services
from kbcrane_msgs.msg import ValveCommand
from kbcrane_sim.plant import CraneSim, SimParams

NODE_NAME = "kbcrane_sim_node"

#: Most steps one tick advances to catch up with the wall clock after a stall.
MAX_CATCH_UP = 50

#: payload_state rate [Hz]: the pendulum's period is seconds (3.5 s at 3 m), so 100 Hz
#: resolves it finely at a tenth of actuator_state's messages.
PAYLOAD_STATE_RATE_HZ = 100.0
#: The names of payload_state's two entries.
SWAY_NAMES = ["sway_radial", "sway_tangential"]

#: Every parameter of the node (shared /** ones and its own section), with its description;
#: defaults and validation live in SimParams.from_params (so the node and the ROS-free code
#: read them alike) and LoopSettings.from_params.
_OWN = {
    "dt": "fixed simulation step [s]",
    "substeps": "integrator substeps per step",
    "publish_rate_hz": "loop and actuator_state rate [Hz]",
    "command_timeout": "no valve_command this long: neutral and ERROR [s]",
    "seed": "sensor-noise seed",
    "initial_position": "reset position [rad, m, m]; default the middle of each range; may change at run time",
    **REALTIME_PARAMS,
}
_MODEL = (
    "area_out", "area_in", "valve_deadband_out", "valve_deadband_in", "spool_time_constant", "compensator_pressure",
    "supply_pressure", "meter_out_pressure_drop", "neutral_vent_ratio", "orifice_transition_pressure", "bulk_modulus",
    "dead_volume_a", "dead_volume_b", "stop_min", "stop_max", "internal_leakage", "rest_pressure", "cb_side_a",
    "cb_side_b", "cb_crack_pressure_a", "cb_crack_pressure_b", "cb_pilot_ratio", "cb_delta_p", "cb_time_constant",
    "cb_open_pressure_drop", "friction_static", "friction_coulomb", "friction_viscous", "gravity", "column_inertia",
    "main_hinge_offset", "main_hinge_height", "main_boom_mass", "main_boom_length", "main_boom_cog",
    "main_boom_inertia", "knuckle_boom_mass", "knuckle_boom_length", "knuckle_boom_cog", "knuckle_boom_inertia",
    "main_linkage", "knuckle_linkage", "payload_mass", "position_resolution", "position_noise",
    "pressure_resolution", "pressure_noise", "sample_delay", "velocity_filter_hz", "rope_damping",
)
PARAMS: dict[str, str] = {
    **_OWN,
    **LIMIT_PARAMS,
    **{k: "simulation model parameter (see config/hmf2020k4.yaml)" for k in _MODEL},
    "rope_length": "rope from the tool point to the payload [m]; 0 = payload at the tool point; may change at run time",
}
#: Read at start only; initial_position may change (the pose reset_state returns to), and
#: rope_length (a winch).
_FIXED_PARAMS = frozenset(PARAMS) - {"initial_position", "rope_length"}


class SimNode(Node):
    """The simulation node; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        raw = declare_params(self, PARAMS)
        self.params = SimParams.from_params(raw)
        loop = LoopSettings.from_params(raw, "publish_rate_hz", 1000.0)
        p = self.params
        self._names = list(p.names)
        self._sim = CraneSim(p, k=1, seed=p.seed)
        self._sim.step(np.zeros(p.n), 1)  # compile (or load the cached kernel) before the loop starts
        self._sim.reset()
        self._reset_to = np.array(p.initial_position)
        self._sim_lock = threading.Lock()
        self.gate = CommandGate(p.n, p.command_timeout)
        self._cmd_in = PolledSubscription(self, ValveCommand, "valve_command", STREAM_QOS)
        self._pub = self.create_publisher(JointState, "actuator_state", STREAM_QOS)
        self._payload_pub = self.create_publisher(JointState, "payload_state", STREAM_QOS)
        self._payload_msg = JointState()
        self._payload_msg.name = list(SWAY_NAMES)
        self._payload_every = max(1, round(loop.rate_hz / PAYLOAD_STATE_RATE_HZ))
        self._rope = p.rope_length > 0.0
        add_estop_services(self, self.gate.estop, self.gate.reset_estop)
        self.create_service(Trigger, "reset_state", self._on_reset_state, qos_profile=SERVICE_QOS)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._check_timer = self.create_timer(0.05, self._check_graph)
        self._diag = DiagnosticsPublisher(self, self._diagnostics, 1.0)
        # Loop-owned buffers: the tick allocates only the message's lists.
        self._pos = np.zeros((1, p.n))
        self._vel = np.zeros((1, p.n))
        self._eff = np.zeros((1, p.n))
        self._msg = JointState()
        self._msg.name = self._names
        self._t0_ns: int | None = None
        self._steps_done = 0
        self.published = 0
        self.caught_up = 0  #: extra steps run to catch up with the wall clock
        self._last_faults: Fault | None = None
        self._loop_error = ""
        self._loop = PeriodicLoop(loop.period_s, self._tick, name=NODE_NAME, rt_priority=loop.rt_priority,
                                  cpu=loop.cpu_affinity, on_error=self._on_loop_error)
        freeze_long_lived()
        self._loop.start()
        self.get_logger().info(
            f"simulating {', '.join(self._names)} at {loop.rate_hz:g} Hz, dt {p.dt * 1e3:g} ms; "
            f"command_timeout {p.command_timeout * 1e3:g} ms; initial position {list(p.initial_position)}"
        )

    # --- loop thread --------------------------------------------------------------------------
    def _tick(self, now_ns: int) -> None:
        got = self._cmd_in.take_latest()
        u = self.gate.update(now_ns * 1e-9, got[0].u if got is not None else None)
        if self._t0_ns is None:
            self._t0_ns = now_ns
        # Real time: the simulation follows the wall clock, one step per tick normally.
        due = int((now_ns - self._t0_ns) * 1e-9 / self.params.dt) + 1 - self._steps_done
        steps = 1 if due < 1 else min(due, MAX_CATCH_UP)
        sway = None
        with self._sim_lock:
            self._sim.step(u, steps)
            self._sim.measure_into(self._pos, self._vel, self._eff)
            if self._rope and self.published % self._payload_every == 0:
                sway = self._sim.sway()
        self._steps_done += steps
        self.caught_up += steps - 1
        msg = self._msg
        stamp = time.time_ns()
        msg.header.stamp.sec = stamp // 1_000_000_000
        msg.header.stamp.nanosec = stamp % 1_000_000_000
        msg.position = self._pos[0].tolist()
        msg.velocity = self._vel[0].tolist()
        msg.effort = self._eff[0].tolist()
        self._pub.publish(msg)
        self.published += 1
        if sway is not None:
            pm = self._payload_msg
            pm.header.stamp = msg.header.stamp
            pm.position = sway[0][0].tolist()
            pm.velocity = sway[1][0].tolist()
            self._payload_pub.publish(pm)

    def _on_loop_error(self, exc: BaseException) -> None:
        self._loop_error = f"{type(exc).__name__}: {exc}"

    # --- executor -----------------------------------------------------------------------------
    def _check_graph(self) -> None:
        self.gate.set_publisher_count(self.count_publishers(self._cmd_in.topic_name))
        faults = self.gate.faults
        if faults != self._last_faults:
            new = faults & ~(self._last_faults or Fault.NONE)
            if severity(new) == ERROR:
                self.get_logger().error(f"valves neutral: {describe(faults)}")
            elif faults == Fault.NONE:
                self.get_logger().info("running: valve_command drives the valves")
            else:
                self.get_logger().warn(f"valves neutral: {describe(faults)}")
            self._last_faults = faults

    def _on_reset_state(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        with self._sim_lock:
            self._sim.reset(self._reset_to)
            x = self._sim.position[0]
        resp.success = True
        resp.message = f"at rest at {[round(float(v), 6) for v in x]}"
        self.get_logger().info(f"reset_state: {resp.message}")
        return resp

    def _on_set_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        # Refusals first, then apply: an atomic set of initial_position and a fixed name changes nothing.
        refusal = fixed_parameter_refusal(changes, _FIXED_PARAMS)
        if refusal is not None:
            return refusal
        reset_to = None
        rope = None
        for change in changes:
            if change.name == "rope_length":
                try:
                    rope = float(change.value)
                    self.params.replace(rope_length=rope)
                except (TypeError, ValueError, ConfigError) as exc:
                    return SetParametersResult(successful=False, reason=f"rope_length: {exc}")
            if change.name == "initial_position":
                value = change.value
                try:
                    x = np.array([float(v) for v in value], dtype=float)
                except (TypeError, ValueError):
                    return SetParametersResult(successful=False, reason=f"initial_position must be numbers, got {value!r}")
                lo, hi = np.array(self.params.stop_min), np.array(self.params.stop_max)
                if x.shape != (self.params.n,) or not np.all(np.isfinite(x)) or np.any(x < lo) or np.any(x > hi):
                    return SetParametersResult(
                        successful=False, reason=f"initial_position must be {self.params.n} values within the end stops"
                    )
                reset_to = x
        if reset_to is not None:
            self._reset_to = reset_to
        if rope is not None:
            with self._sim_lock:
                self._sim.set_rope_length(rope)
                self.params = self._sim.params
                self._rope = rope > 0.0
            self.get_logger().info(f"rope_length {rope:g} m")
        return SetParametersResult(successful=True)

    def _diagnostics(self) -> list[Any]:
        faults = self.gate.faults
        t = self._loop.stats.snapshot()
        now_ns = time.monotonic_ns()  # the loop's clock, which the gate runs on
        wall = (now_ns - self._t0_ns) * 1e-9 if self._t0_ns is not None else 0.0
        values = {
            "faults": describe(faults),
            **self.gate.diagnostic_values(now_ns * 1e-9),
            "actuator_state_published": self.published,
            "sim_time": self._sim.time,
            "real_time_factor": (self._steps_done * self.params.dt / wall) if wall > 0 else 0.0,
            "catch_up_steps": self.caught_up,
        }
        message = f"{headline(faults)}: {describe(faults)}"
        sim_status = diagnostic_status(f"{NODE_NAME}: valves", "simulation", severity(faults), message, values)
        loop_level = ERROR if self._loop_error else (WARN if t.errors else OK)
        loop_values = {**t.as_dict(), "rt": self._loop.rt_status, "last_error": self._loop_error}
        loop_status = diagnostic_status(f"{NODE_NAME}: loop", "simulation", loop_level, f"{t.rate_hz:.0f} Hz", loop_values)
        return [sim_status, loop_status]

    def close(self) -> None:
        """Stop the loop thread."""
        self._loop.stop()


def main(args: list[str] | None = None) -> int:
    """Console script ``kbcrane_sim_node``."""
    return run_node(SimNode, args)


if __name__ == "__main__":
    sys.exit(main())

"""kbcrane_hw_node: the CAN hardware interface (python-can + the DBC) as a ROS 2 node.

Thin shell around :class:`kbcrane_hw.hw_core.HwCore`:

- the 1 kHz loop thread (:class:`kbcrane_base.realtime.PeriodicLoop`) takes the newest
  ``valve_command`` (kbcrane_msgs/ValveCommand, field ``u``) itself
  (:class:`kbcrane_base.PolledSubscription`), and in the same tick drains the CAN
  receive queue, runs every watchdog and sends at most one VALVE_CMD: the command frame only
  when a fresh valve_command was taken (no periodic task repeats a stale one), or the
  explicit neutral frame every tick while a fault or the estop holds;
- publishes ``actuator_state`` (sensor_msgs/JointState: names in configured order, position in
  actuator space [rad, m, m], velocity from a filtered difference, stamped at CAN receive time);
- ``estop`` / ``reset_estop`` (std_srvs/Trigger): neutral at once, latched until reset;
- an executor timer counts the publishers on valve_command (a graph query, kept off the loop):
  more than one means neutral and ERROR until one is left (the valve-command rules are
  :class:`kbcrane_base.command_gate.CommandGate`'s, as in the sim node);
- ``/diagnostics``: frame rates, error counters, bus state, watchdog state, loop timing.

Start: ``kbcrane_hw_node --ros-args --params-file config/hmf2020k4.yaml -p interface:=socketcan
-p channel:=can0``.
"""

from __future__ import annotations

import math
import sys
from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import JointState

from kbcrane_base.command_gate import describe, severity
from kbcrane_base.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher, diagnostic_status
from kbcrane_base.loop_settings import REALTIME_PARAMS, LoopSettings
from kbcrane_base.node_params import declare_params, refuse_parameter_changes
from kbcrane_base.node_runner import run_node
from kbcrane_base.param_values import number
from kbcrane_base.polled import PolledSubscription
from kbcrane_base.qos import STREAM_QOS
from kbcrane_base.realtime import PeriodicLoop, freeze_long_lived
from kbcrane_base.services import add_estop_services
from kbcrane_hw.bus import BusParams
from kbcrane_hw.codec import Codec, CodecConfig
from kbcrane_hw.hw_core import CommandInput, Fault, HwConfig, HwCore
from kbcrane_msgs.msg import ValveCommand

NODE_NAME = "kbcrane_hw_node"

#: Every parameter of the node, with its description (defaults and validation live in the cores:
#: CodecConfig, HwConfig, BusParams, LoopSettings).
PARAMS: dict[str, str] = {
    "actuator_names": "actuator names in configured order (JointState.name)",
    "position_min": "lower position limit per actuator [rad, m] (checked to fit the DBC range)",
    "position_max": "upper position limit per actuator [rad, m]",
    "interface": "python-can interface: socketcan (default), pcan, kvaser, virtual, udp_multicast, ...",
    "channel": "python-can channel (default can0)",
    "bitrate": "bit/s for interfaces that set it themselves (default 500000; SocketCAN: ip link)",
    "udp_port": "udp_multicast port (default 43113)",
    "dbc_path": "DBC file ('' = the one installed with kbcrane_bringup, share/kbcrane_bringup/config/kbcrane_io.dbc)",
    "command_id": "CAN ID of VALVE_CMD, -1 = as in the DBC",
    "sensor_id": "CAN ID of SENSOR_POS, -1 = as in the DBC",
    "status_id": "CAN ID of IO_STATUS, -1 = as in the DBC",
    "command_signals": "VALVE_CMD signal per actuator",
    "position_signals": "SENSOR_POS position signal per actuator",
    "valid_signals": "SENSOR_POS valid-bit signal per actuator",
    "position_offset": "actuator position at sensor value 0 [rad, m] (retracted pin-to-pin length)",
    "position_sign": "+1 or -1 per actuator: x = position_offset + position_sign * sensor value",
    "max_counter_jump": "alive counter steps accepted (1 = no lost frame tolerated)",
    "command_timeout": "no valve_command this long: neutral frames and ERROR [s]",
    "sensor_timeout": "no valid sensor frame this long: neutral and ERROR [s]",
    "sensor_period": "I/O module sample period [s]",
    "velocity_cutoff_hz": "low-pass cut-off of the velocity difference [Hz]",
    "recover_frames": "consecutive good frames/sends that clear a sensor or bus fault",
    "status_timeout": "no IO_STATUS heartbeat this long: WARN [s]",
    "reopen_after_errors": "consecutive send failures before the bus is closed and reopened",
    "reopen_period": "time between attempts to reopen the bus [s]",
    "foreign_timeout": "FOREIGN_COMMANDER clears after this long without a foreign VALVE_CMD [s]",
    "send_timeout": "python-can send timeout [s] (0: never block the loop)",
    "loop_rate_hz": "loop rate [Hz] (default 1000)",
    **REALTIME_PARAMS,
    "publisher_check_period": "period of the valve_command publisher count check [s]",
    "diagnostics_period": "period of /diagnostics [s]",
}


class HwNode(Node):
    """The hardware-interface node; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        params = declare_params(self, PARAMS)
        refuse_parameter_changes(self, PARAMS)  # read once here; a change would not take effect
        codec = Codec(CodecConfig.from_params(params))
        cfg = HwConfig.from_params(params)
        self._bus_params = BusParams.from_params(params)
        loop = LoopSettings.from_params(params, "loop_rate_hz", 1000.0)
        check = number(params, "publisher_check_period", 0.05, 0.001, 10.0)
        diag = number(params, "diagnostics_period", 0.5, 0.01, 60.0)
        self._names = list(codec.config.actuator_names)
        self._hardware_id = f"{self._bus_params.interface}:{self._bus_params.channel}"
        # The loop opens the bus on its first tick (no slow work in the constructor) and
        # reopens it whenever it is gone.
        self.core = HwCore(codec, cfg, self._bus_params.open)
        self._cmd_in = PolledSubscription(self, ValveCommand, "valve_command", STREAM_QOS)
        self._pub = self.create_publisher(JointState, "actuator_state", STREAM_QOS)
        add_estop_services(self, self.core.estop, self.core.reset_estop)
        self._check_timer = self.create_timer(check, self._check_graph)
        self._diag = DiagnosticsPublisher(self, self._diagnostics, diag)
        self._last_faults: Fault | None = None
        self.published = 0
        self._loop = PeriodicLoop(loop.period_s, self._tick, name=NODE_NAME, rt_priority=loop.rt_priority,
                                  cpu=loop.cpu_affinity, on_error=self._on_loop_error)
        self._loop_error = ""
        freeze_long_lived()
        self._loop.start()
        self.get_logger().info(
            f"CAN {self._hardware_id} at {self._bus_params.bitrate} bit/s, DBC {codec.config.dbc_path}: "
            f"VALVE_CMD 0x{codec.command_id:X}, SENSOR_POS 0x{codec.sensor_id:X}, IO_STATUS 0x{codec.status_id:X}; "
            f"loop {loop.rate_hz:g} Hz; command_timeout {cfg.command_timeout * 1e3:g} ms, sensor_timeout {cfg.sensor_timeout * 1e3:g} ms"
        )

    # --- loop thread --------------------------------------------------------------------------
    def _tick(self, _now_ns: int) -> None:
        got = self._cmd_in.take_latest()
        res = self.core.step(CommandInput(got[0].u) if got is not None else None)
        st = res.state
        if st is not None:
            msg = JointState()
            sec = math.floor(st.stamp)
            msg.header.stamp.sec = int(sec)
            msg.header.stamp.nanosec = min(int((st.stamp - sec) * 1e9), 999_999_999)
            msg.name = self._names
            msg.position = list(st.position)
            msg.velocity = list(st.velocity)
            self._pub.publish(msg)
            self.published += 1

    def _on_loop_error(self, exc: BaseException) -> None:
        # A bug, not a CAN error (those are results): the I/O module's watchdog covers a dead
        # tick; try a neutral frame now and report.
        self._loop_error = f"{type(exc).__name__}: {exc}"
        try:
            self.core.send_neutral()
        except Exception as again:  # noqa: BLE001 - best effort on an already broken path
            self._loop_error += f"; neutral failed too: {again}"

    # --- executor -----------------------------------------------------------------------------
    def _check_graph(self) -> None:
        self.core.set_publisher_count(self.count_publishers(self._cmd_in.topic_name))
        faults = self.core.faults
        if faults != self._last_faults:
            text = describe(faults)
            new = faults & ~(self._last_faults or Fault.NONE)
            if severity(new) == ERROR:
                self.get_logger().error(f"valves neutral: {text} ({self.core.last_error or 'no CAN error'})")
            elif faults == Fault.NONE:
                self.get_logger().info("running: commands go to the valves")
            else:
                self.get_logger().warn(f"conditions: {text}")
            self._last_faults = faults

    def _diagnostics(self) -> list[Any]:
        snap = self.core.refresh_snapshot()
        values = dict(snap.values)
        values["actuator_state_published"] = self.published
        can_status = diagnostic_status(f"{NODE_NAME}: CAN", self._hardware_id, snap.level, snap.message, values)
        t = self._loop.stats.snapshot()
        loop_level = ERROR if self._loop_error else (WARN if t.errors else OK)
        loop_values = {**t.as_dict(), "rt": self._loop.rt_status, "last_error": self._loop_error}
        loop_status = diagnostic_status(
            f"{NODE_NAME}: loop", self._hardware_id, loop_level, f"{t.rate_hz:.0f} Hz", loop_values
        )
        return [can_status, loop_status]

    def close(self) -> None:
        """Stop the loop and leave the valves with a last neutral frame."""
        self._loop.stop()
        self.core.close()


def main(args: list[str] | None = None) -> int:
    """Console script ``kbcrane_hw_node``."""
    return run_node(HwNode, args)


if __name__ == "__main__":
    sys.exit(main())

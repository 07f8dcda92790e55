"""kbcrane_sim_node as a separate process over DDS: stream, motion, watchdog, single
commander, latched estop, reset_state. Needs the private namespace (scripts/test.sh)."""

from __future__ import annotations

import subprocess
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from kbcrane_base.qos import STREAM_QOS
from kbcrane_base.testing.processes import kbcrane_cli
from kbcrane_msgs.msg import ValveCommand

NS = "/simtest"


class Probe:
    """Subscriptions and publishers of one test, on the test node."""

    def __init__(self, test_node: Any) -> None:
        self.t = test_node
        node = test_node.node
        self.states: list[JointState] = []
        self.diag: list[Any] = []
        node.create_subscription(JointState, f"{NS}/actuator_state", self.states.append, STREAM_QOS)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.cmd = node.create_publisher(ValveCommand, f"{NS}/valve_command", STREAM_QOS)
        self.clients = {
            name: node.create_client(Trigger, f"{NS}/{name}") for name in ("estop", "reset_estop", "reset_state")
        }

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "kbcrane_sim_node: valves":
                self.diag.append(status)

    def publish(self, u: list[float], seconds: float, rate: float = 200.0) -> None:
        """Publish ``u`` at ``rate`` for ``seconds`` while spinning."""
        msg = ValveCommand()
        msg.u = u
        for _ in range(int(seconds * rate)):
            self.cmd.publish(msg)
            self.t.spin_for(1.0 / rate)

    def last_position(self) -> list[float]:
        return list(self.states[-1].position)

    def wait_level(self, level: int, text: str, timeout: float = 5.0) -> Any:
        self.diag.clear()
        ok = self.t.spin_until(
            lambda: any(d.level == bytes([level]) and text in d.message for d in self.diag), timeout
        )
        assert ok, f"no diagnostics with level {level} and '{text}': {[(d.level, d.message) for d in self.diag]}"
        return self.diag[-1]

    def trigger(self, name: str) -> Trigger.Response:
        return self.t.call(self.clients[name], Trigger.Request())


@pytest.fixture
def sim(launch: Any, test_node: Any) -> Probe:
    proc = launch("kbcrane_sim_node", ns=NS)
    probe = Probe(test_node)
    assert test_node.spin_until(lambda: len(probe.states) > 50, 30.0), proc.log_text()
    return probe


@pytest.mark.slow  # five `kbcrane param` processes and the ring-down: about 21 s
def test_stream_motion_watchdog_and_reset(sim: Probe) -> None:
    first = sim.states[-1]
    assert list(first.name) == ["slew", "main", "knuckle"]
    assert len(first.position) == len(first.velocity) == len(first.effort) == 3
    assert first.effort[1] > 0, "the main cylinder carries the boom: positive force"
    sim.wait_level(1, "no_command_yet")

    # Commanded: the main cylinder extends at about Q / A.
    x0 = sim.last_position()
    sim.publish([0.0, 0.8, 0.0], 1.5)
    x1 = sim.last_position()
    assert x1[1] - x0[1] > 0.01
    assert abs(x1[0] - x0[0]) < 1e-3 and abs(x1[2] - x0[2]) < 2e-3

    # Silence: the watchdog puts the valves neutral and reports ERROR.
    status = sim.wait_level(2, "command_stale")
    # At least one trip (a loaded machine can starve the test's own publishing past 50 ms).
    assert int({kv.key: kv.value for kv in status.values}["command_timeouts"]) >= 1
    # Closing the valves at speed rings the boom on its oil columns until stiction locks it: in the
    # plant core the true position last moves 0.66 s after neutral (0.27 mm between 0.55 and 1.05 s).
    # The 1 Hz diagnostics can report the trip as soon as it happens (50 ms after the last command),
    # so wait out the whole ring-down; then what is left is sensor noise (5 um) and quantization (10 um).
    sim.t.spin_for(1.0)
    xa = sim.last_position()
    sim.t.spin_for(0.5)
    assert abs(sim.last_position()[1] - xa[1]) < 1e-4, "neutral valves: the boom stays"

    # reset_state, to a position set at run time with `kbcrane param` (a process of its own).
    # The crane file leaves initial_position unset (mid-stroke by default): the value's YAML
    # gives it its type.
    before = kbcrane("param", "get", "sim", "initial_position")
    assert before.returncode == 0 and before.stdout.strip() == (
        "initial_position: not set (the node's built-in default applies)"), before.stdout + before.stderr
    outside = kbcrane("param", "set", "sim", "initial_position=[0.5, 9.0, 1.3]")
    assert outside.returncode == 1 and "initial_position must be 3 values within the end stops" in outside.stdout
    done = kbcrane("param", "set", "sim", "initial_position=[0.5, 1.4, 1.3]")
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.splitlines() == ["set success=true", "initial_position=[0.5, 1.4, 1.3]"]
    fixed = kbcrane("param", "set", "sim", "dt=0.002")
    assert fixed.returncode == 1 and "'dt' is read at start only" in fixed.stdout, fixed.stdout
    # All or none: with a fixed name in the same set, initial_position stays [0.5, 1.4, 1.3].
    mixed = kbcrane("param", "set", "sim", "initial_position=[0.2, 1.4, 1.3]", "dt=0.002")
    assert mixed.returncode == 1 and "'dt' is read at start only" in mixed.stdout, mixed.stdout
    assert sim.trigger("reset_state").success
    sim.states.clear()
    sim.t.spin_until(lambda: len(sim.states) > 20, 5.0)
    assert sim.last_position() == pytest.approx([0.5, 1.4, 1.3], abs=1e-3)
    # A winch (issue #18): rope_length changes at run time; with a rope, payload_state flows at
    # ~100 Hz (the payload hangs plumb after the reset, the crane holds: no sway).
    payload: list[JointState] = []
    sim.t.node.create_subscription(JointState, f"{NS}/payload_state", payload.append, STREAM_QOS)
    sim.t.spin_for(0.5)
    assert payload == []  # rope_length 0 in the crane file: nothing hangs
    node = f"{NS}/kbcrane_sim_node"
    assert not sim.t.set_parameter(node, "rope_length", 0.01).successful
    assert sim.t.set_parameter(node, "rope_length", 2.0).successful
    sim.t.spin_until(lambda: len(payload) > 5, 5.0)
    t0 = len(payload)
    sim.t.spin_for(1.0)
    assert 50 <= len(payload) - t0 <= 150
    last = payload[-1]
    assert list(last.name) == ["sway_radial", "sway_tangential"]
    assert len(last.position) == 2 and len(last.velocity) == 2
    assert max(abs(v) for v in last.position) < 1e-3


def kbcrane(*args: str) -> subprocess.CompletedProcess:
    return kbcrane_cli(NS, *args)


def test_estop_latches_and_a_second_commander_is_a_fault(sim: Probe) -> None:
    sim.publish([0.0, 0.0, 0.8], 0.5)
    assert sim.trigger("estop").success
    x0 = sim.last_position()
    sim.publish([0.0, 0.0, 0.8], 1.0)
    status = sim.wait_level(2, "estop", timeout=3.0)
    assert "estop" in status.message
    assert abs(sim.last_position()[2] - x0[2]) < 2e-3, "estop: commands are ignored"

    assert sim.trigger("reset_estop").success
    x1 = sim.last_position()
    sim.publish([0.0, 0.0, 0.8], 1.0)
    assert sim.last_position()[2] - x1[2] > 0.01, "after reset_estop fresh commands drive again"

    # A second publisher on valve_command: neutral and ERROR.
    second = sim.t.node.create_publisher(ValveCommand, f"{NS}/valve_command", STREAM_QOS)
    msg = ValveCommand()
    msg.u = [0.0, 0.0, 0.8]
    for _ in range(100):
        sim.cmd.publish(msg)
        second.publish(msg)
        sim.t.spin_for(0.01)
    status = sim.wait_level(2, "multiple_publishers", timeout=3.0)
    values = {kv.key: kv.value for kv in status.values}
    assert values["valve_command_publishers"] == "2"
    x2 = sim.last_position()
    for _ in range(50):
        sim.cmd.publish(msg)
        sim.t.spin_for(0.01)
    assert abs(sim.last_position()[2] - x2[2]) < 2e-3

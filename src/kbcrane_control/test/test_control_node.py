"""kbcrane_control_node as its own process over DDS: stale state, stale setpoint, runtime gains.

The test process plays the sim (actuator_state) and the path generator (setpoint) from a
publisher thread at 500 Hz and reads valve_command by taking the newest sample (as the nodes do).
No timed asserts: the 50 ms rule is checked as an invariant on the commands' own stamps (no
command stamped more than 50 ms after the last state may be non-zero), which a slow machine
cannot break by being slow, and the measured delay is printed.
"""

from __future__ import annotations

import math
import subprocess
import threading
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")

from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState

from kbcrane_base.polled import PolledSubscription
from kbcrane_base.qos import STREAM_QOS
from kbcrane_base.share import default_crane_file
from kbcrane_base.stamps import stamp_from_ns, stamp_to_ns
from kbcrane_base.testing.processes import kbcrane_cli
from kbcrane_msgs.msg import ActuatorSetpoint, ValveCommand

NS = "/ctltest"
CONFIG = default_crane_file()
NAMES = ["slew", "main", "knuckle"]
X0 = [0.0, 1.5, 1.4]
K_P = np.array([4.68, 4.72, 19.71])
STATE_TIMEOUT_NS = 20_000_000  #: the crane file's state_timeout (0.02 s)
RUN, HOLD, NEUTRAL = 0, 1, 2


class Command(NamedTuple):
    """One valve_command sample as the test saw it."""

    stamp: int  #: header stamp [ns]
    u: list[float]
    u_raw: list[float]
    state: int
    x_ref: list[float]  #: position_reference
    v_ref: list[float]  #: velocity_reference
    error: list[float]  #: position_error


class FakeGraph:
    """Publishes actuator_state and setpoint from a thread; collects valve_command samples."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.state_pub = node.create_publisher(JointState, f"{NS}/actuator_state", STREAM_QOS)
        self.sp_pub = node.create_publisher(ActuatorSetpoint, f"{NS}/setpoint", STREAM_QOS)
        self.cmd = PolledSubscription(node, ValveCommand, f"{NS}/valve_command")
        self.position = list(X0)
        self.setpoint = [X0[0] + 0.01, X0[1] + 0.004, X0[2] - 0.002]  # within resume tolerance
        self.send_state = True
        self.send_setpoint = True
        self.last_state_ns = 0
        self.last_setpoint_ns = 0
        self.max_state_gap_ns = 0  #: longest time between two of this process's state publishes (reset by tests)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.commands: list[Command] = []

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)

    def _run(self) -> None:
        js = JointState()
        js.name = NAMES
        sp = ActuatorSetpoint()
        while not self._stop.is_set():
            now = time.time_ns()
            if self.send_state:
                js.header.stamp.sec, js.header.stamp.nanosec = stamp_from_ns(now)
                js.position = list(self.position)
                js.velocity = [0.0] * 3
                self.state_pub.publish(js)
                if self.last_state_ns:
                    self.max_state_gap_ns = max(self.max_state_gap_ns, now - self.last_state_ns)
                self.last_state_ns = now
            if self.send_setpoint:
                sp.header.stamp.sec, sp.header.stamp.nanosec = stamp_from_ns(now)
                sp.position = list(self.setpoint)
                sp.velocity = [0.0] * 3
                self.sp_pub.publish(sp)
                self.last_setpoint_ns = now
            time.sleep(0.002)

    def poll(self, seconds: float) -> None:
        """Collect commands for ``seconds`` (newest sample every 0.5 ms)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            got = self.cmd.take_latest()
            if got is not None:
                m = got[0]
                self.commands.append(Command(stamp_to_ns(m.header.stamp), list(m.u), list(m.u_raw), int(m.state),
                                             list(m.position_reference), list(m.velocity_reference),
                                             list(m.position_error)))
            time.sleep(0.0005)

    def poll_until(self, pred: Any, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            n = len(self.commands)
            self.poll(0.01)
            if any(pred(c) for c in self.commands[n:]):
                return True
        return False


def _states_seen(commands: list[Command]) -> str:
    """What a failed wait saw: how many commands of each state, and the newest stamps' spacing."""
    counts = {name: sum(c.state == v for c in commands) for name, v in (("RUN", RUN), ("HOLD", HOLD), ("NEUTRAL", NEUTRAL))}
    gaps = np.diff([c.stamp for c in commands]) * 1e-6 if len(commands) > 1 else np.zeros(0)
    return f"{len(commands)} commands {counts}, largest stamp gap {gaps.max() if gaps.size else float('nan'):.1f} ms"


@pytest.fixture
def graph(launch: Any, test_node: Any) -> Any:
    proc = launch("kbcrane_control_node", ns=NS)
    g = FakeGraph(test_node.node)
    g.start()
    ok = g.poll_until(lambda c: c.state == RUN, 20.0)
    if not ok:
        g.stop()
        pytest.fail("controller never reached RUN; its log:\n" + proc.log_text()[-3000:])
    yield g, proc, test_node
    g.stop()


def test_runs_on_fresh_inputs_with_eq29(graph: Any) -> None:
    g, _, _ = graph
    g.commands.clear()
    g.poll(0.2)
    runs = [c for c in g.commands if c.state == RUN]
    assert runs, "no RUN commands"
    expected = K_P * (np.array(g.setpoint) - np.array(g.position))  # v_ref = 0: P only
    np.testing.assert_allclose(runs[-1].u_raw, expected, atol=1e-9)
    assert runs[-1].stamp > 0, "valve_command is stamped"
    # What the cycle used: the setpoint (v = 0, so extrapolation changes nothing), e = x_ref - x.
    np.testing.assert_allclose(runs[-1].x_ref, g.setpoint, atol=1e-12)
    assert runs[-1].v_ref == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(runs[-1].error, np.array(g.setpoint) - np.array(g.position), atol=1e-12)


def test_stale_state_gives_zero_commands_within_50ms(graph: Any) -> None:
    g, _, _ = graph
    g.poll(0.1)
    g.send_state = False
    time.sleep(0.003)
    last_state = g.last_state_ns
    g.commands.clear()
    assert g.poll_until(lambda c: c.state == NEUTRAL, 5.0), "no NEUTRAL command after the state stopped"
    g.poll(0.1)
    late = [c for c in g.commands if c.stamp > last_state + 50_000_000]
    assert late, "no command observed more than 50 ms after the last state"
    for c in late:
        assert c.state == NEUTRAL and c.u == [0.0, 0.0, 0.0] and c.u_raw == [0.0, 0.0, 0.0], (c.stamp - last_state) / 1e6
        assert all(math.isnan(v) for v in c.x_ref + c.error), "NEUTRAL: no reference, no error"
    first = min(c.stamp for c in g.commands if c.state == NEUTRAL)
    print(f"\nfirst zero command {(first - last_state) / 1e6:.1f} ms after the last state (state_timeout 20 ms)")
    # Resume: fresh state and the (still fresh, near) setpoint.
    g.send_state = True
    assert g.poll_until(lambda c: c.state == RUN, 5.0)


def test_stale_setpoint_gives_hold_on_last_commanded(graph: Any) -> None:
    g, proc, _ = graph
    for attempt in range(3):
        assert g.poll_until(lambda c: c.state == RUN, 5.0)
        g.poll(0.05)
        anchor = list(g.setpoint)
        g.max_state_gap_ns = 0
        g.send_setpoint = False
        n = len(g.commands)
        if g.poll_until(lambda c: c.state == HOLD, 5.0):
            break
        # NEUTRAL instead is the state watchdog's right answer when this process's own state
        # stream stalled past state_timeout (20 ms) in the same window (the pytest process's
        # garbage collector did so twice in full suites before the frozen_heap fixture; a pause of
        # the whole machine can still, docs/measurements.md): then the case is tried again, else it fails
        seen = _states_seen(g.commands[n:])
        assert g.max_state_gap_ns > STATE_TIMEOUT_NS, (
            f"no HOLD after the setpoint stopped: {seen}, the test's state stream never stalled past "
            f"state_timeout (longest gap {g.max_state_gap_ns / 1e6:.1f} ms); controller log:\n{proc.log_text()[-3000:]}")
        print(f"attempt {attempt}: {seen}; the test's own state stream stalled {g.max_state_gap_ns / 1e6:.0f} ms")
        g.send_setpoint = True
    else:
        pytest.fail("no HOLD in three tries, each with a stall of the test's own state stream")
    g.commands.clear()
    g.position = [X0[0] + 0.005, X0[1] + 0.001, X0[2]]  # the crane moves; the hold stays anchored
    g.poll(0.2)
    hold = [c for c in g.commands if c.state == HOLD]
    assert hold and all(c.state != NEUTRAL for c in g.commands)
    expected = K_P * (np.array(anchor) - np.array(g.position))
    np.testing.assert_allclose(hold[-1].u_raw, expected, atol=1e-9)
    np.testing.assert_allclose(hold[-1].x_ref, anchor, atol=1e-12)  # the anchor, not the crane
    np.testing.assert_allclose(hold[-1].error, np.array(anchor) - np.array(g.position), atol=1e-12)
    # A fresh setpoint near the anchor: back to RUN.
    g.send_setpoint = True
    assert g.poll_until(lambda c: c.state == RUN, 5.0)


def _set_params(test_node: Any, **values: list[float]) -> Any:
    client = test_node.node.create_client(SetParameters, f"{NS}/kbcrane_control_node/set_parameters")
    req = SetParameters.Request()
    for name, value in values.items():
        req.parameters.append(
            ParameterMsg(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=value))
        )
    return test_node.call(client, req).results


def test_runtime_gain_change_takes_effect(graph: Any) -> None:
    g, _, test_node = graph
    err = np.array(g.setpoint) - np.array(g.position)
    results = _set_params(test_node, k_p=[1.0, 10.0, 30.0])
    assert results[0].successful, results[0].reason
    target = np.array([1.0, 10.0, 30.0]) * err
    g.commands.clear()
    assert g.poll_until(lambda c: c.state == RUN and np.allclose(c.u_raw, target, atol=1e-9), 5.0)
    # Invalid: refused with a reason naming it, and the old gains stay.
    results = _set_params(test_node, k_p=[1.0, -10.0, 30.0])
    assert not results[0].successful and "k_p" in results[0].reason
    results = _set_params(test_node, state_timeout=[1.0])
    assert not results[0].successful and "fixed while running" in results[0].reason
    g.commands.clear()
    g.poll(0.1)
    np.testing.assert_allclose(g.commands[-1].u_raw, target, atol=1e-9)


def kbcrane(*args: str) -> subprocess.CompletedProcess:
    return kbcrane_cli(NS, *args)


@pytest.mark.slow  # a dozen kbcrane processes against the node: about 28 s
def test_kbcrane_param_changes_gains_and_names_refusals(graph: Any, tmp_path: Path) -> None:
    """``kbcrane param`` (standing in for ros2 param) against the running controller."""
    from kbcrane_control.tuning.report import write_gains_fragment

    g, _, _ = graph
    err = np.array(g.setpoint) - np.array(g.position)
    listed = kbcrane("param", "list", "control")
    assert listed.returncode == 0, listed.stdout + listed.stderr
    assert {"k_p", "deadband_out", "u_tilde", "control_rate_hz"} <= set(listed.stdout.split())
    got = kbcrane("param", "get", "control", "k_p", "u_tilde")
    assert got.returncode == 0, got.stderr
    assert got.stdout.splitlines() == ["k_p=[4.68, 4.72, 19.71]", "u_tilde=0.01"]

    # YAML integers where k_p is a double array: converted, set, printed back, applied.
    done = kbcrane("param", "set", "control", "k_p=[1, 10, 30]")
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.splitlines() == ["set success=true", "k_p=[1.0, 10.0, 30.0]"]
    target = np.array([1.0, 10.0, 30.0]) * err
    g.commands.clear()
    assert g.poll_until(lambda c: c.state == RUN and np.allclose(c.u_raw, target, atol=1e-9), 5.0)

    # The node refuses, naming why (exit 1); the client refuses text that cannot be the type (exit 2).
    short = kbcrane("param", "set", "control", "k_p=[1, 2]")
    assert short.returncode == 1 and "set success=false" in short.stdout and "k_p" in short.stdout, short.stdout
    fixed = kbcrane("param", "set", "control", "control_rate_hz=500")
    assert fixed.returncode == 1 and "'control_rate_hz' is fixed while running" in fixed.stdout, fixed.stdout
    typo = kbcrane("param", "set", "control", "k_pp=[1, 2, 3]")
    assert typo.returncode == 2 and "/ctltest/kbcrane_control_node declares no parameter 'k_pp'" in typo.stderr, typo.stderr
    text = kbcrane("param", "set", "control", "k_p=[1, x, 3]")
    assert text.returncode == 2 and "/ctltest/kbcrane_control_node: parameter 'k_p' (double array) element 1: expected a double, got 'x'" in text.stderr, text.stderr
    unknown = kbcrane("param", "get", "control", "k_p", "nope")
    assert unknown.returncode == 1 and unknown.stdout.splitlines() == ["k_p=[1.0, 10.0, 30.0]"]
    assert "declares no parameter 'nope'" in unknown.stderr

    # kbcrane tune's gains file, loaded into the running node: the tuned gains take effect.
    gains = write_gains_fragment(tmp_path / "kbcrane_control_gains.yaml", [2.0, 3.0, 4.0])
    loaded = kbcrane("param", "set", "control", "--file", str(gains))
    assert loaded.returncode == 0, loaded.stdout + loaded.stderr
    assert loaded.stdout.splitlines() == ["set success=true", "k_p=[2.0, 3.0, 4.0]"]
    target = np.array([2.0, 3.0, 4.0]) * err
    g.commands.clear()
    assert g.poll_until(lambda c: c.state == RUN and np.allclose(c.u_raw, target, atol=1e-9), 5.0)

    # An option beyond the paper at runtime (issue 17): the setpoint stands (planned rest), so an
    # in-position window wider than each error shuts every valve (eq 29 sees no error there);
    # one past resume_tolerance is refused, named.
    assert np.all(np.abs(err) < [0.012, 0.0045, 0.0025])
    window = kbcrane("param", "set", "control", "rest_window=[0.012, 0.0045, 0.0025]")
    assert window.returncode == 0, window.stdout + window.stderr
    g.commands.clear()
    assert g.poll_until(lambda c: c.state == RUN and np.all(np.asarray(c.u_raw) == 0.0) and np.all(np.asarray(c.u) == 0.0), 5.0)
    wide = kbcrane("param", "set", "control", "rest_window=[0.0, 0.05, 0.0]")
    assert wide.returncode == 1 and "rest_window of 'main'" in wide.stdout, wide.stdout


def params_file_with(tmp_path: Path, **values: Any) -> Path:
    """The crane file with ``values`` put into the controller's own section.

    (A ``-p`` override does not beat a key of the node's ``/**/kbcrane_control_node`` section.)
    """
    doc = yaml.safe_load(CONFIG.read_text())
    doc["/**/kbcrane_control_node"]["ros__parameters"].update(values)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_diagnostics_report_timing_watchdogs_and_realtime(launch: Any, test_node: Any, tmp_path: Path) -> None:
    """/diagnostics at 1 Hz with the loop figures; SCHED_FIFO and affinity applied or reported refused."""
    from diagnostic_msgs.msg import DiagnosticArray

    proc = launch("kbcrane_control_node", ns=NS, params=params_file_with(tmp_path, rt_priority=10, cpu_affinity=0))
    got: list[Any] = []
    test_node.node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: got.extend(s for s in m.status if f"{NS}/kbcrane_control_node" in s.name), 10,
    )
    assert test_node.spin_until(lambda: len(got) >= 2, 20.0), proc.log_text()[-2000:]
    values = {kv.key: kv.value for kv in got[-1].values}
    for key in ("rate_hz", "period_p50_ms", "period_p99_ms", "period_max_ms", "overruns", "compute_p50_ms",
                "compute_max_ms", "state_watchdog_trips", "setpoint_watchdog_trips", "realtime", "state"):
        assert key in values, key
    assert float(values["rate_hz"]) > 0
    assert "SCHED_FIFO" in values["realtime"] and "CPU 0" in values["realtime"]
    # No inputs at all: valves neutral and ERROR.
    assert values["state"] == "NEUTRAL" and got[-1].level == b"\x02"


def test_sway_feedback_follows_payload_state_and_drops_it_when_stale(launch: Any, test_node: Any,
                                                                     tmp_path: Path) -> None:
    """With sway_feedback_gain on, payload_state's sway_tangential adds gain * angle to the
    slew's feed-forward (u_raw += gain * angle / v_max_out); when payload_state stops, the
    feedback is dropped (u_raw back to eq 29's) and /diagnostics says so at WARN."""
    from diagnostic_msgs.msg import DiagnosticArray

    gain, angle = 0.4, 0.02
    proc = launch("kbcrane_control_node", ns=NS, params=params_file_with(tmp_path, sway_feedback_gain=gain))
    diags: list[Any] = []
    test_node.node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: diags.extend(s for s in m.status if f"{NS}/kbcrane_control_node" in s.name), 10,
    )
    g = FakeGraph(test_node.node)
    payload_pub = test_node.node.create_publisher(JointState, f"{NS}/payload_state", STREAM_QOS)
    sending = threading.Event()
    sending.set()
    stop = threading.Event()

    def send_payload() -> None:
        msg = JointState()
        msg.name = ["sway_radial", "sway_tangential"]
        while not stop.is_set():
            if sending.is_set():
                msg.header.stamp.sec, msg.header.stamp.nanosec = stamp_from_ns(time.time_ns())
                msg.position = [0.05, angle]  # the radial entry is not used
                msg.velocity = [0.0, 0.0]
                payload_pub.publish(msg)
            time.sleep(0.01)

    sender = threading.Thread(target=send_payload, daemon=True)
    g.start()
    sender.start()
    try:
        plain = K_P * (np.array(g.setpoint) - np.array(X0))
        with_sway = plain.copy()
        with_sway[0] += gain * angle / 0.1  # v_max_out of the slew (Table 2)
        assert g.poll_until(lambda c: c.state == RUN and np.allclose(c.u_raw, with_sway, atol=1e-9), 20.0), \
            proc.log_text()[-3000:]
        sending.clear()
        g.commands.clear()
        assert g.poll_until(lambda c: c.state == RUN and np.allclose(c.u_raw, plain, atol=1e-9), 5.0)
        diags.clear()
        assert test_node.spin_until(lambda: len(diags) >= 2, 10.0)
        values = {kv.key: kv.value for kv in diags[-1].values}
        assert diags[-1].level == b"\x01" and "sway feedback off" in diags[-1].message, diags[-1].message
        assert values["sway_feedback_active"] == "False" and int(values["sway_feedback_trips"]) == 1
        sending.set()  # back: the feedback resumes
        assert g.poll_until(lambda c: np.allclose(c.u_raw, with_sway, atol=1e-9), 5.0)
        # the gain is runtime-changeable (one number): 0 turns the feedback off
        client = test_node.node.create_client(SetParameters, f"{NS}/kbcrane_control_node/set_parameters")
        req = SetParameters.Request()
        req.parameters.append(ParameterMsg(name="sway_feedback_gain", value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=0.0)))
        results = test_node.call(client, req).results
        assert results[0].successful, results[0].reason
        g.commands.clear()
        assert g.poll_until(lambda c: c.state == RUN and np.allclose(c.u_raw, plain, atol=1e-9), 5.0)
    finally:
        stop.set()
        sender.join(2.0)
        g.stop()

"""kbcrane_hw_node and kbcrane_can_emulator as separate processes over python-can udp_multicast
(inside the private network namespace only), with valve_command published from this test.

Checks the node end to end: commands reach the emulated valves and actuator_state comes back;
a stale command, a corrupt sensor stream (requested by an EMU_FAULT frame from this process),
the estop and a second valve_command publisher each end in neutral frames on the bus and ERROR
on /diagnostics, and each recovers.
"""

from __future__ import annotations

import os
import random
import threading
import time
from collections.abc import Callable, Iterator

import can
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from kbcrane_base.params_file import load_node_params
from kbcrane_base.qos import STREAM_QOS
from kbcrane_hw.bus import ensure_multicast_route
from kbcrane_hw.codec import CmdMode, Codec, CodecConfig, CommandSample, FaultKind
from kbcrane_msgs.msg import ValveCommand

pytestmark = pytest.mark.e2e


class BusWatch:
    """A udp_multicast bus in the test process: records decoded VALVE_CMD frames, sends requests."""

    def __init__(self, codec: Codec, channel: str, port: int) -> None:
        self.codec = codec
        self.bus = can.Bus(interface="udp_multicast", channel=channel, port=port, fd=False)
        self.frames: list[tuple[float, CommandSample]] = []
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(0.05)
            if msg is not None and msg.arbitration_id == self.codec.command_id:
                d = self.codec.decode_command(msg)
                if isinstance(d, CommandSample):
                    with self._lock:
                        self.frames.append((time.monotonic(), d))
                        del self.frames[:-5000]

    def since(self, t: float) -> list[CommandSample]:
        with self._lock:
            return [d for (ts, d) in self.frames if ts >= t]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.bus.shutdown()


@pytest.fixture
def graph(launch, test_node) -> Iterator[dict]:  # type: ignore[no-untyped-def]
    assert ensure_multicast_route(), "udp_multicast needs the private namespace (scripts/isolated.sh)"
    channel = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
    port = random.randint(20000, 60000)
    codec = Codec(CodecConfig.from_params(load_node_params("kbcrane_hw_node")))
    watch = BusWatch(codec, channel, port)
    emu = launch(
        "kbcrane_can_emulator",
        ros=False,
        args=[
            "--interface",
            "udp_multicast",
            "--channel",
            channel,
            "--plant",
            "ideal",
            "--ros-args",
            "-p",
            f"udp_port:={port}",
        ],
    )
    hw = launch(
        "kbcrane_hw_node",
        overrides={"interface": "udp_multicast", "channel": channel, "udp_port": port, "diagnostics_period": 0.1},
    )
    node = test_node.node
    pub = node.create_publisher(ValveCommand, "valve_command", STREAM_QOS)
    states: list[JointState] = []
    diags: list[tuple[float, object]] = []
    node.create_subscription(JointState, "actuator_state", states.append, STREAM_QOS)

    def on_diag(msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name == "kbcrane_hw_node: CAN":
                diags.append((time.monotonic(), s))

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    publishing = {"on": True, "u": [0.0, 0.5, 0.0]}

    def tick() -> None:
        if publishing["on"]:
            m = ValveCommand()
            m.u = list(publishing["u"])
            pub.publish(m)

    node.create_timer(0.002, tick)
    estop = node.create_client(Trigger, "estop")
    reset = node.create_client(Trigger, "reset_estop")
    yield {
        "tn": test_node,
        "watch": watch,
        "states": states,
        "diags": diags,
        "pub": publishing,
        "estop": estop,
        "reset": reset,
        "hw": hw,
        "emu": emu,
        "codec": codec,
    }
    watch.close()


def _wait_diag(g: dict, pred: Callable[[object], bool], timeout: float = 5.0) -> object:
    t0 = time.monotonic()
    found: list = []

    def check() -> bool:
        found[:] = [s for (t, s) in g["diags"] if t >= t0 and pred(s)]
        return bool(found)

    assert g["tn"].spin_until(check, timeout), (
        f"no matching diagnostics; last: {g['diags'][-1][1] if g['diags'] else None}\nhw log:\n{g['hw'].log_text()[-2000:]}"
    )
    return found[-1]


def _wait_run(g: dict, timeout: float = 5.0) -> None:
    """Wait for a clean stretch of 30 RUN frames (an emulator stall on a loaded 2-core machine
    is a real lost-frame fault that the node answers with a short neutral spell; timing is the
    bench's business, here only the behaviour counts)."""
    t0 = time.monotonic()

    def clean() -> bool:
        frames = g["watch"].since(t0)
        return len(frames) >= 30 and all(f.mode is CmdMode.RUN for f in frames[-30:])

    assert g["tn"].spin_until(clean, timeout), (
        f"no clean RUN stretch: {[f.mode.name for f in g['watch'].since(t0)][-40:]}"
    )


def _modes(g: dict, seconds: float) -> list[CmdMode]:
    t0 = time.monotonic()
    g["tn"].spin_for(seconds)
    return [f.mode for f in g["watch"].since(t0)]


def test_hw_node_with_emulator_processes(graph) -> None:
    try:
        _scenario(graph)
    except AssertionError as exc:
        raise AssertionError(
            f"{exc}\n--- hw node log:\n{graph['hw'].log_text()[-4000:]}\n--- emulator log:\n{graph['emu'].log_text()[-2000:]}"
        ) from exc


def _scenario(g: dict) -> None:
    tn = g["tn"]
    # 1. Running: commands reach the valves, actuator_state comes back in configured order.
    assert tn.spin_until(lambda: len(g["states"]) > 500, 20.0), g["hw"].log_text()[-3000:] + g["emu"].log_text()[-1000:]
    _wait_diag(g, lambda s: s.level == b"\x00", 5.0)  # heartbeat seen, no fault
    _wait_run(g)
    st = g["states"][-1]
    assert list(st.name) == ["slew", "main", "knuckle"]
    x0 = st.position[1]
    tn.spin_for(0.5)
    end = g["states"][-1]
    assert end.position[1] > x0 + 0.004  # 0.5 * 32 mm/s for 0.5 s = 8 mm
    # the speed over the samples' own stamps: this process's executor may lag the 1 kHz stream
    # on a loaded machine, so 0.5 s of waiting here is not 0.5 s of motion in the newest sample
    dt = (end.header.stamp.sec - st.header.stamp.sec) + (end.header.stamp.nanosec - st.header.stamp.nanosec) * 1e-9
    v = (end.position[1] - x0) / dt
    assert v == pytest.approx(0.016, rel=0.35)  # eq 8: 0.5 * v_max_out
    age = time.time() - (st.header.stamp.sec + st.header.stamp.nanosec * 1e-9)
    assert -0.01 < age < 2.0  # stamped at receive time on the system clock

    # 2. valve_command stops: neutral frames every cycle and ERROR; then recovery.
    g["pub"]["on"] = False
    tn.spin_for(0.1)
    modes = _modes(g, 0.5)
    assert modes.count(CmdMode.NEUTRAL) > 50 and CmdMode.RUN not in modes  # neutral every cycle (rate: bench)
    _wait_diag(g, lambda s: s.level == b"\x02" and "command_stale" in s.message)
    g["pub"]["on"] = True
    _wait_diag(g, lambda s: s.level != b"\x02")
    _wait_run(g)

    # 3. Corrupt sensor checksums, requested by an EMU_FAULT frame from this process.
    g["watch"].bus.send(g["codec"].encode_fault(FaultKind.BAD_CHECKSUM, 0.5))
    _wait_diag(g, lambda s: s.level == b"\x02" and "sensor_corrupt" in s.message)
    assert CmdMode.NEUTRAL in _modes(g, 0.1)
    _wait_diag(g, lambda s: s.level != b"\x02")
    _wait_run(g)

    # 4. estop: neutral at once and latched while commands keep coming; reset resumes.
    resp = tn.call(g["estop"], Trigger.Request())
    assert resp.success
    modes = _modes(g, 0.4)
    assert CmdMode.ESTOP in modes
    latched = modes[modes.index(CmdMode.ESTOP) :]
    assert len(latched) > 20 and set(latched) == {CmdMode.ESTOP}  # latched while commands keep coming
    _wait_diag(g, lambda s: s.level == b"\x02" and s.message.startswith("ESTOP"))
    assert tn.call(g["reset"], Trigger.Request()).success
    tn.spin_for(0.1)
    _wait_run(g)

    # 5. A second valve_command publisher: neutral and ERROR until only one is left.
    stray = tn.node.create_publisher(ValveCommand, "valve_command", STREAM_QOS)
    _wait_diag(g, lambda s: s.level == b"\x02" and "multiple_publishers" in s.message)
    assert CmdMode.RUN not in _modes(g, 0.2)
    tn.node.destroy_publisher(stray)
    _wait_diag(g, lambda s: s.level != b"\x02")
    _wait_run(g)

    # 6. Parameters are read at start: a change is refused by name (not accepted and ignored).
    res = tn.set_parameter("/kbcrane/kbcrane_hw_node", "command_timeout", 1.0)
    assert not res.successful and "'command_timeout' is read at start only" in res.reason, res.reason
    _wait_run(g)

    # 7. The node stops cleanly and leaves a neutral frame last.
    t0 = time.monotonic()
    assert g["hw"].stop() == 0
    tn.spin_for(0.2)
    last = g["watch"].since(t0)
    assert last and last[-1].mode in (CmdMode.NEUTRAL, CmdMode.ESTOP)
    assert os.environ.get("KBCRANE_NETNS") == "1"

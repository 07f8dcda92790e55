"""``kbcrane plot`` on a synthetic recording, and the MCAP schema text (no ROS node needed).

The recording is written with the recorder's own ``McapSink`` from messages serialized by
rclpy, so these tests cover what ``kbcrane record`` writes, and what plot reads back.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import types
import warnings
from pathlib import Path

import numpy as np
import pytest

from kbcrane_base.command import EXIT_OK, EXIT_USAGE

HERE = Path(__file__).resolve().parent
KBCRANE = str(Path(sys.executable).parent / "kbcrane")


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"_kb_{name}", HERE / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


SUMMARY_TEST = _load("test_cli_summary")
T0_NS = 1_700_000_000_000_000_000


def _stamp(msg, t: float) -> None:
    ns = T0_NS + round(t * 1e9)
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000


def write_synthetic(path: Path, ns: str = "/kbcrane", payload: bool = False) -> dict:
    """The hand-computable run of test_cli_summary as an MCAP recording (``payload``: with a
    payload_state channel, sway = (0.01 sin t, -0.02 sin t) rad every second sample)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from kbcrane_cli.recorder import McapSink
    from kbcrane_msgs.msg import ActuatorSetpoint, PathStatus, ValveCommand

    d = SUMMARY_TEST.synthetic()
    sink = McapSink(path, threaded=False)
    ch = {
        "state": sink.add_channel(f"{ns}/actuator_state", "sensor_msgs/msg/JointState"),
        "sp": sink.add_channel(f"{ns}/setpoint", "kbcrane_msgs/msg/ActuatorSetpoint"),
        "cmd": sink.add_channel(f"{ns}/valve_command", "kbcrane_msgs/msg/ValveCommand"),
        "status": sink.add_channel(f"{ns}/path_status", "kbcrane_msgs/msg/PathStatus"),
        "diag": sink.add_channel("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
    }
    if payload:
        ch["payload"] = sink.add_channel(f"{ns}/payload_state", "sensor_msgs/msg/JointState")
    for i, t in enumerate(d["t"]):
        log = T0_NS + round(t * 1e9) + 300_000  # received 0.3 ms after the stamp
        sp = ActuatorSetpoint(
            position=d["x_ref"][i].tolist(), velocity=[1.0, 0.0, 0.0], goal_id=1, moving=bool(d["moving"][i])
        )
        _stamp(sp, t)
        sink.put(ch["sp"], log, log, serialize_message(sp))
        js = JointState(name=["slew", "main", "knuckle"], position=d["x"][i].tolist())
        _stamp(js, t)
        sink.put(ch["state"], log, log, serialize_message(js))
        if payload and i % 2 == 0:
            ps = JointState(name=["sway_radial", "sway_tangential"], position=[0.01 * np.sin(t), -0.02 * np.sin(t)],
                            velocity=[0.01 * np.cos(t), -0.02 * np.cos(t)])
            _stamp(ps, t)
            sink.put(ch["payload"], log, log, serialize_message(ps))
        vc = ValveCommand(u=d["u"][i].tolist(), u_raw=d["u_raw"][i].tolist())
        _stamp(vc, t)
        sink.put(ch["cmd"], log, log, serialize_message(vc))
        if i % 10 == 0:
            st = PathStatus(state=PathStatus.MOVING, goal_id=1, planned=1.0, elapsed=float(t))
            _stamp(st, t)
            sink.put(ch["status"], log, log, serialize_message(st))
            da = DiagnosticArray(status=[DiagnosticStatus(name="x", level=b"\x01")])
            _stamp(da, t)
            sink.put(ch["diag"], log, log, serialize_message(da))
    stats = sink.close()
    assert stats.counts[f"{ns}/actuator_state"] == 101
    return d


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    write_synthetic(path)
    return path


def test_recording_follows_ros2_profile(recording: Path) -> None:
    from mcap.reader import make_reader

    with recording.open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert channel.message_encoding == "cdr"
            assert schema.encoding == "ros2msg"
            assert "offered_qos_profiles" in channel.metadata
        names = {summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert names == {
            "sensor_msgs/msg/JointState",
            "kbcrane_msgs/msg/ActuatorSetpoint",
            "kbcrane_msgs/msg/ValveCommand",
            "kbcrane_msgs/msg/PathStatus",
            "diagnostic_msgs/msg/DiagnosticArray",
        }


def test_load_run_arrays(recording: Path) -> None:
    from kbcrane_cli.recording import load_run

    run = load_run(recording)
    d = SUMMARY_TEST.synthetic()
    assert run.namespace == "/kbcrane" and run.names == ("slew", "main", "knuckle")
    assert run.t0_ns == T0_NS
    np.testing.assert_allclose(run.state_t, d["t"], atol=1e-9)
    np.testing.assert_allclose(run.sp_x, d["x_ref"])
    np.testing.assert_allclose(run.state_x, d["x"])
    np.testing.assert_allclose(run.cmd_u_raw, d["u_raw"])
    assert run.sp_moving.tolist() == d["moving"].tolist()
    assert np.isnan(run.state_v).all()  # no velocities sent
    assert len(run.status) == 11 and run.status[0][1] == 1


def test_plot_cli_writes_figures_and_hand_computed_summary(recording: Path, tmp_path: Path) -> None:
    out = tmp_path / "plots"
    proc = subprocess.run(
        [KBCRANE, "plot", str(recording), "--out", str(out), "--window", "all", "--no-tool-point"],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    for name in ("fig13_position_reference", "fig14_valve_input", "fig15_position_error", "fig17_velocity"):
        png = out / f"{name}.png"
        assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out / "summary.json").read_text())
    assert doc["duration"] == pytest.approx(1.0)
    for a in doc["actuators"]:
        for key, value in SUMMARY_TEST.HAND[a["name"]].items():
            assert a[key] == pytest.approx(value, abs=1e-9), (a["name"], key)
    assert (out / "summary.md").read_text().count("| slew |") == 1
    assert "| slew | 0.0100 rad | 0.0100 rad" in proc.stdout  # units from config/hmf2020k4.yaml
    assert f"wrote {out / 'summary.json'}" in proc.stdout


def test_plot_moving_window_and_pluggable_tool_point(
    recording: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from kbcrane_cli import main as cli

    calls = []

    def fk(x: np.ndarray) -> np.ndarray:  # (N, 3) actuator -> (N, 3) tool point
        calls.append(x.shape)
        return np.stack([np.cos(x[:, 0]), np.sin(x[:, 0]), x[:, 1] - x[:, 2]], axis=1)

    monkeypatch.setitem(sys.modules, "kb_fake_fk", types.SimpleNamespace(fk=fk))
    out = tmp_path / "p"
    code = cli.main(["plot", str(recording), "-o", str(out), "--settle", "0.1", "--tool-point", "kb_fake_fk:fk"])
    assert code == EXIT_OK
    assert (out / "tool_point_path.png").stat().st_size > 10_000
    assert calls and calls[0] == (101, 3)
    doc = json.loads((out / "summary.json").read_text())
    assert (doc["t_start"], doc["t_end"]) == pytest.approx((0.2, 0.8))
    assert cli.main(["plot", str(recording), "-o", str(out), "--tool-point", "nosuchmodule:f"]) == EXIT_USAGE


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all"])
def test_plot_bad_recording_is_usage_error(tmp_path: Path, content: bytes, capsys: pytest.CaptureFixture) -> None:
    from kbcrane_cli import main as cli

    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    assert cli.main(["plot", str(bad), "-o", str(tmp_path / "o")]) == EXIT_USAGE
    assert "not a readable MCAP file" in capsys.readouterr().err
    assert cli.main(["plot", str(tmp_path / "missing.mcap")]) == EXIT_USAGE


def test_schemas_decode_what_rclpy_serialized() -> None:
    """The complete definitions let mcap_ros2 decode rclpy's CDR exactly (what Foxglove does)."""
    from mcap_ros2._dynamic import generate_dynamic
    from rclpy.serialization import serialize_message

    from kbcrane_cli.msg_defs import SEPARATOR, complete_definition
    from kbcrane_msgs.msg import PathStatus

    text = complete_definition("kbcrane_msgs/msg/PathStatus")
    assert (
        text.count(SEPARATOR) == 2 and "MSG: std_msgs/msg/Header" in text and "MSG: builtin_interfaces/msg/Time" in text
    )
    msg = PathStatus(
        state=PathStatus.DONE, goal_id=7, segment=2, segment_count=3, elapsed=1.5, planned=1.25, message="fine"
    )
    msg.header.stamp.sec = 12
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        decoded = generate_dynamic("kbcrane_msgs/msg/PathStatus", text)["kbcrane_msgs/msg/PathStatus"](
            serialize_message(msg)
        )
    assert (decoded.state, decoded.goal_id, decoded.segment, decoded.segment_count) == (3, 7, 2, 3)
    assert (decoded.elapsed, decoded.planned, decoded.message, decoded.header.stamp.sec) == (1.5, 1.25, "fine", 12)


def test_payload_sway_recorded_and_plotted(tmp_path: Path) -> None:
    """payload_state (issue #18) when the recording has it: arrays and payload_sway.png; a
    recording without it has empty arrays and no sway figure (test_plot_cli_* above)."""
    from kbcrane_cli.plots import plot_sway
    from kbcrane_cli.recording import load_run

    path = tmp_path / "rope.mcap"
    d = write_synthetic(path, payload=True)
    run = load_run(path)
    t = d["t"][::2]
    np.testing.assert_allclose(run.payload_t, t, atol=1e-9)
    np.testing.assert_allclose(run.payload_x, np.c_[0.01 * np.sin(t), -0.02 * np.sin(t)], atol=1e-12)
    np.testing.assert_allclose(run.payload_v[:, 1], -0.02 * np.cos(t), atol=1e-12)
    out = plot_sway(run, tmp_path / "payload_sway.png")  # what plot_run adds when run.payload_t has samples
    assert out.stat().st_size > 1000
    plain = load_run(write_synthetic(tmp_path / "plain.mcap") and tmp_path / "plain.mcap")
    assert plain.payload_t.size == 0 and plain.payload_x.shape == (0, 2)

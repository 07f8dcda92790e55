"""The ``kbcrane`` command line and ``CraneClient`` against a real ROS 2 peer over DDS.

The peer (``cli_peer.py``, a separate process) provides move_waypoints / stop / estop /
reset_estop / path_status with canned logic and publishes the five recorded topics, so these
tests need neither the real nodes nor mocks. Every test here runs inside the private network
namespace (``scripts/test.sh`` / ``scripts/isolated.sh``); elsewhere they are skipped.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
VENV_BIN = Path(sys.executable).parent
KBCRANE = str(VENV_BIN / "kbcrane")
NS = f"/kbcli{os.getpid()}"  # a namespace of our own: other tests' nodes never answer us

_spec = importlib.util.spec_from_file_location("_kb_cli_peer_expected", HERE / "cli_peer.py")
PEER = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(PEER)


@pytest.fixture(scope="module")
def peer(ros_isolated: None, tmp_path_factory: pytest.TempPathFactory) -> Iterator[subprocess.Popen]:
    log = (tmp_path_factory.mktemp("peer") / "cli_peer.log").open("wb")
    proc = subprocess.Popen(
        [sys.executable, str(HERE / "cli_peer.py"), "--streams", "100", "--ros-args", "-r", f"__ns:={NS}"],
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    yield proc
    for sig in (signal.SIGINT, signal.SIGKILL):
        if proc.poll() is None:
            os.kill(proc.pid, sig)
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                continue
    log.close()


def kb(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run([KBCRANE, "--ns", NS, *args], check=False, capture_output=True, text=True, timeout=timeout)


def kb_parallel(*commands: list[str], timeout: float = 30.0) -> list[subprocess.CompletedProcess]:
    """Run independent invocations at once (each pays its own DDS discovery, ~1 s here)."""
    procs = [
        subprocess.Popen(
            c if c[0] == KBCRANE else [KBCRANE, "--ns", NS, *c],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for c in commands
    ]
    results = []
    for p in procs:
        out, err = p.communicate(timeout=timeout)
        results.append(subprocess.CompletedProcess(p.args, p.returncode, out, err))
    return results


def test_move_inline_waits_and_reports_done(peer: subprocess.Popen) -> None:
    proc = kb("move", "0.5,1.5,1.4", "-0.5,1.6,1.3", "--speed-scale", "0.5")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("accepted goal_id=") and " duration=1.200 waypoints=2" in lines[0]
    goal_id = lines[0].split("goal_id=")[1].split()[0]
    assert lines[-1].startswith(f"DONE goal_id={goal_id} ")
    assert "progress goal" in proc.stderr and "segment 2/2" in proc.stderr


def test_move_from_files_rejected_and_aborted(peer: subprocess.Popen, tmp_path: Path) -> None:
    (tmp_path / "w.csv").write_text("slew,main,knuckle\n0.1,1.5,1.4\n")
    (tmp_path / "w.yaml").write_text("speed_scale: 0.5\nwaypoints:\n  - [0.1, 1.5, 1.4]\n")
    (tmp_path / "bad.csv").write_text("0.1,1.5,1.4\n0.1,1.5\n")
    csv, yml, bad, rejected, aborted = kb_parallel(
        ["move", "--file", str(tmp_path / "w.csv"), "--no-wait"],
        ["move", "--file", str(tmp_path / "w.yaml"), "--no-wait"],
        ["move", "--file", str(tmp_path / "bad.csv")],
        ["move", "1,2"],
        ["move", "9.0,1.5,1.4", "0,1.5,1.4"],
    )
    assert csv.returncode == 0 and "duration=0.300 waypoints=1" in csv.stdout, csv.stderr
    assert yml.returncode == 0 and "duration=0.600" in yml.stdout, yml.stderr  # the file's speed_scale
    assert bad.returncode == 2 and "bad.csv row 2: 2 values, expected 3" in bad.stderr
    assert rejected.returncode == 1 and rejected.stdout.startswith("rejected goal_id=0: waypoint 0: 2 values")
    # Another goal may preempt the aborting one (they run at once): then PREEMPTED, also exit 1.
    assert aborted.returncode == 1, aborted.stdout + aborted.stderr
    last = aborted.stdout.splitlines()[-1]
    assert (last.startswith("ABORTED goal_id=") and last.endswith(": canned abort")) or last.startswith("PREEMPTED")


def test_usage_errors_exit_2(peer: subprocess.Popen) -> None:
    assert kb("move").returncode == 2
    assert kb("move", "1,x,3").returncode == 2
    assert kb("echo", "nonsense").returncode == 2
    assert subprocess.run([KBCRANE], check=False, capture_output=True, text=True).returncode == 2
    help_text = subprocess.run([KBCRANE, "--help"], check=False, capture_output=True, text=True).stdout
    assert "exit codes: 0 ok/done" in help_text and "130 interrupted" in help_text


def test_graph_not_reachable_exit_3(ros_isolated: None, tmp_path: Path) -> None:
    lonely = [KBCRANE, "--ns", "/nobody_here", "--timeout", "0.5"]
    stop, echo, record = kb_parallel(
        [*lonely, "stop"],
        [*lonely, "echo", "state"],
        [*lonely, "record", str(tmp_path / "empty.mcap"), "--duration", "0.5"],
    )
    assert stop.returncode == 3
    assert "service /nobody_here/stop not available within 0.5 s" in stop.stderr
    assert echo.returncode == 3 and "/nobody_here/actuator_state" in echo.stderr
    assert record.returncode == 3 and "nothing recorded" in record.stderr


def test_wait_timeout_exit_4_then_stop(peer: subprocess.Popen) -> None:
    proc = kb("move", "8.0,1.5,1.4", "--wait-timeout", "0.5")
    assert proc.returncode == 4, proc.stdout + proc.stderr
    assert "not over after 0.5 s" in proc.stderr and "keeps running" in proc.stderr
    stop = kb("stop")
    assert stop.returncode == 0 and stop.stdout.startswith("stop success=true: stopping goal")


def test_ctrl_c_while_waiting_sends_stop_and_exits_130(peer: subprocess.Popen) -> None:
    proc = subprocess.Popen(
        [KBCRANE, "--ns", NS, "move", "8.0,1.5,1.4"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    first = proc.stdout.readline()  # "accepted ...": the goal runs (30 s), we wait
    assert first.startswith("accepted goal_id="), first + proc.stderr.read()
    goal_id = first.split("goal_id=")[1].split()[0]
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 130, out + err
    assert f"interrupted: stopping goal {goal_id}" in err and "stop success=true" in err
    status = kb("status", "--diag-window", "0.3")
    assert status.returncode == 0
    assert f"path_status state=ABORTED goal_id={goal_id}" in status.stdout
    assert "stopped by request" in status.stdout
    assert "diagnostics " in status.stdout


def test_estop_and_reset(peer: subprocess.Popen) -> None:
    assert kb("estop").stdout.strip() == "estop success=true: estop engaged"
    assert kb("reset-estop").returncode == 0
    again = kb("reset-estop")
    assert again.returncode == 1 and again.stdout.strip() == "reset_estop success=false: not in estop"


def test_echo_rate_limited_count(peer: subprocess.Popen) -> None:
    started = time.monotonic()
    state, cmd = kb_parallel(["echo", "state", "--count", "3", "--rate", "5"], ["echo", "command", "--count", "1"])
    assert state.returncode == 0, state.stderr
    lines = state.stdout.splitlines()
    assert len(lines) == 3 and all(" slew=" in line and " knuckle=" in line for line in lines)
    assert time.monotonic() - started > 0.4  # 3 lines at 5 Hz take at least 0.4 s
    assert cmd.returncode == 0 and "u=[0.250, -0.500, 0.000]" in cmd.stdout
    assert "e=[0.0020, -0.0125, 0.0000]" in cmd.stdout, cmd.stdout


def test_record_until_sigterm_decodes_to_what_was_published(peer: subprocess.Popen, tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    proc = subprocess.Popen(
        [KBCRANE, "--ns", NS, "record", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    # Wait until every stream is heard (DDS discovery time varies), then record 1.5 s more.
    heard: set[str] = set()
    deadline = time.monotonic() + 20
    while len(heard & {"actuator_state", "setpoint", "valve_command"}) < 3 and time.monotonic() < deadline:
        line = proc.stderr.readline()
        if line.startswith("receiving "):
            heard.add(line.split()[1].rsplit("/", 1)[1])
        elif not line and proc.poll() is not None:
            break
    assert len(heard) >= 3, heard
    time.sleep(1.5)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 0, stdout + stderr
    assert stdout.startswith(f"recorded file={out}")
    assert kb("record", str(out), "--duration", "1").returncode == 2  # exists, no --force
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # mcap_ros2.reader's own notice
        from mcap_ros2.reader import read_ros2_messages

        messages = list(read_ros2_messages(str(out)))
    seen: dict[str, int] = {}
    for m in messages:
        topic, msg = m.channel.topic, m.ros_msg
        seen[topic] = seen.get(topic, 0) + 1
        if topic == f"{NS}/path_status":
            assert msg.state in range(6)
            continue
        if topic == "/diagnostics":
            e = PEER.expected("diagnostics", int(msg.status[0].message.split()[1]))
            s = msg.status[0]
            assert (s.name, s.level, s.message, s.hardware_id) == (e["name"], e["level"], e["message"], "peer")
            assert [(kv.key, kv.value) for kv in s.values] == e["values"]
            continue
        kind = {f"{NS}/actuator_state": "state", f"{NS}/setpoint": "setpoint", f"{NS}/valve_command": "command"}[topic]
        e = PEER.expected(kind, msg.header.stamp.sec - 1000)
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (e["stamp"]["sec"], e["stamp"]["nanosec"])
        for key, value in e.items():
            if key != "stamp":
                got = getattr(msg, key)
                assert (list(got) if isinstance(value, list) else got) == value, (topic, key)
        assert m.log_time_ns >= m.publish_time_ns > 0
    for topic in ("actuator_state", "setpoint", "valve_command"):
        assert seen.get(f"{NS}/{topic}", 0) > 50, seen  # 100 Hz for >= 1.5 s
    assert seen.get(f"{NS}/path_status", 0) >= 5 and seen.get("/diagnostics", 0) >= 3, seen
    from kbcrane_cli.recording import load_run

    run = load_run(out)  # a finished file (summary, index) that plot can read
    assert run.namespace == NS and run.names == ("slew", "main", "knuckle") and len(run.state_t) > 50


def test_crane_client_api(peer: subprocess.Popen) -> None:
    from kbcrane_cli.client import CraneClient, GraphUnavailable, WaitTimeout

    with CraneClient(NS, timeout=5.0) as crane:
        accepted, _message, goal_id, duration = crane.move([[0.1, 1.5, 1.4], [0.2, 1.5, 1.4]], speed_scale=1.0)
        assert accepted and goal_id > 0 and duration == pytest.approx(0.6)
        progress = []
        final = crane.wait_done(goal_id, timeout=10.0, on_progress=progress.append)
        assert final.done and final.state_name == "DONE" and final.goal_id == goal_id
        assert progress and all(p.goal_id == goal_id for p in progress)
        assert crane.latest_status().goal_id == goal_id
        bad = crane.move([[float("nan"), 1.5, 1.4]])
        assert not bad.accepted and "not finite" in bad.message
        long_goal = crane.move([[8.0, 1.5, 1.4]])
        with pytest.raises(WaitTimeout):
            crane.wait_done(long_goal.goal_id, timeout=0.3)
        newer = crane.move([[0.1, 1.5, 1.4]])
        preempted = crane.wait_done(long_goal.goal_id, timeout=5.0)
        assert preempted.preempted_by == newer.goal_id and not preempted.done
        assert crane.stop().success
        assert crane.estop() == (True, "estop engaged") and crane.reset_estop().success
    with (
        CraneClient("/nobody_here", timeout=0.3) as lonely,
        pytest.raises(GraphUnavailable, match="/nobody_here/move_waypoints"),
    ):
        lonely.move([[0.0, 1.5, 1.4]])

"""scripts/run_sim.sh: every node its own process, logs in the run folder, a clean stop on
SIGTERM, and when one node dies the rest are stopped and the script exits non-zero."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

from kbcrane_base.testing.processes import wait_until

REPO = Path(__file__).resolve().parents[1]

pytestmark = [pytest.mark.e2e]


def _start(tmp_path: Path, *args: str) -> tuple[subprocess.Popen, Path]:
    run_dir = tmp_path / "run"
    err = open(tmp_path / "supervisor.log", "wb")
    proc = subprocess.Popen([str(REPO / "scripts" / "run_sim.sh"), "--run-dir", str(run_dir), "--ns", "/rs", *args],
                            stdout=err, stderr=subprocess.STDOUT, start_new_session=True)
    return proc, run_dir


def _node_pids(tmp_path: Path) -> dict[str, int]:
    text = (tmp_path / "supervisor.log").read_text(errors="replace")
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"started (\w+)(?:: \S+)? \(pid (\d+)\)", text)}


def _all_three_started(tmp_path: Path) -> dict[str, int]:
    """Wait until the supervisor has started sim, control and path, let them run 3 s; their PIDs."""
    assert wait_until(lambda: len(_node_pids(tmp_path)) == 3, 30.0), (tmp_path / "supervisor.log").read_text()
    time.sleep(3.0)
    return _node_pids(tmp_path)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is dead for our purpose.
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


def _stop(proc: subprocess.Popen, tmp_path: Path) -> None:
    """Teardown that leaves nothing running, whatever the test did: SIGTERM to the supervisor
    (it stops its nodes), then SIGKILL to every node it logged and to itself, by PID. (A
    SIGKILL of the supervisor alone left its nodes running and starving later tests.)"""
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            pass
    for pid in _node_pids(tmp_path).values():
        if _alive(pid):
            os.kill(pid, signal.SIGKILL)
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(5)


def test_sigterm_stops_every_node_cleanly(ros_isolated, tmp_path):
    proc, run_dir = _start(tmp_path)
    try:
        pids = _all_three_started(tmp_path)
        assert proc.poll() is None and all(_alive(p) for p in pids.values())
        for name in ("sim", "control", "path"):
            assert (run_dir / "logs" / f"{name}.log").exists()
        os.kill(proc.pid, signal.SIGTERM)
        assert proc.wait(15) == 0
        assert not any(_alive(p) for p in pids.values())
    finally:
        _stop(proc, tmp_path)


def test_one_node_dying_stops_the_rest_and_exits_nonzero(ros_isolated, tmp_path):
    proc, _run_dir = _start(tmp_path)
    try:
        pids = _all_three_started(tmp_path)
        os.kill(pids["control"], signal.SIGKILL)
        assert proc.wait(15) == 1
        assert not any(_alive(p) for p in pids.values())
        assert "control" in (tmp_path / "supervisor.log").read_text()
    finally:
        _stop(proc, tmp_path)


def test_bad_params_file_is_named(ros_isolated, tmp_path):
    result = subprocess.run([str(REPO / "scripts" / "run_sim.sh"), "--params", str(tmp_path / "nope.yaml")],
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 2
    assert "nope.yaml" in result.stderr


def test_run_hw_with_the_emulator_streams_state_and_stops_cleanly(ros_isolated, tmp_path):
    """run_hw.sh --emulator: path + control + hw nodes and the CAN I/O emulator over udp_multicast."""
    run_dir = tmp_path / "hw"
    log = open(tmp_path / "supervisor.log", "wb")
    proc = subprocess.Popen([str(REPO / "scripts" / "run_hw.sh"), "--emulator", "--run-dir", str(run_dir), "--ns", "/rh"],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        # the emulator and the three nodes
        assert wait_until(lambda: len(_node_pids(tmp_path)) == 4, 30.0), (tmp_path / "supervisor.log").read_text()
        echo = subprocess.run([str(REPO / ".venv" / "bin" / "kbcrane"), "--ns", "/rh", "echo", "state", "--count", "2",
                               "--timeout", "30"], capture_output=True, text=True, timeout=60)
        assert echo.returncode == 0, echo.stdout + echo.stderr + (tmp_path / "supervisor.log").read_text()
        assert "slew" in echo.stdout or "position" in echo.stdout, echo.stdout
        assert proc.poll() is None
        pids = _node_pids(tmp_path)
        os.kill(proc.pid, signal.SIGTERM)
        assert proc.wait(15) == 0
        assert not any(_alive(p) for p in pids.values())
        assert (run_dir / "logs" / "emulator.log").exists() and (run_dir / "logs" / "hw.log").exists()
    finally:
        _stop(proc, tmp_path)

"""The packages build with colcon as on a stock Ubuntu 24.04 + ROS 2 Jazzy robot PC, and the
install runs alone: sources removed, from another folder, with only ``install/setup.bash``.

Only the environment (where ROS is) differs: the venv stands in for /opt/ros/jazzy, and that
goes in environment variables here, never in package.xml, CMakeLists.txt or setup.py. The venv
also has the packages installed editable (the project's own set-up); the install's come first
on the paths ``setup.bash`` sets, and the test checks that they are the ones used.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)
#: Every ROS package of the project (a folder of src/ with a package.xml).
PACKAGES = tuple(sorted(p.parent.name for p in (REPO / "src").glob("*/package.xml")))


def _ros_env(tmp_path: Path) -> dict[str, str]:
    """The environment ``source /opt/ros/jazzy/setup.bash`` gives on a robot PC (the venv here),
    with none of this checkout's variables."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("KBCRANE_", "AMENT_", "COLCON_", "PYTHONPATH"))}
    env.update(AMENT_PREFIX_PATH=str(VENV), PATH=f"{VENV / 'bin'}:/usr/bin:/bin",
               COLCON_HOME=str(tmp_path / "colcon_home"), PYTHONDONTWRITEBYTECODE="1")
    return env


def _in_install(install: Path, command: str, cwd: Path, env: dict[str, str], timeout: float = 60.0,
                ) -> subprocess.CompletedProcess:
    """``command`` in bash after ``source install/setup.bash``, nothing else of this checkout."""
    return subprocess.run(["bash", "-c", f"source {install}/setup.bash && {command}"], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout, check=False)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict[str, str]]:
    """colcon build of a copy of src/ into a merged install; then the copy and build/ are removed."""
    tmp = tmp_path_factory.mktemp("colcon")
    ws = tmp / "ws"
    shutil.copytree(REPO / "src", ws / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    env = {**_ros_env(tmp), "CMAKE_PREFIX_PATH": str(VENV)}
    result = subprocess.run(
        [str(VENV / "bin" / "colcon"), "build", "--base-paths", "src", "--merge-install",
         "--event-handlers", "console_direct-",
         "--cmake-args", f"-DPython3_EXECUTABLE={VENV / 'bin' / 'python3'}", "-DBUILD_TESTING=OFF"],
        cwd=ws, env=env, capture_output=True, text=True, timeout=600,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert f"{len(PACKAGES)} packages finished" in result.stdout + result.stderr
    shutil.rmtree(ws / "src")
    shutil.rmtree(ws / "build")
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    return ws / "install", elsewhere, _ros_env(tmp)


@pytest.mark.slow
def test_the_install_has_every_package(installed) -> None:
    install, elsewhere, env = installed
    # Where `ros2 run PKG EXE` looks for executables, and the generated Python interfaces.
    for pkg, exe in [("kbcrane_path", "kbcrane_path_node"), ("kbcrane_control", "kbcrane_control_node"),
                     ("kbcrane_sim", "kbcrane_sim_node"), ("kbcrane_hw", "kbcrane_hw_node"),
                     ("kbcrane_hw", "kbcrane_can_emulator")]:
        assert (install / "lib" / pkg / exe).exists(), f"{exe} not installed under lib/{pkg}"
    assert {"kbcrane_msgs", "kbcrane_bringup", "kbcrane_base", "kbcrane_path", "kbcrane_control", "kbcrane_sim",
            "kbcrane_hw", "kbcrane_cli"} <= set(PACKAGES)
    for pkg in PACKAGES:
        assert (install / "share" / "ament_index" / "resource_index" / "packages" / pkg).exists(), pkg
    assert (install / "bin" / "kbcrane").exists(), "the kbcrane command line is not in bin/ (on PATH)"
    for name in ("hmf2020k4.yaml", "kbcrane_io.dbc", "demo_path.yaml"):
        assert (install / "share" / "kbcrane_bringup" / "config" / name).is_file(), name
    assert list(install.glob("lib/python3*/site-packages/kbcrane_msgs/srv/_move_waypoints.py"))
    assert list(install.glob("lib/python3*/site-packages/kbcrane_base/fastdds_udp.xml")), "the DDS profile"
    # The modules and files come from the install, not from this checkout's editable venv.
    where = _in_install(install, "command -v kbcrane; python3 -c 'import kbcrane_base, kbcrane_cli, kbcrane_path;"
                        "from kbcrane_base.share import default_crane_file, default_dbc_file;"
                        "print(kbcrane_base.__file__, kbcrane_cli.__file__, kbcrane_path.__file__,"
                        " default_crane_file(), default_dbc_file())'", elsewhere, env)
    assert where.returncode == 0, where.stderr
    paths = where.stdout.split()
    assert len(paths) == 6 and all(p.startswith(str(install)) for p in paths), where.stdout


@pytest.mark.slow
def test_installed_plan_answers_without_params(installed) -> None:
    install, elsewhere, env = installed
    plan = _in_install(install, "kbcrane plan --from 0,1.5,1.4 0.2,1.52,1.38", elsewhere, env)
    assert plan.returncode == 0, plan.stdout + plan.stderr
    assert "segment 1:" in plan.stdout and "set by" in plan.stdout, plan.stdout


def _checkout_without_venv(tmp: Path) -> Path:
    """A checkout of this project with no .venv: its scripts only (the sources are not needed)."""
    checkout = tmp / "checkout"
    shutil.copytree(REPO / "scripts", checkout / "scripts")
    return checkout


def _start(install: Path, script: str, cwd: Path, env: dict[str, str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(["bash", "-c", f"source {install}/setup.bash && exec {script}"], cwd=cwd, env=env,
                            stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)  # the run script stops its nodes by their PIDs
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


@pytest.mark.e2e
@pytest.mark.slow
def test_installed_sim_graph_takes_a_goal_to_done(installed, ros_isolated, tmp_path) -> None:
    """``scripts/run_sim.sh`` in a checkout without .venv runs the installed nodes; a goal ends DONE."""
    install, elsewhere, env = installed
    checkout = _checkout_without_venv(tmp_path)
    log = tmp_path / "run_sim.log"
    graph = _start(install, f"{checkout}/scripts/run_sim.sh --ns /inst --run-dir {tmp_path / 'run'}", elsewhere, env,
                   log)
    try:
        move = None
        for _ in range(60):  # the graph is up when the path node streams setpoints
            echo = _in_install(install, "kbcrane --ns /inst echo setpoint --count 1 --timeout 1", elsewhere, env)
            if echo.returncode == 0:
                move = _in_install(install, "kbcrane --ns /inst move 0.05,1.52,1.39 --wait-timeout 60 -q",
                                   elsewhere, env, timeout=90)
                break
            assert graph.poll() is None, log.read_text()
            time.sleep(0.5)
        text = log.read_text()
        assert f"nodes from the install {install}" in text, text
        assert ".venv" not in text and "setting up" not in text, text
        assert move is not None, "the installed graph did not come up:\n" + text
        assert move.returncode == 0 and "DONE" in move.stdout, move.stdout + move.stderr
        for exe in ("kbcrane_sim_node", "kbcrane_control_node", "kbcrane_path_node"):
            assert f"{install}/lib/" in text and exe in text, text
    finally:
        _stop(graph)


@pytest.mark.e2e
@pytest.mark.slow
def test_installed_hw_node_reads_the_installed_dbc(installed, ros_isolated, tmp_path) -> None:
    """The installed hw node with the installed crane file and DBC, against the CAN emulator."""
    install, elsewhere, env = installed
    checkout = _checkout_without_venv(tmp_path)
    log = tmp_path / "run_hw.log"
    graph = _start(install, f"{checkout}/scripts/run_hw.sh --emulator --ns /insthw --run-dir {tmp_path / 'run'}",
                   elsewhere, env, log)
    try:
        echo = None
        for _ in range(60):
            echo = _in_install(install, "kbcrane --ns /insthw echo state --count 3 --rate 0 --timeout 1",
                               elsewhere, env)
            if echo.returncode == 0:
                break
            assert graph.poll() is None, log.read_text()
            time.sleep(0.5)
        assert echo is not None and echo.returncode == 0, log.read_text()
        assert echo.stdout.count("slew=") == 3, echo.stdout
        hw_log = (tmp_path / "run" / "logs" / "hw.log").read_text()
        assert "configuration error" not in hw_log and "FATAL" not in hw_log, hw_log
    finally:
        _stop(graph)

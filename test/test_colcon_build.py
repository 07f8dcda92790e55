"""The packages build with colcon as on a stock Ubuntu 24.04 + ROS 2 Jazzy robot PC.

Only the environment (where ROS is) differs: the venv stands in for /opt/ros/jazzy, and that
goes in environment variables here, never in package.xml, CMakeLists.txt or setup.py.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)


@pytest.mark.slow
def test_colcon_builds_all_five_packages(tmp_path):
    env = {**os.environ, "AMENT_PREFIX_PATH": str(VENV), "CMAKE_PREFIX_PATH": str(VENV),
           "PATH": f"{VENV / 'bin'}:{os.environ['PATH']}", "COLCON_HOME": str(tmp_path / "colcon_home")}
    result = subprocess.run(
        [str(VENV / "bin" / "colcon"), "build", "--base-paths", str(REPO / "src"),
         "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install"),
         "--merge-install", "--event-handlers", "console_direct-",
         "--cmake-args", f"-DPython3_EXECUTABLE={VENV / 'bin' / 'python3'}", "-DBUILD_TESTING=OFF"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "5 packages finished" in result.stdout + result.stderr
    install = tmp_path / "install"
    # Where `ros2 run PKG EXE` looks for executables, and the generated Python interfaces.
    for pkg, exe in [("kbcrane_path", "kbcrane_path_node"), ("kbcrane_control", "kbcrane_control_node"),
                     ("kbcrane_sim", "kbcrane_sim_node"), ("kbcrane_hw", "kbcrane_hw_node")]:
        assert (install / "lib" / pkg / exe).exists(), f"{exe} not installed under lib/{pkg}"
        assert (install / "share" / "ament_index" / "resource_index" / "packages" / pkg).exists()
    generated = list(install.glob("lib/python3*/site-packages/kbcrane_msgs/srv/_move_waypoints.py"))
    assert generated, "kbcrane_msgs Python interfaces were not generated"
    # The Fast DDS profile every node loads (kbcrane_base.UDP_PROFILE) is package data.
    profile = list(install.glob("lib/python3*/site-packages/kbcrane_path/fastdds_udp.xml"))
    assert profile, "kbcrane_path/fastdds_udp.xml was not installed"

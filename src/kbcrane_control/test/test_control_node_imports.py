"""The controller node runs on the robot without the sim or numba: importing it pulls in neither
(the tuning subpackage, which needs both, is a separate import)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytest.importorskip("rclpy")


def _modules_after(statement: str) -> list[str]:
    code = f"import json, sys\n{statement}\nprint(json.dumps(sorted(sys.modules)))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_control_node_imports_neither_numba_nor_the_sim() -> None:
    mods = _modules_after("import kbcrane_control.control_node")
    assert "kbcrane_control.control_node" in mods
    assert not [m for m in mods if m == "numba" or m.startswith("numba.")]
    assert not [m for m in mods if m == "kbcrane_sim" or m.startswith("kbcrane_sim.")]
    assert not [m for m in mods if m.startswith("kbcrane_control.tuning")]


def test_the_tuner_does_import_the_sim() -> None:
    """The check above can fail: the tuning subpackage is where the sim comes in."""
    mods = _modules_after("import kbcrane_control.tuning.tuner")
    assert "kbcrane_sim.batch" in mods

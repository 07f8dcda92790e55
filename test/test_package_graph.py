"""The packages' import graph: one direction, no cycle, the path generator on its own.

Every ``import`` of a kbcrane package in a package's modules counts, the ones inside functions
too (a lazy import is still a dependency). Tests are not scanned: a package's tests may use the
command line or the test support (``test_depend``).
"""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PYTHON_PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "setup.py").is_file())


def _imports(package: str) -> dict[str, set[str]]:
    """kbcrane packages imported by ``package``'s modules: imported package -> importing modules."""
    found: dict[str, set[str]] = {}
    for module in (SRC / package / package).rglob("*.py"):
        tree = ast.parse(module.read_text(), str(module))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for name in names:
                top = name.split(".")[0]
                if top.startswith("kbcrane_") and top != package:
                    found.setdefault(top, set()).add(str(module.relative_to(SRC)))
    return found


GRAPH = {p: _imports(p) for p in PYTHON_PACKAGES}


def test_there_are_the_rooms_of_the_layout() -> None:
    assert {"kbcrane_base", "kbcrane_bringup", "kbcrane_cli", "kbcrane_control", "kbcrane_hw", "kbcrane_path",
            "kbcrane_sim"} <= set(PYTHON_PACKAGES)


def test_no_import_cycle() -> None:
    def visit(p: str, stack: list[str]) -> None:
        assert p not in stack, "import cycle: " + " -> ".join([*stack, p])
        for q in GRAPH.get(p, {}):
            if q in GRAPH:
                visit(q, [*stack, p])

    for p in GRAPH:
        visit(p, [])


def test_the_path_package_is_the_path_generator_only() -> None:
    assert not set(GRAPH["kbcrane_path"]) & {"kbcrane_sim", "kbcrane_hw", "kbcrane_control", "kbcrane_cli"}, \
        GRAPH["kbcrane_path"]


def test_the_base_package_depends_on_no_other_role() -> None:
    assert set(GRAPH["kbcrane_base"]) <= {"kbcrane_msgs"}, GRAPH["kbcrane_base"]


def test_only_tests_use_the_test_support() -> None:
    """kbcrane_base.testing and kbcrane_cli.testing are for tests: no package module imports them."""
    for package in PYTHON_PACKAGES:
        for module in (SRC / package / package).rglob("*.py"):
            if module.parent.name == "testing" or module.name == "testing.py":
                continue
            text = module.read_text()
            assert "kbcrane_base.testing" not in text and "kbcrane_cli.testing" not in text, module


def test_colcon_can_order_the_packages() -> None:
    """Test dependencies count in colcon's order too: a test_depend cycle stops every build."""
    deps = {}
    for package in [*PYTHON_PACKAGES, "kbcrane_msgs"]:
        xml = ET.parse(SRC / package / "package.xml").getroot()
        deps[package] = {e.text for e in xml if e.text and e.text.startswith("kbcrane_")} - {package}

    def visit(p: str, stack: list[str]) -> None:
        assert p not in stack, "package.xml cycle: " + " -> ".join([*stack, p])
        for q in deps.get(p, ()):
            visit(q, [*stack, p])

    for p in deps:
        visit(p, [])


def test_package_xml_declares_every_imported_package() -> None:
    """colcon orders the build by package.xml: an import missing there breaks a robot-PC build."""
    for package, deps in GRAPH.items():
        xml = ET.parse(SRC / package / "package.xml").getroot()
        declared = {e.text for e in xml if e.tag in ("depend", "exec_depend", "build_depend")}
        missing = set(deps) - declared
        assert not missing, f"{package}/package.xml lacks exec_depend {sorted(missing)} (imported by {deps})"


def _modules_matching(pattern: str) -> set[str]:
    import re

    rx = re.compile(pattern, re.M)
    return {str(m.relative_to(SRC)) for p in PYTHON_PACKAGES for m in (SRC / p / p).rglob("*.py")
            if rx.search(m.read_text())}


def test_each_idea_is_implemented_once() -> None:
    """The copies the layout review found (loop-owned callback group, the take_message loop,
    the numba wrapper, the one-slot buffer, the CDR message decoders, the valve-command gate)
    each live in one module of the base package."""
    assert _modules_matching(r"^class \w+\(CallbackGroup\)") == {"kbcrane_base/kbcrane_base/polled.py"}
    assert _modules_matching(r"\.take_message\(") == {"kbcrane_base/kbcrane_base/polled.py"}
    assert _modules_matching(r"^\s*(from numba import|import numba)") == {"kbcrane_base/kbcrane_base/jit.py"}
    assert _modules_matching(r"^class \w*Slot\b") == {"kbcrane_base/kbcrane_base/slot.py"}
    assert _modules_matching(r"^def decode_(joint_state|actuator_setpoint|valve_command)\(") == {
        "kbcrane_base/kbcrane_base/cdr.py"}
    assert _modules_matching(r"^class CommandGate\b") == {"kbcrane_base/kbcrane_base/command_gate.py"}
    gate_users = _modules_matching(r"from kbcrane_base\.command_gate import")
    assert {"kbcrane_sim/kbcrane_sim/sim_node.py", "kbcrane_hw/kbcrane_hw/hw_core.py"} <= gate_users, gate_users

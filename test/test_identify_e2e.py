"""``kbcrane identify`` against real nodes (separate processes, real DDS): the refusals (a
controller running, no state, the hw node without --confirm-hardware-motion) and one axis
identified through the sim node and through the hw node + CAN emulator, each playing a
hidden-parameter crane (the full three-axis run is
bench/bench_identify.py)."""

from __future__ import annotations

import random
import time

import pytest

from kbcrane_base.params_file import load_node_params
from kbcrane_base.share import default_crane_file
from kbcrane_base.testing.processes import Graph, Proc, executable, kbcrane_cli
from kbcrane_commissioning.testing import hidden_crane, write_hidden_file
from kbcrane_hw.bus import ensure_multicast_route

pytestmark = [pytest.mark.e2e]


def _ns() -> str:
    return f"/identify{random.randint(0, 99999)}"


def test_refuses_without_actuator_state(ros_isolated, tmp_path) -> None:
    r = kbcrane_cli(_ns(), "--timeout", "1.5", "identify", "--out", str(tmp_path / "x.yaml"), timeout=60)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "no fresh actuator_state" in r.stdout
    assert not (tmp_path / "x.yaml").exists()


def test_refuses_while_a_controller_publishes_valve_command(ros_isolated, tmp_path) -> None:
    ns = _ns()
    g = Graph(tmp_path, ns=ns, nodes=("sim", "control"))
    try:
        time.sleep(3.0)
        r = kbcrane_cli(ns, "identify", "--out", str(tmp_path / "x.yaml"), timeout=60)
    finally:
        g.stop()
    assert r.returncode == 1, r.stdout + r.stderr
    assert "kbcrane_control_node publishes valve_command" in r.stdout
    assert not (tmp_path / "x.yaml").exists()


def test_refuses_the_hw_node_without_the_confirmation(ros_isolated, tmp_path) -> None:
    assert ensure_multicast_route(), "udp_multicast needs the private namespace (scripts/isolated.sh)"
    ns = _ns()
    channel = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
    port = random.randint(20000, 60000)
    emulator = Proc("emulator", [executable("kbcrane_can_emulator"), "--interface", "udp_multicast",
                                 "--channel", channel, "--plant", "sim", "--params", str(default_crane_file()),
                                 "--ros-args", "-p", f"udp_port:={port}"], tmp_path)
    g = Graph(tmp_path, ns=ns, nodes=("hw",),
              overrides={"hw": {"interface": "udp_multicast", "channel": channel, "udp_port": port}})
    try:
        time.sleep(3.0)
        r = kbcrane_cli(ns, "identify", "--out", str(tmp_path / "x.yaml"), timeout=60)
    finally:
        g.stop()
        emulator.stop()
    assert r.returncode == 2, r.stdout + r.stderr
    assert "--confirm-hardware-motion" in r.stdout
    assert not (tmp_path / "x.yaml").exists()


def test_identifies_one_axis_of_a_hidden_crane_through_the_can_emulator(ros_isolated, tmp_path) -> None:
    """The real-crane path: kbcrane identify -> hw node -> CAN (udp_multicast) -> the emulator,
    whose sim plant plays hidden draw 1 (its --override file, as run_hw.sh --emulator passes it).
    The one identification over the graph in the suite (about 100 s of motion); the seeded draws
    run on the ROS-free core (src/kbcrane_commissioning/test)."""
    assert ensure_multicast_route(), "udp_multicast needs the private namespace (scripts/isolated.sh)"
    ns = _ns()
    hidden = hidden_crane(1)
    hidden_file = write_hidden_file(1, tmp_path / "hidden.yaml")
    channel = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
    port = random.randint(20000, 60000)
    emulator = Proc("emulator", [executable("kbcrane_can_emulator"), "--interface", "udp_multicast",
                                 "--channel", channel, "--plant", "sim", "--params", str(default_crane_file()),
                                 "--override", str(hidden_file), "--ros-args", "-p", f"udp_port:={port}"], tmp_path)
    g = Graph(tmp_path, ns=ns, nodes=("hw",),
              overrides={"hw": {"interface": "udp_multicast", "channel": channel, "udp_port": port}})
    out = tmp_path / "identified.yaml"
    try:
        time.sleep(3.0)
        r = kbcrane_cli(ns, "identify", "--axes", "main", "--confirm-hardware-motion", "--out", str(out), timeout=400)
        logs = g.logs() + "\n----- emulator -----\n" + emulator.log_text()[-3000:]  # before stop closes them
    finally:
        g.stop()
        emulator.stop()
    assert r.returncode == 0, r.stdout + r.stderr + logs
    assert "kbcrane_hw_node" in r.stdout
    control = load_node_params("kbcrane_control_node", out)
    sim = load_node_params("kbcrane_sim_node", out)
    shared = load_node_params("kbcrane_path_node", out)
    for key, got in (("valve_deadband_out", control["deadband_out"]), ("valve_deadband_in", control["deadband_in"])):
        assert abs(got[1] - hidden[key][1]) < 0.02, (key, got[1], hidden[key][1])
    assert sim["valve_deadband_out"][1] == control["deadband_out"][1]
    assert shared["v_max_out"][1] == pytest.approx(hidden["v_max_out"][1], rel=0.05)
    assert shared["v_max_in"][1] == pytest.approx(hidden["v_max_in"][1], rel=0.05)
    assert (tmp_path / "identified_identify.md").exists() and (tmp_path / "identified_identify.png").exists()

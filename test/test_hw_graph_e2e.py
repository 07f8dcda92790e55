"""End-to-end through CAN: controller -> hw node -> CAN (udp_multicast) -> I/O emulator driving
the kbcrane_sim plant -> hw node -> controller, every part its own process, over real DDS and
a real python-can bus. Same tracking bounds as the sim graph (paper Section 5.2)."""

from __future__ import annotations

import random
import signal

import pytest

from kbcrane_base.share import default_crane_file
from kbcrane_base.testing.machine_load import MachineLoad
from kbcrane_base.testing.processes import Graph, Proc, executable
from kbcrane_cli.testing import (
    E2E_WAYPOINTS,
    assert_tracks_like_the_paper,
    e2e_client,
    move_to_done,
    wait_at_rest,
    wait_graph_ready,
)
from kbcrane_hw.bus import ensure_multicast_route

pytestmark = [pytest.mark.e2e]


@pytest.fixture
def hw_graph(ros_isolated, tmp_path):
    assert ensure_multicast_route(), "udp_multicast needs the private namespace (scripts/isolated.sh)"
    channel = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
    port = random.randint(20000, 60000)
    emulator = Proc("emulator", [executable("kbcrane_can_emulator"), "--interface", "udp_multicast",
                                 "--channel", channel, "--plant", "sim", "--params", str(default_crane_file()),
                                 "--ros-args", "-p", f"udp_port:={port}"], tmp_path)
    g = Graph(tmp_path, nodes=("hw", "control", "path"),
              overrides={"hw": {"interface": "udp_multicast", "channel": channel, "udp_port": port}})
    g.procs["emulator"] = emulator
    yield g
    g.stop()


# No xfail mark: a CAN path starved below 1 kHz after the other graph tests (seen on 2026-12-17
# and once on 2026-12-25, cause not shown; README, 'Limits and known gaps') must fail the suite
# so it can be looked at; the failure message says what the machine's CPU did meanwhile.
def test_move_through_can_and_the_emulator_tracks_like_the_sim(hw_graph, tmp_path):
    load = MachineLoad().start()
    try:
        rec = hw_graph.start_recorder(tmp_path / "hw.mcap")
        with e2e_client(hw_graph.ns) as client:
            wait_graph_ready(client, hw_graph, timeout=40.0)
            move_to_done(client, E2E_WAYPOINTS, logs=hw_graph.logs)
            wait_at_rest(client, E2E_WAYPOINTS[-1])  # the final check is of the crane at rest
        rec.signal(signal.SIGINT)
        rec.proc.wait(15)
        assert hw_graph.all_alive(), hw_graph.logs()
        assert_tracks_like_the_paper(tmp_path / "hw.mcap", E2E_WAYPOINTS)
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{load.report()}") from None
    print(load.report())

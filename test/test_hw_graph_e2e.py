"""End-to-end through CAN: controller -> hw node -> CAN (udp_multicast) -> I/O emulator driving
the kbcrane_sim plant -> hw node -> controller, every part its own process, over real DDS and
a real python-can bus. Same tracking bounds as the sim graph (paper Section 5.2)."""

from __future__ import annotations

import random
import signal

import numpy as np
import pytest
from graph_helpers import BIN, CONFIG, E2E_WAYPOINTS, Graph, Proc
from test_graph_e2e import CLOSED_VALVE_BAND, SENSOR_ALLOWANCE, _client, _wait_graph_ready

from kbcrane_hw.bus import ensure_multicast_route
from kbcrane_path.recording import load_run
from kbcrane_path.summary import summarize

pytestmark = [pytest.mark.e2e]


@pytest.fixture
def hw_graph(ros_isolated, tmp_path):
    assert ensure_multicast_route(), "udp_multicast needs the private namespace (scripts/isolated.sh)"
    channel = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
    port = random.randint(20000, 60000)
    emulator = Proc("emulator", [str(BIN / "kbcrane_can_emulator"), "--interface", "udp_multicast",
                                 "--channel", channel, "--plant", "sim", "--params", str(CONFIG),
                                 "--ros-args", "-p", f"udp_port:={port}"], tmp_path)
    g = Graph(tmp_path, nodes=("hw", "control", "path"),
              overrides={"hw": {"interface": "udp_multicast", "channel": channel, "udp_port": port}})
    g.procs["emulator"] = emulator
    yield g
    g.stop()


def test_move_through_can_and_the_emulator_tracks_like_the_sim(hw_graph, tmp_path):
    rec = hw_graph.start_recorder(tmp_path / "hw.mcap")
    with _client(hw_graph.ns) as client:
        _wait_graph_ready(client, hw_graph, timeout=40.0)
        res = client.move(E2E_WAYPOINTS)
        assert res.accepted, res.message
        final = client.wait_done(res.goal_id, timeout=res.duration + 30.0)
        assert final.state_name == "DONE", final.describe() + "\n" + hw_graph.logs()
        client.spin_for(1.5)
    rec.signal(signal.SIGINT)
    rec.proc.wait(15)
    assert hw_graph.all_alive(), hw_graph.logs()
    run = load_run(tmp_path / "hw.mcap")
    moving = run.sp_t[run.sp_moving.astype(bool)]
    summary = summarize(run.names, run.sp_t, run.sp_x, run.state_t, run.state_x, run.cmd_t, run.cmd_u, run.cmd_u_raw,
                        window=(float(moving[0]), float(moving[-1]) + 1.0))
    print(summary.to_markdown())
    a = {s.name: s for s in summary.actuators}
    assert a["slew"].max_abs_e < 0.04, a["slew"]
    assert a["main"].max_abs_e < 0.01, a["main"]
    assert a["knuckle"].max_abs_e < 0.01, a["knuckle"]
    for s in summary.actuators:
        assert s.max_abs_u_raw <= 0.85, s
    rest = run.state_t > run.state_t[-1] - 0.5
    final_error = np.abs(np.mean(run.state_x[rest], axis=0) - np.array(E2E_WAYPOINTS[-1]))
    print("final |e|:", final_error)
    assert np.all(final_error < CLOSED_VALVE_BAND + SENSOR_ALLOWANCE), final_error

"""``kbcrane view`` against real nodes, as its own process (a background observer, decimated): a Foxglove
WebSocket client sees the channels and the sim's positions; the page in Debian's headless chromium
follows a moving crane and its Stop button stops the goal (path_status STOPPING, then DONE or
ABORTED). The page's screenshot is kept as a test artifact (``runs/test-artifacts/``)."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

try:
    from kbcrane_base.testing.processes import Graph, NodeProcess
except ImportError:  # the layout before kbcrane_testing moved into kbcrane_base
    from kbcrane_testing.processes import Graph, NodeProcess

from kbcrane_base.cdr import decode_joint_state
from kbcrane_view.server import PAGE_TOPIC, SCENE_TOPIC
from kbcrane_view.testing import browser_available, free_port, headless_chromium, view_cmd, wait_listening
from kbcrane_view.ws_client import FoxgloveClient, decode_protobuf

ARTIFACTS = Path(os.environ.get("KBCRANE_TEST_ARTIFACTS", Path(__file__).resolve().parents[3] / "runs" / "test-artifacts"))


def _start_view(tmp_path: Path, ns: str, *extra: str) -> tuple[NodeProcess, int, int]:
    port, http_port = free_port(), free_port()
    proc = NodeProcess("view", view_cmd(ns, port, http_port, *extra), tmp_path)
    # the HTTP port opens after the WebSocket one (a bare TCP probe of the latter logs a failed handshake)
    assert wait_listening(http_port, 40.0), proc.log_text()
    return proc, port, http_port


def test_foxglove_client_sees_the_channels_and_the_sims_positions(launch, test_node, tmp_path):
    from sensor_msgs.msg import JointState

    from kbcrane_base.qos import LISTEN_QOS

    ns = "/view_ws"
    # a payload on a 3 m rope: the view hangs it where payload_state says
    launch("kbcrane_sim_node", ns=ns, overrides={"rope_length": 3.0, "payload_mass": 200.0})
    view, port, _ = _start_view(tmp_path, ns, "--rope-length", "3")
    try:
        states: list[np.ndarray] = []
        node = test_node  # a RosTestNode in the test's namespace? subscribe by absolute name
        node.node.create_subscription(JointState, f"{ns}/actuator_state",
                                      lambda m: states.append(np.array(m.position)), LISTEN_QOS)
        assert node.spin_until(lambda: len(states) > 50, 30.0), "no actuator_state from the sim"
        topics = [SCENE_TOPIC, PAGE_TOPIC, f"{ns}/actuator_state", f"{ns}/setpoint", f"{ns}/valve_command",
                  f"{ns}/path_status", f"{ns}/payload_state", "/diagnostics", "/tf"]
        with FoxgloveClient(f"ws://127.0.0.1:{port}") as client:
            assert client.wait_channels(topics, 10.0), client.topics()
            client.subscribe([SCENE_TOPIC, PAGE_TOPIC, f"{ns}/actuator_state", f"{ns}/payload_state"])
            # DDS discovery first: a new participant matches on the next announcement of the one it
            # joins (bench/results.md, 'Discovery'), so the 2 s counted start at the first position
            t0 = time.monotonic()
            first = None
            while first is None and time.monotonic() - t0 < 30.0:
                page = client.next_message(PAGE_TOPIC, 1.0)
                if page is not None and page.json()["position"] is not None:
                    first = time.monotonic() - t0
            assert first is not None, "no page frame with a position within 30 s of subscribing"
            print(f"first page with a position {first:.2f} s after subscribing")
            got = list(client.messages(2.0))
        node.spin_for(0.2)
        pages = [m.json() for m in got if m.topic == PAGE_TOPIC and m.json()["position"] is not None]
        # about 30 Hz, so about 60; the view runs as a background observer and on a 2-core machine loaded by other
        # work it gets few cycles (17 frames in 2 s seen at load 6): that is its design
        assert len(pages) >= 10, f"{len(pages)} page frames in 2 s (about 60 expected)"
        assert len(pages) <= 75  # decimated: about 30 Hz, never the 1 kHz of the stream
        rest = np.mean(states[-200:], axis=0)
        for page in pages[-5:]:
            np.testing.assert_allclose(page["position"], rest, atol=2e-3)  # the sim at rest, sensor noise
        state_msgs = [decode_joint_state(m.payload) for m in got if m.topic == f"{ns}/actuator_state"]
        assert state_msgs and state_msgs[-1][1] == ["slew", "main", "knuckle"]
        np.testing.assert_allclose(state_msgs[-1][2], rest, atol=2e-3)
        scene = next(m for m in reversed(got) if m.topic == SCENE_TOPIC)
        entities = {e.id: e for e in decode_protobuf(scene.channel, scene.payload).entities}
        tool = entities["tool"].spheres[0].pose.position
        assert tool.z > 1.0
        sway = [decode_joint_state(m.payload) for m in got if m.topic == f"{ns}/payload_state"]
        assert sway and sway[-1][1] == ["sway_radial", "sway_tangential"]
        payload = entities["crane"].cubes[-1].pose.position  # the payload's box, its centre 0.2 m below the hook
        hook = np.array([payload.x, payload.y, payload.z + 0.2])
        assert np.linalg.norm(hook - [tool.x, tool.y, tool.z]) == pytest.approx(3.0, abs=1e-6)
        assert pages[-1]["sway"] == pytest.approx(list(sway[-1][2]), abs=2e-3)
    finally:
        view.stop()
    assert view.proc.returncode == 0, view.log_text()


def _session_and_policy(pid: int) -> tuple[int, set[int]]:
    with open(f"/proc/{pid}/stat") as f:
        session = int(f.read().rsplit(")", 1)[1].split()[3])
    policies = set()
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            policies.add(os.sched_getscheduler(int(tid)))
        except ProcessLookupError:
            pass
    return session, policies


@pytest.mark.skipif(not os.path.exists("/proc/self/autogroup"), reason="kernel without autogroups")
def test_view_from_a_shared_session_reruns_itself_as_a_background_observer(ros_isolated, tmp_path):
    """``kbcrane view`` started in a session it shares (a terminal's, a script's): it runs again
    as a child in a session of its own, with that session's autogroup at nice 19 and every
    thread SCHED_IDLE (kbcrane_base.background); Ctrl-C of the command reaches the child and
    both end cleanly, the child's exit code passed on."""
    import signal
    import subprocess

    port, http_port = free_port(), free_port()
    with open(tmp_path / "view.log", "w") as log:
        parent = subprocess.Popen(view_cmd("/view_session", port, http_port), stdout=log, stderr=subprocess.STDOUT)
    try:
        assert wait_listening(http_port, 40.0), (tmp_path / "view.log").read_text()
        with open(f"/proc/{parent.pid}/task/{parent.pid}/children") as f:
            children = [int(c) for c in f.read().split()]
        assert len(children) == 1, children
        child = children[0]
        session, policies = _session_and_policy(child)
        assert session == child  # it leads a session of its own
        assert policies == {os.SCHED_IDLE}
        with open(f"/proc/{child}/autogroup") as f:
            assert f.read().strip().endswith("nice 19")
        assert _session_and_policy(parent.pid)[0] == os.getsid(0)  # the parent stayed where it was started
        parent.send_signal(signal.SIGINT)
        assert parent.wait(20.0) == 0, (tmp_path / "view.log").read_text()
        assert not os.path.exists(f"/proc/{child}")  # the parent waited for it before it ended
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()


@pytest.mark.e2e
def test_page_in_a_browser_follows_the_crane_and_stop_stops_the_goal(ros_isolated, tmp_path):
    from selenium.webdriver.common.by import By

    from kbcrane_cli.client import CraneClient

    missing = browser_available()
    if missing:
        pytest.fail(missing)
    ns = "/view_e2e"
    graph = Graph(tmp_path, ns=ns, nodes=("sim", "control", "path"))
    view = driver = None
    try:
        view, _, http_port = _start_view(tmp_path, ns, "--allow-commands")
        driver = headless_chromium(tmp_path / "chromium-profile")
        driver.get(f"http://127.0.0.1:{http_port}/")

        def text(element_id: str) -> str:
            return driver.find_element(By.ID, element_id).text

        def page_slew() -> float | None:
            try:
                return float(text("pos-slew"))
            except ValueError:
                return None

        with CraneClient(ns, timeout=20.0, node_name="view_e2e_client") as crane:
            # the nodes first compile their numba kernels when a source changed since set-up
            assert crane.latest_status(120.0) is not None, "no path_status:\n" + graph.logs()
            end = time.monotonic() + 120.0
            # position (the sim's actuator_state) and status (the path node's path_status, taken
            # every few frames) come from different publishers, each matched when discovery gets
            # to it: the page shows '-' for the status until the path node's first one arrives
            t_wait = time.monotonic()
            position_after = None
            while ((page_slew() is None or text("status") == "-") and time.monotonic() < end
                   and graph.all_alive()):
                if position_after is None and page_slew() is not None:
                    position_after = time.monotonic() - t_wait
                crane.spin_for(0.2)
            # printed for a failure's report: which of the two came late
            print(f"page: position after {position_after} s, status after {time.monotonic() - t_wait:.2f} s")
            assert page_slew() is not None, "the page shows no position:\n" + graph.logs() + view.log_text()
            assert text("status") == "IDLE", text("status") + "\n" + view.log_text()
            crane.spin_for(1.0)  # the controller locks onto the hold setpoint
            start = page_slew()
            res = crane.move([[0.8, 1.55, 1.35]])
            assert res.accepted, res.message
            # the numbers follow the moving crane
            seen: list[float] = []
            end = time.monotonic() + 20.0
            while time.monotonic() < end:
                crane.spin_for(0.1)
                v = page_slew()
                if v is not None and (not seen or v != seen[-1]):
                    seen.append(v)
                if v is not None and v > start + 0.1 and text("status") == "MOVING":
                    break
            assert seen and seen[-1] > start + 0.1, (
                f"page slew {seen[-5:]} did not follow the goal; page status {text('status')!r}, "
                f"last path_status {crane.latest_status(0.0)}\n{graph.logs()}"
            )
            assert len(seen) >= 5  # it moved in steps, frame by frame
            assert np.all(np.diff(seen) > -0.01), seen  # slewing one way
            for n in ("main", "knuckle"):
                assert 1.2 < float(text(f"pos-{n}")) < 1.7
            ARTIFACTS.mkdir(parents=True, exist_ok=True)
            driver.save_screenshot(str(tmp_path / "kbcrane_view_moving.png"))
            shutil.copy(tmp_path / "kbcrane_view_moving.png", ARTIFACTS / "kbcrane_view_moving.png")
            # Stop: the controlled stop, then the goal is over
            states: list[str] = []
            driver.find_element(By.ID, "btn-stop").click()
            final = crane.wait_done(res.goal_id, timeout=20.0, on_progress=lambda s: states.append(s.state_name))
            page_states = set()
            end = time.monotonic() + 5.0
            while time.monotonic() < end and text("status") not in ("DONE", "ABORTED"):
                page_states.add(text("status"))
                crane.spin_for(0.1)
            page_states.add(text("status"))
        assert "STOPPING" in states, states
        assert final.state_name in ("DONE", "ABORTED"), final.describe()
        assert states.index("STOPPING") < len(states) - 1 or final.state_name != "STOPPING"
        assert text("status") == final.state_name, (text("status"), page_states)
        assert "stop: ok" in text("command-reply"), text("command-reply")
        driver.save_screenshot(str(tmp_path / "kbcrane_view_page.png"))
        shutil.copy(tmp_path / "kbcrane_view_page.png", ARTIFACTS / "kbcrane_view_page.png")
        assert graph.all_alive(), graph.logs()
    finally:
        if driver is not None:
            driver.quit()
        if view is not None:
            view.stop()
        graph.stop()

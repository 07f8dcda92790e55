"""The Foxglove WebSocket server and the page's HTTP server, with a real WebSocket client and no
graph: channels advertised, scene messages decode (protobuf, with the advertised schema, as the
Foxglove app does), positions match the model's, the page and its commands."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request

import pytest

from kbcrane_base.cdr import decode_joint_state
from kbcrane_view.model import StatusInfo, ViewModel
from kbcrane_view.server import PAGE_TOPIC, SCENE_TOPIC, TF_TOPIC, ViewServer
from kbcrane_view.ws_client import FoxgloveClient, decode_protobuf

TOPICS = {
    "/kbcrane/actuator_state": "sensor_msgs/msg/JointState",
    "/kbcrane/setpoint": "kbcrane_msgs/msg/ActuatorSetpoint",
    "/kbcrane/valve_command": "kbcrane_msgs/msg/ValveCommand",
    "/kbcrane/path_status": "kbcrane_msgs/msg/PathStatus",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


def _state_cdr(x) -> bytes:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    return serialize_message(JointState(name=["slew", "main", "knuckle"], position=list(x)))


@pytest.fixture
def served(geom):
    calls: list[str] = []
    model = ViewModel(geom, allow_commands=True)
    server = ViewServer(model, TOPICS, port=0, http_port=0, commands=lambda name: (calls.append(name) or True, f"{name} done"))
    yield model, server, calls
    server.close()


def _frames(model, server, positions):
    for x in positions:
        model.update_state(x)
        server.publish(time.time_ns(), {"/kbcrane/actuator_state": _state_cdr(x)})
        time.sleep(0.02)


def test_channels_advertised_scene_decodes_and_positions_match(served):
    model, server, _ = served
    with FoxgloveClient(f"ws://127.0.0.1:{server.port}") as client:
        assert client.subprotocol in ("foxglove.sdk.v1", "foxglove.websocket.v1")
        assert client.wait_channels([SCENE_TOPIC, TF_TOPIC, PAGE_TOPIC, *TOPICS])
        by_topic = {ch["topic"]: ch for ch in client.channels.values()}
        assert by_topic[SCENE_TOPIC]["schemaName"] == "foxglove.SceneUpdate"
        assert by_topic[TF_TOPIC]["schemaName"] == "foxglove.FrameTransform"
        assert by_topic[PAGE_TOPIC]["encoding"] == "json"
        for topic, type_name in TOPICS.items():  # as foxglove_bridge advertises a ROS topic
            ch = by_topic[topic]
            assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == ("cdr", "ros2msg", type_name)
        assert "\nstd_msgs/Header header\n" in by_topic["/kbcrane/valve_command"]["schema"]
        assert "\nMSG: std_msgs/msg/Header\n" in by_topic["/kbcrane/valve_command"]["schema"]
        client.subscribe([SCENE_TOPIC, PAGE_TOPIC, "/kbcrane/actuator_state", TF_TOPIC])
        time.sleep(0.3)  # the subscription reaches the server
        xs = [(0.1 * k, 1.45 + 0.01 * k, 1.40) for k in range(6)]
        server.paths_every = 1  # the trail with every frame (default: every 15th)
        _frames(model, server, xs)
        server.paths_every = 15
        _frames(model, server, [xs[-1]] * 2)
        got = list(client.messages(1.0))
    last = {m.topic: m for m in got}
    assert set(last) == {SCENE_TOPIC, PAGE_TOPIC, TF_TOPIC, "/kbcrane/actuator_state"}
    scene = decode_protobuf(last[SCENE_TOPIC].channel, last[SCENE_TOPIC].payload)
    entities = {e.id: e for e in scene.entities}
    assert all(e.frame_id == "base" for e in entities.values())
    tool = entities["tool"].spheres[0].pose.position
    assert (tool.x, tool.y, tool.z) == pytest.approx(tuple(model.pose.tool), abs=1e-9)
    assert len(entities["crane"].cylinders) == 6  # mast, arm, two booms, two cylinders
    assert set(entities) == {"crane", "tool"}  # between path frames: the trail and plan stay as sent
    with_paths = [decode_protobuf(m.channel, m.payload) for m in got if m.topic == SCENE_TOPIC]
    trails = [e for u in with_paths for e in u.entities if e.id == "trail"]
    assert len(trails[len(xs) - 1].lines[0].points) == len(xs)
    page = last[PAGE_TOPIC].json()
    assert "trail" not in page
    assert [m.json() for m in got if m.topic == PAGE_TOPIC][len(xs) - 1]["trail"]["top"][-1] == pytest.approx(
        list(model.pose.tool[:2]), abs=1e-4)
    assert page["position"] == pytest.approx(list(xs[-1]))
    _stamp, names, position, _velocity = decode_joint_state(last["/kbcrane/actuator_state"].payload)
    assert (names, position) == (["slew", "main", "knuckle"], pytest.approx(list(xs[-1])))
    tf = decode_protobuf(last[TF_TOPIC].channel, last[TF_TOPIC].payload)
    assert (tf.parent_frame_id, tf.child_frame_id) == ("world", "base")


def test_unwatched_channels_cost_nothing(served):
    model, server, _ = served
    model.update_state((0.0, 1.5, 1.4))
    frames = model.frames
    server.publish(time.time_ns(), {})
    assert model.frames == frames  # no client: the page's state was not even built
    assert not server.watched_any()


def test_page_assets_config_and_commands(served):
    model, server, calls = served
    base = f"http://127.0.0.1:{server.http_port}"
    html = urllib.request.urlopen(base + "/").read().decode()
    for element in ('id="pos-slew"', 'id="pos-main"', 'id="pos-knuckle"', 'id="status"', 'src="view.js"'):
        assert element in html
    assert "http" not in html.replace("http-equiv", "")  # nothing from the internet
    js = urllib.request.urlopen(base + "/view.js").read().decode()
    assert "foxglove.sdk.v1" in js and "//cdn" not in js
    layout = json.loads(urllib.request.urlopen(base + "/layout.json").read())
    assert "3D!kbcrane" in layout["configById"]
    config = json.loads(urllib.request.urlopen(base + "/config.json").read())
    assert config == {"ws_port": server.port, "commands": True, "page_topic": PAGE_TOPIC}
    req = urllib.request.Request(base + "/api/stop", method="POST", data=b"")
    assert json.loads(urllib.request.urlopen(req).read()) == {"success": True, "message": "stop done"}
    assert calls == ["stop"]
    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(urllib.request.Request(base + "/api/reboot", method="POST", data=b""))
    assert err.value.code == 404
    with FoxgloveClient(f"ws://127.0.0.1:{server.port}") as client:
        reply = client.call_service("estop")
    assert json.loads(reply) == {"success": True, "message": "estop done"}
    assert calls == ["stop", "estop"]


def test_without_allow_commands_there_are_no_buttons_no_api_and_no_services(geom):
    model = ViewModel(geom)
    model.update_status(StatusInfo(state=1, goal_id=1))
    server = ViewServer(model, {}, port=0, http_port=0, commands=None)
    try:
        base = f"http://127.0.0.1:{server.http_port}"
        assert json.loads(urllib.request.urlopen(base + "/config.json").read())["commands"] is False
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(urllib.request.Request(base + "/api/stop", method="POST", data=b""))
        assert err.value.code == 403
        with FoxgloveClient(f"ws://127.0.0.1:{server.port}", timeout=0.5) as client:
            assert client.call_service("stop", timeout=1.0) is None
        assert model.page_state()["commands"] is False
    finally:
        server.close()


def test_defaults_bind_this_machine_only_and_commands_are_off():
    import argparse

    from kbcrane_view.command import VIEW

    parser = argparse.ArgumentParser()
    VIEW.add_arguments(parser)
    args = parser.parse_args([])
    assert (args.bind, args.port, args.http_port, args.allow_commands, args.rate) == ("127.0.0.1", 8765, 8080, False, 30.0)
    assert VIEW.uses_graph


def test_the_servers_listen_on_loopback(served):
    _model, server, _ = served
    assert server.http.server_address[0] == "127.0.0.1"
    import socket

    with socket.create_connection(("127.0.0.1", server.port), timeout=2):
        pass  # the WebSocket port answers on loopback

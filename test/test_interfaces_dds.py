"""Each kbcrane_msgs interface round-trips between two separate processes over real DDS."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from rclpy.action import ActionClient

from kbcrane_base.qos import STREAM_QOS
from kbcrane_msgs.action import FollowWaypoints
from kbcrane_msgs.msg import ActuatorSetpoint, Waypoint
from kbcrane_msgs.srv import MoveWaypoints

PEER = str(Path(__file__).parent / "peers" / "interface_peer.py")


def test_move_waypoints_service_carries_1000_waypoints(launch, test_node):
    launch(sys.executable, args=[PEER, "service"], ros=False, name="peer_service")
    client = test_node.node.create_client(MoveWaypoints, "move_waypoints")
    req = MoveWaypoints.Request()
    req.waypoints = [Waypoint(position=[0.001 * i, 1.5, 1.4 + 1e-4 * i]) for i in range(1000)]
    res = test_node.call(client, req, timeout=20.0)
    assert res.accepted
    assert res.goal_id == 1000
    expected = sum(0.001 * i + 1.5 + 1.4 + 1e-4 * i for i in range(1000))
    assert abs(res.duration - expected) < 1e-9
    assert res.message == "1000 waypoints of 3"


def test_setpoint_stream_at_1khz_arrives(launch, test_node):
    count = 2000
    received: list[int] = []
    test_node.node.create_subscription(ActuatorSetpoint, "setpoint", lambda m: received.append(m.segment), STREAM_QOS)
    peer = launch(sys.executable, args=[PEER, "stream", str(count)], ros=False, name="peer_stream")
    start = time.monotonic()
    test_node.spin_until(lambda: received and received[-1] == count - 1, timeout=20.0)
    elapsed = time.monotonic() - start
    assert peer.alive, peer.log_text()
    assert received, "no setpoint arrived from the other process"
    # Samples come in order (no reordering, no duplicates); keep-last-1 may drop some under load.
    assert all(b > a for a, b in zip(received, received[1:]))
    fraction = len(set(received)) / count
    print(f"1 kHz stream: {len(received)} of {count} arrived ({fraction:.1%}) in {elapsed:.2f} s")
    assert received[-1] == count - 1, "the last sample of the stream never arrived"
    assert fraction > 0.5, f"only {fraction:.1%} of a 1 kHz stream arrived"


def test_action_feedback_and_cancel(launch, test_node):
    launch(sys.executable, args=[PEER, "action"], ros=False, name="peer_action")
    client = ActionClient(test_node.node, FollowWaypoints, "follow_waypoints")
    assert client.wait_for_server(timeout_sec=20.0), "action server not found"
    feedback: list[FollowWaypoints.Feedback] = []
    goal = FollowWaypoints.Goal(waypoints=[Waypoint(position=[0.0, 1.5, 1.4])] * 500)
    send = client.send_goal_async(goal, feedback_callback=lambda fb: feedback.append(fb.feedback))
    assert test_node.spin_until(send.done, 10.0)
    handle = send.result()
    assert handle.accepted
    assert test_node.spin_until(lambda: len(feedback) >= 3, 10.0), "no feedback arrived"
    assert feedback[0].segment_count == 500
    assert [f.segment for f in feedback] == sorted(f.segment for f in feedback)
    cancel = handle.cancel_goal_async()
    assert test_node.spin_until(cancel.done, 10.0)
    assert len(cancel.result().goals_canceling) == 1
    result = handle.get_result_async()
    assert test_node.spin_until(result.done, 10.0)
    assert result.result().result.message == "canceled"
    assert result.result().result.success is False
    assert feedback[-1].segment < 499
    client.destroy()


def test_no_interface_outside_loopback():
    """The test run is inside a namespace whose only link is loopback (no ROS traffic leaves)."""
    import os
    import subprocess

    links = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True).stdout
    names = [line.split(": ")[1] for line in links.splitlines() if ": " in line]
    if os.environ.get("KBCRANE_NETNS") == "0":
        import pytest

        pytest.skip("kernel refused network namespaces; fallback isolation by discovery range only")
    assert names == ["lo"], f"network links visible to the tests: {names}"
    assert os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"

"""PolledSubscription, LatestSlot, declare_params and diagnostics helpers, on real rclpy."""

from __future__ import annotations

import os
import time

from rclpy.parameter import Parameter

from kbcrane_base.diagnostics import ERROR, diagnostic_status
from kbcrane_base.node_params import declare_params
from kbcrane_base.polled import PolledSubscription
from kbcrane_base.qos import STREAM_QOS
from kbcrane_base.slot import LatestSlot
from kbcrane_msgs.msg import ActuatorSetpoint


def test_latest_slot_is_one_slot():
    slot: LatestSlot[int] = LatestSlot()
    assert slot.take() is None
    slot.put(1)
    slot.put(2)
    assert slot.peek() == 2
    assert slot.take() == 2
    assert slot.take() is None


def test_polled_subscription_returns_newest_and_executor_never_takes_it(test_node):
    node = test_node.node
    polled = PolledSubscription(node, ActuatorSetpoint, "polled_topic", STREAM_QOS)
    pub = node.create_publisher(ActuatorSetpoint, "polled_topic", STREAM_QOS)
    assert test_node.spin_until(lambda: polled.publisher_count() == 1, 5.0)
    assert polled.take_latest() is None
    for i in range(5):
        pub.publish(ActuatorSetpoint(segment=i))
        test_node.spin_for(0.01)  # the executor spins but must not consume the polled messages
    got = None
    deadline = time.monotonic() + 2.0
    while got is None and time.monotonic() < deadline:
        got = polled.take_latest()
    assert got is not None
    msg, received_ns = got
    assert msg.segment == 4  # keep-last-1: the newest only
    assert abs(received_ns - time.time_ns()) < 5e9
    assert polled.take_latest() is None


def test_declare_params_returns_only_set_values(test_node):
    node = test_node.node
    values = declare_params(node, {"k_p": "gains", "unset_one": "not in any file"})
    assert values == {}
    node.set_parameters([Parameter("k_p", value=[1.0, 2.0])])
    assert list(node.get_parameter("k_p").value) == [1.0, 2.0]


def test_diagnostic_status_formats_values():
    status = diagnostic_status("kbcrane/x", "hw1", ERROR, "state stale", {"rate_hz": 999.123456, "trips": 3})
    assert status.level == b"\x02"
    assert {kv.key: kv.value for kv in status.values} == {"rate_hz": "999.1", "trips": "3"}


def test_udp_profile_is_the_default_and_a_users_profile_wins(monkeypatch, tmp_path):
    from kbcrane_base.dds import PROFILES_ENV, UDP_PROFILE, use_udp_user_traffic_by_default

    monkeypatch.delenv(PROFILES_ENV, raising=False)
    assert use_udp_user_traffic_by_default() == str(UDP_PROFILE)
    assert os.environ[PROFILES_ENV] == str(UDP_PROFILE)
    mine = tmp_path / "mine.xml"
    monkeypatch.setenv(PROFILES_ENV, str(mine))
    assert use_udp_user_traffic_by_default() == str(mine)


def test_udp_profile_sets_only_udp_default_unicast_locators():
    """The packaged file (installed as package data) is the default participant profile and
    gives UDPv4 default unicast locators on every interface, and no shared-memory locator."""
    import xml.etree.ElementTree as ET

    from kbcrane_base.dds import UDP_PROFILE

    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    root = ET.parse(UDP_PROFILE).getroot()
    participants = root.findall("d:profiles/d:participant", ns)
    assert [p.get("is_default_profile") for p in participants] == ["true"]
    locators = participants[0].findall("d:rtps/d:defaultUnicastLocatorList/d:locator", ns)
    assert [child.tag.split("}")[1] for loc in locators for child in loc] == ["udpv4"]
    assert locators[0].find("d:udpv4/d:address", ns).text == "0.0.0.0"


def test_udp_profile_announces_every_second():
    """A new participant matches on the next announcement of the one it joins when the first
    exchange misses (bench/bench_discovery.py): 1 s, not Fast DDS's 3 s, bounds that wait."""
    import xml.etree.ElementTree as ET

    from kbcrane_base.dds import UDP_PROFILE

    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    period = ET.parse(UDP_PROFILE).getroot().find(
        "d:profiles/d:participant/d:rtps/d:builtin/d:discovery_config/d:leaseAnnouncement", ns)
    assert period is not None
    assert period.find("d:sec", ns).text == "1"
    assert period.find("d:nanosec", ns) is None


def _udp_ports_of_this_process() -> set[int]:
    """The local ports of this process's UDP sockets (from /proc: its fds' inodes in net/udp)."""
    inodes = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports = set()
    with open("/proc/self/net/udp") as f:
        for line in f.readlines()[1:]:
            fields = line.split()
            if fields[9] in inodes:
                ports.add(int(fields[1].split(":")[1], 16))
    return ports


def test_a_closed_context_frees_its_participant_at_once(ros_isolated):
    """kbcrane_base.dds.close_context (the test node's, the command line's and identify's close):
    the DDS participant's sockets are gone when close returns, not when the garbage collector
    gets to the context, also with an action client on the node; a second close is harmless."""
    import gc

    from rclpy.action import ActionClient

    from kbcrane_base.testing.fixtures import RosTestNode
    from kbcrane_msgs.action import FollowWaypoints

    gc.disable()  # a collection during the test would free a leaked participant too
    try:
        before = _udp_ports_of_this_process()
        for k in range(3):
            node = RosTestNode(f"test_close_context_{k}", "/kbcrane")
            if k == 1:  # an action client: rclpy's destroy_node leaves it, and it holds the context
                ActionClient(node.node, FollowWaypoints, "follow_waypoints")
                node.spin_for(0.1)
            assert _udp_ports_of_this_process() - before, "the participant opened no UDP socket"
            node.close()
            assert _udp_ports_of_this_process() - before == set()
        node.close()
    finally:
        gc.enable()

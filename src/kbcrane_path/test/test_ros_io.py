"""PolledSubscription, LatestSlot, declare_params and diagnostics helpers, on real rclpy."""

from __future__ import annotations

import time

from rclpy.parameter import Parameter

from kbcrane_msgs.msg import ActuatorSetpoint
from kbcrane_path.ros_io import (
    ERROR,
    STREAM_QOS,
    LatestSlot,
    PolledSubscription,
    declare_params,
    diagnostic_status,
)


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

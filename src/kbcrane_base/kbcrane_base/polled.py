"""A subscription the 1 kHz loop thread reads itself, on its own tick.

The executor never sees the subscription (its callback group refuses execution), so no executor
callback runs per message: with 1 kHz inputs as executor callbacks a three-node graph does not
fit two cores (docs ros-from-pypi). The loop takes every waiting message and keeps the newest,
with ``Subscription.handle.take_message``, a semi-internal rclpy API (the same call rclpy's own
executor and ``wait_for_message`` make). One implementation for the nodes and the tools.
"""

from __future__ import annotations

import time
from typing import Any, Generic, TypeVar

from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node
from rclpy.qos import QoSProfile

from kbcrane_base.qos import STREAM_QOS

T = TypeVar("T")


class LoopOwnedGroup(CallbackGroup):
    """A callback group whose entities the executor never waits on nor executes."""

    def can_execute(self, entity: Any) -> bool:  # noqa: D401 - rclpy API
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


class PolledSubscription(Generic[T]):
    """A subscription the loop thread reads itself: :meth:`take_latest` drains and returns the newest.

    :param node: owning node.
    :param msg_type: message class.
    :param topic: topic name (relative names follow the node's namespace).
    :param qos: QoS profile (default :data:`STREAM_QOS`).
    """

    def __init__(self, node: Node, msg_type: type[T], topic: str, qos: QoSProfile = STREAM_QOS) -> None:
        self._group = LoopOwnedGroup()
        self._sub = node.create_subscription(msg_type, topic, lambda _msg: None, qos, callback_group=self._group)
        self._msg_type = msg_type
        self.taken = 0  #: messages taken since start (including drained older ones)

    @property
    def topic_name(self) -> str:
        return self._sub.topic_name

    def take_latest(self, max_drain: int = 64) -> tuple[T, int] | None:
        """Take every waiting message and return the newest with its receive time.

        :returns: ``(msg, received_ns)`` or None when nothing new arrived. ``received_ns`` is
            the middleware's receive timestamp (system clock, ns) when available, else now.
        """
        newest = None
        handle = self._sub.handle
        try:
            with handle:
                for _ in range(max_drain):
                    got = handle.take_message(self._msg_type, False)
                    if got is None:
                        break
                    newest = got
                    self.taken += 1
        except Exception:  # noqa: BLE001 - handle destroyed at shutdown: report nothing new
            return None
        if newest is None:
            return None
        msg, info = newest
        received = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
        return msg, int(received) if received else time.time_ns()

    def publisher_count(self) -> int:
        """Number of publishers matched on this topic (graph query; call it off the 1 kHz path)."""
        return self._sub.get_publisher_count()

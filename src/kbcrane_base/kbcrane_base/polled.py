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


def _never_called(_msg: Any) -> None:
    """Callback of a polled subscription: its group never lets the executor run it."""


class LoopOwnedGroup(CallbackGroup):
    """A callback group whose entities the executor never waits on nor executes."""

    def can_execute(self, entity: Any) -> bool:  # noqa: D401 - rclpy API
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


class PolledSubscription(Generic[T]):
    """A subscription its owner reads itself: :meth:`take_latest` drains and returns the newest,
    :meth:`take_all` returns every waiting message (the recorder, ``kbcrane echo``).

    :param node: owning node.
    :param msg_type: message class.
    :param topic: topic name (relative names follow the node's namespace).
    :param qos: QoS profile (default :data:`STREAM_QOS`).
    :param raw: take the serialized CDR bytes instead of message objects; building a Python
        message per take costs far more than reading a few fields (``kbcrane_base.cdr``).
    """

    def __init__(self, node: Node, msg_type: type[T], topic: str, qos: QoSProfile = STREAM_QOS,
                 raw: bool = False) -> None:
        self._group = LoopOwnedGroup()
        self._node = node
        self._sub = node.create_subscription(msg_type, topic, _never_called, qos, raw=raw, callback_group=self._group)
        self._msg_type = msg_type
        self._raw = raw
        self.taken = 0  #: messages taken since start (including drained older ones)

    @property
    def topic_name(self) -> str:
        return self._sub.topic_name

    @property
    def msg_type(self) -> type[T]:
        return self._msg_type

    def _take(self, limit: int, keep_all: bool) -> list[tuple[Any, dict[str, int]]]:
        out: list[tuple[Any, dict[str, int]]] = []
        handle = self._sub.handle
        try:
            with handle:
                for _ in range(limit):
                    got = handle.take_message(self._msg_type, self._raw)
                    if got is None:
                        break
                    if keep_all or not out:
                        out.append(got)
                    else:
                        out[0] = got
                    self.taken += 1
        except Exception:  # noqa: BLE001 - handle destroyed at shutdown: report nothing new
            return out
        return out

    def take_latest(self, max_drain: int = 64) -> tuple[T, int] | None:
        """Take every waiting message (up to ``max_drain``) and return the newest.

        :returns: ``(msg, received_ns)`` (``msg`` as bytes when ``raw``) or None when nothing new
            arrived. ``received_ns`` is the middleware's receive timestamp (system clock, ns)
            when available, else now.
        """
        got = self._take(max_drain, keep_all=False)
        if not got:
            return None
        msg, info = got[0]
        received = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
        return msg, int(received) if received else time.time_ns()

    def take_all(self, max_take: int = 10_000) -> list[tuple[Any, int, int]]:
        """Take every waiting message (up to ``max_take``), oldest first.

        :returns: ``(msg, received_ns, source_ns)`` per message; a missing timestamp is now
            (received) or the received time (source).
        """
        out = []
        for msg, info in self._take(max_take, keep_all=True):
            received = int(info.get("received_timestamp") or 0) or time.time_ns()
            out.append((msg, received, int(info.get("source_timestamp") or 0) or received))
        return out

    def destroy(self) -> None:
        """Destroy the subscription (nothing more is queued)."""
        self._node.destroy_subscription(self._sub)

    def publisher_count(self) -> int:
        """Number of publishers matched on this topic (graph query; call it off the 1 kHz path)."""
        return self._sub.get_publisher_count()

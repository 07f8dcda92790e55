"""``/diagnostics`` of every node: levels, one status, a periodic publisher."""

from __future__ import annotations

from typing import Any, Callable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

OK = 0
WARN = 1
ERROR = 2
STALE = 3


def diagnostic_status(name: str, hardware_id: str, level: int, message: str, values: Mapping[str, Any]) -> DiagnosticStatus:
    """Build a DiagnosticStatus; values are formatted (floats with 4 significant digits)."""
    status = DiagnosticStatus()
    status.name = name
    status.hardware_id = hardware_id
    status.level = bytes([level])
    status.message = message
    status.values = [KeyValue(key=str(k), value=(f"{v:.4g}" if isinstance(v, float) else str(v))) for k, v in values.items()]
    return status


class DiagnosticsPublisher:
    """Publishes a node's statuses on the absolute ``/diagnostics`` topic at a fixed period.

    :param collect: returns the statuses to publish; called from an executor timer.
    """

    def __init__(self, node: Node, collect: Callable[[], list[DiagnosticStatus]], period_s: float = 1.0) -> None:
        self._node = node
        self._collect = collect
        self._pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._timer = node.create_timer(period_s, self.publish)

    def publish(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = self._collect()
        self._pub.publish(msg)


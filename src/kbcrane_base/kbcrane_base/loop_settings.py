"""The loop block every node's parameters have: loop rate, real-time priority, CPU affinity.

One validation for the four nodes, so a bad value reads the same whichever node rejects it. The
rate's parameter name stays each node's own (``control_rate_hz``, ``loop_rate_hz``,
``publish_rate_hz``): it says what the rate is of. Pure: no rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from kbcrane_base.param_values import integer, number

#: The descriptions of the priority and affinity parameters, for a node's parameter table.
REALTIME_PARAMS: dict[str, str] = {
    "rt_priority": "SCHED_FIFO priority of the loop thread, 1-99; 0 = normal scheduling",
    "cpu_affinity": "CPU to pin the loop thread to, -1 = none",
}


@dataclass(frozen=True)
class LoopSettings:
    """A node's loop thread: period and scheduling.

    :param rate_hz: loop rate [Hz].
    :param rt_priority: SCHED_FIFO priority (1-99) of the loop thread; 0 = normal scheduling.
    :param cpu_affinity: CPU the loop thread is pinned to; -1 = any.
    """

    rate_hz: float
    rt_priority: int = 0
    cpu_affinity: int = -1

    @property
    def period_s(self) -> float:
        """The loop period [s]."""
        return 1.0 / self.rate_hz

    @classmethod
    def from_params(cls, params: Mapping[str, Any], rate_key: str, default_rate_hz: float,
                    min_rate_hz: float = 1.0, max_rate_hz: float = 10_000.0) -> LoopSettings:
        """Read ``rate_key``, ``rt_priority`` and ``cpu_affinity``.

        :raises kbcrane_base.param_values.ConfigError: naming the bad parameter and its range.
        """
        return cls(
            rate_hz=number(params, rate_key, default_rate_hz, min_rate_hz, max_rate_hz),
            rt_priority=integer(params, "rt_priority", 0, 0, 99),
            cpu_affinity=integer(params, "cpu_affinity", -1, -1, 1023),
        )

"""Settings of kbcrane_path_node beyond the planner's (rates, timeouts, scheduling); no rclpy.

The planner's own keys (limits, max_waypoints, pump budget) are read by
:meth:`kbcrane_path.planner.PlannerConfig.from_params`; these are the node's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from kbcrane_path.limits import ConfigError

NODE_NAME = "kbcrane_path_node"

#: Default setpoint rate [Hz]; the measurement behind it is in config/hmf2020k4.yaml and the
#: README (bench/bench_path.py --rates).
DEFAULT_PUBLISH_RATE_HZ = 500.0

#: path_status is published on every change and at this fixed rate [Hz] (issue 3).
STATUS_RATE_HZ = 10.0

STATE_INPUTS = ("poll", "callback")


def _number(params: Mapping[str, Any], key: str, default: float) -> float:
    raw = params.get(key, default)
    if isinstance(raw, bool):
        raise ConfigError(f"parameter '{key}' must be a number, got {raw!r}")
    try:
        value = float(raw)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"parameter '{key}' must be a number, got {raw!r}") from exc
    if not math.isfinite(value):
        raise ConfigError(f"parameter '{key}' must be finite, got {raw!r}")
    return value


def _integer(params: Mapping[str, Any], key: str, default: int) -> int:
    value = _number(params, key, default)
    if value != int(value):
        raise ConfigError(f"parameter '{key}' must be an integer, got {params.get(key)!r}")
    return int(value)


@dataclass(frozen=True)
class NodeSettings:
    """Fixed at start. Units: Hz, s."""

    publish_rate_hz: float = DEFAULT_PUBLISH_RATE_HZ  #: setpoint stream rate
    state_timeout: float = 0.5  #: goals are rejected when no actuator_state arrived within it
    rt_priority: int = 0  #: SCHED_FIFO priority of the setpoint loop thread, 0 = normal
    cpu_affinity: int = -1  #: CPU for the loop thread, -1 = any
    state_input: str = "poll"  #: how actuator_state is read: "poll" (on demand) or "callback"

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> NodeSettings:
        """:raises ConfigError: naming the bad parameter."""
        rate = _number(params, "publish_rate_hz", DEFAULT_PUBLISH_RATE_HZ)
        if not 1.0 <= rate <= 10_000.0:
            raise ConfigError(f"parameter 'publish_rate_hz' must be in [1, 10000] Hz, got {rate:g}")
        timeout = _number(params, "state_timeout", 0.5)
        if not timeout > 0.0:
            raise ConfigError(f"parameter 'state_timeout' must be > 0 s, got {timeout:g}")
        prio = _integer(params, "rt_priority", 0)
        if not 0 <= prio <= 99:
            raise ConfigError(f"parameter 'rt_priority' must be in [0, 99], got {prio}")
        cpu = _integer(params, "cpu_affinity", -1)
        if cpu < -1:
            raise ConfigError(f"parameter 'cpu_affinity' must be >= -1, got {cpu}")
        mode = str(params.get("state_input", "poll"))
        if mode not in STATE_INPUTS:
            raise ConfigError(f"parameter 'state_input' must be one of {STATE_INPUTS}, got {mode!r}")
        return cls(rate, timeout, prio, cpu, mode)

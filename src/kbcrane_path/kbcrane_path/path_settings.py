"""Settings of kbcrane_path_node beyond the planner's (rates, timeouts, scheduling); no rclpy.

The planner's own keys (limits, max_waypoints, pump budget) are read by
:meth:`kbcrane_path.planner.PlannerConfig.from_params`; these are the node's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from kbcrane_base.param_values import ConfigError, integer, number

NODE_NAME = "kbcrane_path_node"

#: Default setpoint rate [Hz]; the measurement behind it is in config/hmf2020k4.yaml and the
#: README (bench/bench_path.py --rates).
DEFAULT_PUBLISH_RATE_HZ = 500.0

#: path_status is published on every change and at this fixed rate [Hz] (issue 3).
STATUS_RATE_HZ = 10.0

STATE_INPUTS = ("poll", "callback")

#: While a goal runs, the setpoint loop takes the newest actuator_state at this rate [Hz] for
#: the path tolerance check (not every tick: a take plus conversion costs ~80 us, measured, i.e.
#: 4 % of a core at 500 Hz, 1 % at 100 Hz). In 10 ms the setpoint moves at most 0.8 mrad
#: (slew) / 0.37 mm (main, retracting), 1 % of the default path tolerances.
STATE_POLL_RATE_HZ = 100.0


def _number(params: Mapping[str, Any], key: str, default: float) -> float:
    return number(params, key, default)


def _tolerance(params: Mapping[str, Any], key: str, n: int | None) -> tuple[float, ...]:
    """A per-actuator tolerance list [rad, m or rad/s, m/s]: n finite numbers >= 0 (0 = that check off).
    Missing or empty: () = off for every actuator (as joint_trajectory_controller's default)."""
    raw = params.get(key)
    if raw is None:
        return ()
    if isinstance(raw, (str, bytes)) or not isinstance(raw, Sequence):
        raise ConfigError(f"parameter '{key}' must be a list of numbers (one per actuator, 0 = off), got {raw!r}")
    try:
        values = tuple(float(v) for v in raw if not isinstance(v, bool))
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"parameter '{key}' must be a list of numbers, got {raw!r}") from exc
    if len(values) != len(raw):
        raise ConfigError(f"parameter '{key}' must be a list of numbers, got {raw!r}")
    if not values:
        return ()
    if n is not None and len(values) != n:
        raise ConfigError(f"parameter '{key}' has {len(values)} values, expected {n} (one per actuator)")
    if not all(math.isfinite(v) and v >= 0.0 for v in values):
        raise ConfigError(f"parameter '{key}' must be finite and >= 0 (0 = off), got {list(values)}")
    return values


def _integer(params: Mapping[str, Any], key: str, default: int) -> int:
    return integer(params, key, default)


@dataclass(frozen=True)
class NodeSettings:
    """Fixed at start. Units: Hz, s."""

    publish_rate_hz: float = DEFAULT_PUBLISH_RATE_HZ  #: setpoint stream rate
    state_timeout: float = 0.5  #: no actuator_state within it: goals are rejected, a running goal aborts
    rt_priority: int = 0  #: SCHED_FIFO priority of the setpoint loop thread, 0 = normal
    cpu_affinity: int = -1  #: CPU for the loop thread, -1 = any
    state_input: str = "poll"  #: how actuator_state is read: "poll" (on demand) or "callback"
    #: Per actuator: max |setpoint - measured| while a goal runs [rad, m]; 0 = off; () = all off.
    path_tolerance: tuple[float, ...] = ()
    #: Per actuator: max |last waypoint - measured| for DONE [rad, m]; 0 = off; () = all off.
    goal_tolerance: tuple[float, ...] = ()
    goal_time: float = 0.0  #: time after the plan's end to reach goal_tolerance [s]; 0 = no limit
    #: Per actuator: max |measured velocity| for DONE [rad/s, m/s]; 0 = off; () = all off.
    stopped_velocity_tolerance: tuple[float, ...] = ()

    @classmethod
    def from_params(cls, params: Mapping[str, Any], n: int | None = None) -> NodeSettings:
        """:param n: number of actuators (default: the length of ``actuator_names`` if given).
        :raises ConfigError: naming the bad parameter."""
        if n is None and isinstance(params.get("actuator_names"), Sequence):
            n = len(params["actuator_names"])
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
        path_tol = _tolerance(params, "path_tolerance", n)
        goal_tol = _tolerance(params, "goal_tolerance", n)
        goal_time = _number(params, "goal_time", 0.0)
        if goal_time < 0.0:
            raise ConfigError(f"parameter 'goal_time' must be >= 0 s (0 = no limit), got {goal_time:g}")
        stopped = _tolerance(params, "stopped_velocity_tolerance", n)
        return cls(rate, timeout, prio, cpu, mode, path_tol, goal_tol, goal_time, stopped)

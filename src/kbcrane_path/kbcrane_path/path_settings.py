"""Settings of kbcrane_path_node beyond the planner's (rates, timeouts, scheduling); no rclpy.

The planner's own keys (limits, max_waypoints, pump budget) are read by
:meth:`kbcrane_path.planner.PlannerConfig.from_params`; these are the node's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from kbcrane_base.loop_settings import LoopSettings
from kbcrane_base.param_values import ConfigError, number

NODE_NAME = "kbcrane_path_node"

#: Default setpoint rate [Hz]: the controller extrapolates a setpoint for up to 20 ms, so 500 Hz
#: is far inside it at half the CPU of 1 kHz (the crane file's comment; bench/bench_path.py --rates).
DEFAULT_PUBLISH_RATE_HZ = 500.0

#: path_status is published on every change and at this fixed rate [Hz].
STATUS_RATE_HZ = 10.0

#: While a goal runs, the setpoint loop takes the newest actuator_state at this rate [Hz] for
#: the path tolerance check, not every tick: a take plus conversion costs a few percent of a core
#: at 500 Hz (docs/measurements.md). In 10 ms the setpoint moves at most 0.8 mrad (slew) /
#: 0.37 mm (main, retracting) at the Table 2 top speeds, 1 % of the default path tolerances.
STATE_POLL_RATE_HZ = 100.0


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


@dataclass(frozen=True)
class NodeSettings:
    """Fixed at start. Units: Hz, s."""

    #: The setpoint loop: ``publish_rate_hz`` (the stream's rate), rt_priority, cpu_affinity.
    loop: LoopSettings = LoopSettings(DEFAULT_PUBLISH_RATE_HZ)
    state_timeout: float = 0.5  #: no actuator_state within it: goals are rejected, a running goal aborts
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
        loop = LoopSettings.from_params(params, "publish_rate_hz", DEFAULT_PUBLISH_RATE_HZ)
        timeout = number(params, "state_timeout", 0.5)
        if not timeout > 0.0:
            raise ConfigError(f"parameter 'state_timeout' must be > 0 s, got {timeout:g}")
        path_tol = _tolerance(params, "path_tolerance", n)
        goal_tol = _tolerance(params, "goal_tolerance", n)
        goal_time = number(params, "goal_time", 0.0)
        if goal_time < 0.0:
            raise ConfigError(f"parameter 'goal_time' must be >= 0 s (0 = no limit), got {goal_time:g}")
        stopped = _tolerance(params, "stopped_velocity_tolerance", n)
        return cls(loop, timeout, path_tol, goal_tol, goal_time, stopped)

"""Read typed values out of a parameters mapping, with errors that name the parameter.

One place for the checks every core's ``from_params`` makes (numbers, integers, per-actuator
lists, booleans), so a bad value reads the same whichever node rejects it. Pure: no rclpy.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np


class ConfigError(ValueError):
    """A configuration value is missing or invalid; the message names it.

    Also importable as ``kbcrane_base.limits.ConfigError`` (every core raises this one)."""


_MISSING = object()


def _get(params: Mapping[str, Any], key: str, default: Any) -> Any:
    raw = params.get(key, default)
    if raw is None or raw is _MISSING:
        raise ConfigError(f"parameter '{key}' is missing")
    return raw


def _expected(noun: str, lo: float, hi: float) -> str:
    """What a bounded or unbounded scalar must be, for the error message."""
    return f"{noun} in [{lo:g}, {hi:g}]" if lo > -math.inf or hi < math.inf else noun


def number(params: Mapping[str, Any], key: str, default: float | None = None,
           lo: float = -math.inf, hi: float = math.inf) -> float:
    """``params[key]`` (or ``default``) as a finite float in [lo, hi]; booleans are refused."""
    raw = _get(params, key, default)
    what = _expected("a number", lo, hi)
    if isinstance(raw, (bool, np.bool_)):
        raise ConfigError(f"parameter '{key}' must be {what}, got {raw!r}")
    try:
        value = float(raw)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"parameter '{key}' must be {what}, got {raw!r}") from exc
    if not math.isfinite(value):
        raise ConfigError(f"parameter '{key}' must be finite, got {raw!r}")
    if not lo <= value <= hi:
        raise ConfigError(f"parameter '{key}' must be {what}, got {raw!r}")
    return value


def integer(params: Mapping[str, Any], key: str, default: int | None = None,
            lo: float = -math.inf, hi: float = math.inf) -> int:
    """``params[key]`` (or ``default``) as an integer in [lo, hi] (1000.0 is accepted as 1000)."""
    raw = _get(params, key, default)
    what = _expected("an integer", lo, hi)
    if isinstance(raw, (bool, np.bool_)) or not isinstance(raw, (int, float, np.integer, np.floating)):
        raise ConfigError(f"parameter '{key}' must be {what}, got {raw!r}")
    if not math.isfinite(float(raw)) or float(raw) != int(raw) or not lo <= raw <= hi:
        raise ConfigError(f"parameter '{key}' must be {what}, got {raw!r}")
    return int(raw)


def numbers(params: Mapping[str, Any], key: str, n: int | None = None,
            default: Sequence[float] | None = None) -> tuple[float, ...]:
    """``params[key]`` (or ``default``) as finite floats, n of them (one per actuator) when given."""
    if key in params and params[key] is None:
        raise ConfigError(f"parameter '{key}' must be a list of numbers, got None")
    raw = _get(params, key, default)
    what = f"a list of numbers ({n}, one per actuator)" if n is not None else "a list of numbers"
    if isinstance(raw, (str, bytes)) or not isinstance(raw, (Sequence, np.ndarray)):
        raise ConfigError(f"parameter '{key}' must be {what}, got {raw!r}")
    if any(isinstance(v, (bool, np.bool_)) for v in raw):
        raise ConfigError(f"parameter '{key}' must be {what}, got {raw!r}")
    try:
        values = tuple(float(v) for v in raw)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"parameter '{key}' must be {what}, got {raw!r}") from exc
    if n is not None and len(values) != n:
        raise ConfigError(f"parameter '{key}' has {len(values)} values, expected {n} (one per actuator)")
    if not all(math.isfinite(v) for v in values):
        raise ConfigError(f"parameter '{key}' has a NaN or infinite value: {list(values)}")
    return values


def booleans(params: Mapping[str, Any], key: str, n: int, default: Sequence[bool] | None = None) -> tuple[bool, ...]:
    """``params[key]`` (or ``default``) as n booleans (true/false, not 0/1)."""
    raw = _get(params, key, default)
    if isinstance(raw, (str, bytes)) or not isinstance(raw, (Sequence, np.ndarray)) or len(raw) != n:
        raise ConfigError(f"parameter '{key}' must be a list of {n} booleans, got {raw!r}")
    if not all(isinstance(v, (bool, np.bool_)) for v in raw):
        raise ConfigError(f"parameter '{key}' must be a list of {n} booleans (true/false), got {raw!r}")
    return tuple(bool(v) for v in raw)

"""Validation of a path request: start point, waypoint list, speed scale (no rclpy).

Every rejection is a :class:`PlanError` whose message names the waypoint index (zero-based, as
in the request) and the problem, so an operator can fix the list without reading code:
``"waypoint 17: main = 1.9 m is above position_max 1.68 m"``.

The checks run before any planning and cost O(M) numpy operations; the slow, per-item scan
only runs on lists that numpy cannot read as an (M, N) float array, to find the bad item.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from kbcrane_base.limits import ActuatorLimits


class PlanError(ValueError):
    """A path request cannot be planned; ``str(err)`` is the readable reason.

    :ivar index: zero-based waypoint index the reason refers to, or None (start point,
        speed scale, list as a whole).
    """

    def __init__(self, reason: str, index: int | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.index = index


def _describe(value: float) -> str:
    if math.isnan(value):
        return "NaN"
    return "+inf" if value > 0 else "-inf"


def check_speed_scale(speed_scale: float) -> float:
    """Return ``speed_scale`` as a float in (0, 1].

    :raises PlanError: when it is not a finite number in (0, 1].
    """
    try:
        scale = float(speed_scale)
    except (TypeError, ValueError) as exc:
        raise PlanError(f"speed_scale must be a number in (0, 1], got {speed_scale!r}") from exc
    if not (math.isfinite(scale) and 0.0 < scale <= 1.0):
        raise PlanError(f"speed_scale must be in (0, 1], got {scale}")
    return scale


def check_start(start: Any, limits: ActuatorLimits) -> np.ndarray:
    """Return the start point as a float array (N,).

    The start is normally the measured position, which may lie slightly outside the position
    limits (sensor noise at an end stop); that is accepted on purpose: every segment moves
    monotonically towards a waypoint inside the limits, so the plan never goes further out.

    :raises PlanError: wrong number of values, or NaN / inf.
    """
    n = limits.n
    try:
        x = np.asarray(start, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PlanError(f"start position must be {n} numbers, got {start!r}") from exc
    if x.shape != (n,):
        raise PlanError(f"start position has {x.size} values, expected {n} ({', '.join(limits.names)})")
    bad = ~np.isfinite(x)
    if bad.any():
        i = int(np.argmax(bad))
        raise PlanError(f"start position: {limits.names[i]} is {_describe(float(x[i]))}")
    return x


def _scan_items(waypoints: Sequence[Any], limits: ActuatorLimits) -> None:
    """Find the first waypoint numpy could not read and raise naming it (slow path)."""
    n = limits.n
    for k, item in enumerate(waypoints):
        try:
            row = np.asarray(item, dtype=float)
        except (TypeError, ValueError):
            raise PlanError(f"waypoint {k}: values must be numbers, got {item!r}", k) from None
        if row.ndim != 1 or row.size != n:
            raise PlanError(f"waypoint {k} has {row.size} values, expected {n} ({', '.join(limits.names)})", k)
    raise PlanError("waypoints must be a list of points, one value per actuator each")


def check_waypoints(waypoints: Any, limits: ActuatorLimits, max_waypoints: int) -> np.ndarray:
    """Return the waypoints as a float array (M, N), or raise naming the first bad waypoint.

    Checks, in order: the list length (empty; more than ``max_waypoints``, checked before any
    conversion so a huge request costs nothing), the number of values of each waypoint, NaN or
    inf, and the position limits (inclusive).

    :raises PlanError: with ``index`` set to the offending waypoint where there is one.
    """
    n = limits.n
    try:
        m = len(waypoints)
    except TypeError:
        raise PlanError(f"waypoints must be a list of points, got {type(waypoints).__name__}") from None
    if m == 0:
        raise PlanError("waypoint list is empty")
    if m > max_waypoints:
        raise PlanError(f"{m} waypoints, more than max_waypoints = {max_waypoints}")
    try:
        wp = np.asarray(waypoints, dtype=float)
    except (TypeError, ValueError):
        _scan_items(waypoints, limits)  # always raises
        raise  # pragma: no cover
    if wp.ndim != 2 or wp.shape[1] != n:
        if wp.ndim == 1 and n == 1:
            wp = wp.reshape(m, 1)
        else:
            _scan_items(waypoints, limits)
    bad = ~np.isfinite(wp)
    if bad.any():
        k, i = np.unravel_index(int(np.argmax(bad)), wp.shape)
        raise PlanError(f"waypoint {k}: {limits.names[i]} is {_describe(float(wp[k, i]))}", int(k))
    lo = np.asarray(limits.position_min)
    hi = np.asarray(limits.position_max)
    outside = (wp < lo) | (wp > hi)
    if outside.any():
        k, i = np.unravel_index(int(np.argmax(outside)), wp.shape)
        k, i = int(k), int(i)
        value, unit = float(wp[k, i]), limits.units[i]
        if value < lo[i]:
            where = f"below position_min {lo[i]:g} {unit}"
        else:
            where = f"above position_max {hi[i]:g} {unit}"
        raise PlanError(f"waypoint {k}: {limits.names[i]} = {value:g} {unit} is {where}".replace("  ", " "), k)
    return wp

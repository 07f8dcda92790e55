"""builtin_interfaces/Time <-> integer nanoseconds. Pure (duck-typed on the message)."""

from __future__ import annotations

from typing import Any


def stamp_from_ns(ns: int) -> tuple[int, int]:
    """Split a time in ns into (sec, nanosec) for a builtin_interfaces/Time."""
    return ns // 1_000_000_000, ns % 1_000_000_000


def stamp_to_ns(stamp: Any) -> int:
    """builtin_interfaces/Time -> ns."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


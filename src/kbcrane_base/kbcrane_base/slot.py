"""One-slot latest-value hand-off between callbacks and a loop (never a queue). Pure."""

from __future__ import annotations

import threading
from typing import Generic, TypeVar

T = TypeVar("T")


class LatestSlot(Generic[T]):
    """One-slot hand-off: writers replace the value, the reader takes the newest (never a queue)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._value: T | None = None

    def put(self, value: T) -> None:
        with self._lock:
            self._value = value

    def put_if_empty(self, value: T) -> bool:
        """Put ``value`` only when the slot is empty; returns whether it was put (a pending
        value of higher priority is never replaced)."""
        with self._lock:
            if self._value is not None:
                return False
            self._value = value
            return True

    def take(self) -> T | None:
        """Return the value and empty the slot (None when empty)."""
        with self._lock:
            value, self._value = self._value, None
        return value

    def peek(self) -> T | None:
        with self._lock:
            return self._value

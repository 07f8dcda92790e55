"""Which valve command reaches the simulated valves: the hardware node's safety rules.

- No valve_command yet: neutral (WARN, not an error: nothing has commanded yet).
- No valve_command for ``timeout`` seconds after one arrived: neutral and ERROR
  (watchdog); the next fresh command resumes.
- More than one publisher on valve_command: neutral and ERROR until one is left
  (a second commander is a fault).
- A command with the wrong number of values: neutral and ERROR until a good one arrives.
- ``estop()``: neutral at once, latched until ``reset_estop()``.

Pure core: imports neither rclpy nor messages; the node feeds it plain numbers.
"""

from __future__ import annotations

import enum
import math
import threading
from typing import Sequence

import numpy as np


class Fault(enum.IntFlag):
    """Reasons the valves are held neutral (several can hold at once)."""

    NONE = 0
    NO_COMMAND_YET = 1
    COMMAND_TIMEOUT = 2
    MULTIPLE_COMMANDERS = 4
    ESTOP = 8
    BAD_COMMAND = 16


#: Faults that are errors (NO_COMMAND_YET is only a warning).
ERRORS = Fault.COMMAND_TIMEOUT | Fault.MULTIPLE_COMMANDERS | Fault.ESTOP | Fault.BAD_COMMAND


def describe(faults: Fault) -> str:
    """Readable list of the faults, or "running"."""
    if faults == Fault.NONE:
        return "running"
    return ", ".join(f.name.lower().replace("_", " ") for f in Fault if f and f in faults and f.name)


class CommandGate:
    """Decides per tick what the valves get. Thread-safe (services call from the executor).

    :param n: number of valves.
    :param timeout: watchdog [s].
    """

    def __init__(self, n: int, timeout: float) -> None:
        if not (timeout > 0 and math.isfinite(timeout)):
            raise ValueError(f"timeout must be > 0, got {timeout}")
        self.n = n
        self.timeout = timeout
        self._lock = threading.Lock()
        self._u = np.zeros(n)
        self._neutral = np.zeros(n)
        self._last_cmd: float | None = None
        self._publishers = 0
        self._estop = False
        self._bad = False
        self._timed_out = False
        self.commands = 0  #: fresh commands accepted
        self.timeouts = 0  #: watchdog trips
        self.rejected = 0  #: commands with the wrong number of values
        #: at the latest watchdog trip: time from the last command to neutral [s] (NaN: no trip)
        self.last_trip_latency = float("nan")

    def update(self, now: float, u: Sequence[float] | None) -> np.ndarray:
        """Feed the newest command (None when nothing new) at time ``now`` [s]; returns what
        the valves get (the gate's own array: read it, do not keep it)."""
        with self._lock:
            if u is not None:
                if len(u) != self.n:
                    self._bad = True
                    self.rejected += 1
                else:
                    self._bad = False
                    self._u[:] = u
                    self._last_cmd = now
                    self._timed_out = False
                    self.commands += 1
            if self._last_cmd is not None and not self._timed_out and now - self._last_cmd > self.timeout:
                self._timed_out = True
                self.timeouts += 1
                self.last_trip_latency = now - self._last_cmd
            return self._neutral if self._faults() else self._u

    def set_publisher_count(self, count: int) -> None:
        with self._lock:
            self._publishers = count

    def estop(self) -> str:
        with self._lock:
            self._estop = True
        return "valves neutral, latched until reset_estop"

    def reset_estop(self) -> str:
        with self._lock:
            was = self._estop
            self._estop = False
            # A stale command must not come back after the reset: wait for a fresh one.
            self._last_cmd = None
            self._timed_out = False
            self._u[:] = 0.0
        return "estop cleared; valves follow the next fresh valve_command" if was else "no estop was latched"

    def _faults(self) -> Fault:
        f = Fault.NONE
        if self._last_cmd is None:
            f |= Fault.NO_COMMAND_YET
        if self._timed_out:
            f |= Fault.COMMAND_TIMEOUT
        if self._publishers > 1:
            f |= Fault.MULTIPLE_COMMANDERS
        if self._estop:
            f |= Fault.ESTOP
        if self._bad:
            f |= Fault.BAD_COMMAND
        return f

    @property
    def faults(self) -> Fault:
        with self._lock:
            return self._faults()

    @property
    def publishers(self) -> int:
        return self._publishers

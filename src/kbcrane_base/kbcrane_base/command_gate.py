"""The valve-command gate: which valve_command reaches the valves, in the sim node and the hw node.

One set of rules and one fault vocabulary for both (README, "What keeps it safe"):

- ``NO_COMMAND_YET``: nothing has commanded since start or since ``reset_estop`` -> neutral,
  WARN (not an error: the controller may not be up yet).
- ``COMMAND_STALE``: no valve_command for ``timeout`` seconds after one arrived -> neutral,
  ERROR (the watchdog); the next fresh command resumes.
- ``COMMAND_INVALID``: the newest command has the wrong number of values or a NaN/inf ->
  neutral, ERROR, until a good one arrives.
- ``MULTIPLE_PUBLISHERS``: more than one publisher on valve_command (a stray node) -> neutral,
  ERROR, until one is left. The node counts them off the loop (a graph query) and tells the gate.
- ``ESTOP``: neutral at once, latched until ``reset_estop()``; after it only a fresh command
  drives (a command from before the estop never comes back).

Every fault means neutral (an explicit zero on every valve, never "output off"). A node that has
more faults of its own (the hw node: stale sensors, CRC, bus-off, ...) keeps them in the bits
above :data:`GATE_BITS` and ORs the gate's :attr:`CommandGate.bits` into its own, so one word
and one :func:`describe` cover both.

Pure core: imports neither rclpy nor messages; the node feeds it plain numbers. Faults are kept
as a plain int in the 1 kHz path (IntFlag operators are many times slower than int ones: hw
rows ``intflag_round_us`` / ``int_round_us`` in bench/results.md, from bench/bench_hw.py);
:attr:`CommandGate.faults` gives the enum.
"""

from __future__ import annotations

import enum
import math
import threading
from typing import Any, Sequence

import numpy as np


class Fault(enum.IntFlag):
    """Why the valves are held neutral (several can hold at once)."""

    NONE = 0
    NO_COMMAND_YET = 1  #: no valve_command since start or reset_estop (WARN)
    COMMAND_STALE = 2  #: none for the watchdog timeout (50 ms) after one arrived
    COMMAND_INVALID = 4  #: wrong number of values, or NaN/inf in u
    MULTIPLE_PUBLISHERS = 8  #: more than one publisher on valve_command
    ESTOP = 16  #: estop latched until reset_estop


#: Every bit the gate uses; a node's own faults take the bits above (``enum.auto()`` after these).
GATE_BITS = int(Fault.NO_COMMAND_YET | Fault.COMMAND_STALE | Fault.COMMAND_INVALID | Fault.MULTIPLE_PUBLISHERS
                | Fault.ESTOP)
#: Faults that are errors (NO_COMMAND_YET is only a warning).
ERRORS = Fault(GATE_BITS & ~Fault.NO_COMMAND_YET)

# Plain-int copies for the 1 kHz path.
_NO_COMMAND_YET = int(Fault.NO_COMMAND_YET)
_COMMAND_STALE = int(Fault.COMMAND_STALE)
_COMMAND_INVALID = int(Fault.COMMAND_INVALID)
_MULTIPLE_PUBLISHERS = int(Fault.MULTIPLE_PUBLISHERS)
_ESTOP = int(Fault.ESTOP)

#: diagnostic_msgs/DiagnosticStatus levels.
OK, WARN, ERROR = 0, 1, 2


def describe(*flags: enum.Flag) -> str:
    """The active conditions as their names in lower case ("command_stale, estop"), or "ok".

    Takes any flag enums (the hw node passes its faults and its warnings), so every node words a
    condition the same way: by its enum name.
    """
    names = [m.name.lower() for f in flags for m in type(f) if m.value and m in f and m.name]
    return ", ".join(names) if names else "ok"


def headline(faults: int) -> str:
    """The start of a diagnostics message: what the valves get."""
    if faults & _ESTOP:
        return "ESTOP latched: valves neutral"
    return "valves neutral" if faults else "running"


def severity(faults: int, warnings: int = 0) -> int:
    """Diagnostic level: ERROR for any fault but NO_COMMAND_YET, WARN for that or a warning."""
    if faults & ~_NO_COMMAND_YET:
        return ERROR
    return WARN if faults or warnings else OK


class CommandGate:
    """Decides per tick what the valves get. Thread-safe: the loop calls :meth:`update`; the
    executor calls :meth:`estop`, :meth:`reset_estop` and :meth:`set_publisher_count`.

    :param n: number of valves.
    :param timeout: watchdog [s]: no valid command this long after one arrived is COMMAND_STALE.
    :raises ValueError: ``n`` < 1 or ``timeout`` not a positive finite number.
    """

    def __init__(self, n: int, timeout: float) -> None:
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        if not (timeout > 0 and math.isfinite(timeout)):
            raise ValueError(f"timeout must be > 0, got {timeout}")
        self.n = n
        self.timeout = timeout
        self._lock = threading.Lock()
        self._u = np.zeros(n)
        self._neutral = np.zeros(n)
        self._bits = _NO_COMMAND_YET
        self._last_cmd: float | None = None
        self._publishers = 0
        #: the latest :meth:`update` accepted a new valid command (the hw node sends a RUN frame
        #: only then, so a stalled loop sends nothing and the I/O module's watchdog acts)
        self.fresh = False
        self.commands = 0  #: valid commands accepted
        self.timeouts = 0  #: watchdog trips (COMMAND_STALE rising edges)
        self.invalid = 0  #: commands refused as COMMAND_INVALID
        self.estops = 0  #: estop() calls
        self.last_invalid = ""  #: why the latest refused command was refused
        #: at the latest watchdog trip: time from the last command to neutral [s] (NaN: no trip)
        self.last_trip_latency = float("nan")

    def update(self, now: float, u: Sequence[float] | None) -> np.ndarray:
        """Feed the newest command (None when nothing new) at time ``now`` [s].

        :returns: what the valves get: the latest valid command, or zeros while any fault holds
            (the gate's own array: read it, do not keep it).
        """
        with self._lock:
            self.fresh = False
            if u is not None:
                if len(u) != self.n:
                    self._refuse(f"{len(u)} values, expected {self.n}")
                elif not all(map(math.isfinite, u)):
                    self._refuse(f"NaN or inf in {list(u)}")
                else:
                    self._u[:] = u
                    self._last_cmd = now
                    self._bits &= ~(_COMMAND_INVALID | _NO_COMMAND_YET | _COMMAND_STALE)
                    self.commands += 1
                    self.fresh = True
            if (self._last_cmd is not None and not self._bits & _COMMAND_STALE
                    and now - self._last_cmd > self.timeout):
                self._bits |= _COMMAND_STALE
                self.timeouts += 1
                self.last_trip_latency = now - self._last_cmd
            return self._neutral if self._bits else self._u

    def _refuse(self, why: str) -> None:
        self._bits |= _COMMAND_INVALID
        self.invalid += 1
        self.last_invalid = f"invalid valve_command: {why}"

    def set_publisher_count(self, count: int) -> None:
        """Publishers on valve_command now (the node's graph query)."""
        with self._lock:
            self._publishers = count
            if count > 1:
                self._bits |= _MULTIPLE_PUBLISHERS
            else:
                self._bits &= ~_MULTIPLE_PUBLISHERS

    def estop(self) -> str:
        """Latch the estop: neutral from the next :meth:`update` on (the hw node also sends a
        neutral frame at once)."""
        with self._lock:
            self._bits |= _ESTOP
            self.estops += 1
        return "valves neutral, latched until reset_estop"

    def reset_estop(self) -> str:
        """Release the estop; the valves follow the next fresh valve_command, not an older one."""
        with self._lock:
            if not self._bits & _ESTOP:
                return "no estop was latched"
            self._bits = (self._bits & ~(_ESTOP | _COMMAND_STALE)) | _NO_COMMAND_YET
            self._last_cmd = None
            self._u[:] = 0.0
        return "estop cleared; valves follow the next fresh valve_command"

    @property
    def bits(self) -> int:
        """The active faults as a plain int (for a node that ORs them into its own)."""
        return self._bits

    @property
    def faults(self) -> Fault:
        """The active faults."""
        return Fault(self._bits)

    @property
    def estopped(self) -> bool:
        return bool(self._bits & _ESTOP)

    @property
    def publishers(self) -> int:
        return self._publishers

    def diagnostic_values(self, now: float) -> dict[str, Any]:
        """The gate's part of a node's /diagnostics values (the same keys in the sim and hw node;
        the node adds ``faults``, :func:`describe` of all its faults).

        :param now: the clock :meth:`update` gets [s].
        """
        with self._lock:
            last = self._last_cmd
            return {
                "estop": bool(self._bits & _ESTOP),
                "valve_command_publishers": self._publishers,
                "command_age_s": (now - last) if last is not None else -1.0,
                "commands": self.commands,
                "command_timeouts": self.timeouts,
                "command_invalid": self.invalid,
                "estops": self.estops,
                "last_trip_after_command_ms": self.last_trip_latency * 1e3,
            }

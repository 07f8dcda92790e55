"""Time stamps: builtin_interfaces/Time <-> integer nanoseconds, and the system-clock time of a
monotonic instant (:class:`StampClock`). Pure (duck-typed on the message)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def stamp_from_ns(ns: int) -> tuple[int, int]:
    """Split a time in ns into (sec, nanosec) for a builtin_interfaces/Time."""
    return ns // 1_000_000_000, ns % 1_000_000_000


def stamp_to_ns(stamp: Any) -> int:
    """builtin_interfaces/Time -> ns."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class StampClock:
    """System-clock time of a monotonic instant, for stamping setpoints with the time they refer to.

    The plan is sampled at the loop's monotonic tick time; reading ``time.time_ns()`` after the
    sampling would stamp it late whenever the thread loses the GIL in between. So the offset
    system - monotonic is measured from back-to-back reads (kept only when the pair was tight)
    and the stamp is the tick time plus that offset.

    The offset the stamps use moves by at most :attr:`SLEW_NS` per update towards the measured
    one: a measured offset jitters by up to half the read window (25 us), and taken as it is it
    would make the stamp differences of 2 ms ticks differ from the profile's time steps by up to
    2.5 % (2 x 25 us in 2 ms; a setpoint velocity step then looks faster than a_max allows).
    1 us per tick follows a clock that NTP slews (at most 500 ppm: 1 us per 2 ms tick); a step
    of the system clock beyond :attr:`STEP_NS` is taken at once.
    """

    #: Largest change of the offset per update [ns] while following a slewed clock.
    SLEW_NS = 1_000
    #: A measured offset this far off is a step of the system clock, taken at once [ns].
    STEP_NS = 1_000_000
    #: Widest back-to-back read pair whose offset is believed [ns].
    TIGHT_NS = 50_000

    def __init__(self, monotonic_ns: Callable[[], int] = time.monotonic_ns,
                 system_ns: Callable[[], int] = time.time_ns) -> None:
        self._mono = monotonic_ns
        self._wall = system_ns
        self.offset = system_ns() - monotonic_ns()
        self.update()

    def update(self) -> None:
        m1 = self._mono()
        wall = self._wall()
        m2 = self._mono()
        if m2 - m1 >= self.TIGHT_NS:
            return
        error = wall - (m1 + m2) // 2 - self.offset
        if abs(error) > self.STEP_NS:
            self.offset += error
        else:
            self.offset += max(-self.SLEW_NS, min(self.SLEW_NS, error))

    def system_ns(self, mono_ns: int) -> int:
        return mono_ns + self.offset

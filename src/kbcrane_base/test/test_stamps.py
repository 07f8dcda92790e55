"""StampClock: setpoint stamps whose differences are the profile's time steps."""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st

from kbcrane_base.stamps import StampClock, stamp_from_ns, stamp_to_ns


class _Clocks:
    """A monotonic and a system clock; each read of the system clock lands somewhere inside the
    read pair (jitter), and the system clock can be slewed or stepped."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        self.mono = 1_000_000_000
        self.offset = 1_700_000_000_000_000_000
        self.slew_ppm = 0.0

    def monotonic_ns(self) -> int:
        self.mono += self.rng.randint(0, 20_000)  # reads 0-20 us apart
        return self.mono

    def system_ns(self) -> int:
        self.mono += self.rng.randint(0, 20_000)
        return self.mono + self.offset

    def advance(self, ns: int) -> None:
        self.mono += ns
        self.offset += int(ns * self.slew_ppm * 1e-6)


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_stamp_steps_equal_tick_steps_despite_read_jitter(seed: int) -> None:
    clocks = _Clocks(seed)
    clock = StampClock(clocks.monotonic_ns, clocks.system_ns)
    ticks, stamps = [], []
    for _ in range(2000):
        clocks.advance(2_000_000)
        clock.update()
        tick = clocks.mono
        ticks.append(tick)
        stamps.append(clock.system_ns(tick))
    for i in range(1, len(ticks)):
        # at most the slew limit per update: 1 us in a 2 ms step (0.05 %), never the 25 us a
        # read pair can be off
        assert abs((stamps[i] - stamps[i - 1]) - (ticks[i] - ticks[i - 1])) <= StampClock.SLEW_NS


def test_a_slewed_clock_is_followed_and_a_step_taken_at_once() -> None:
    clocks = _Clocks(1)
    clocks.slew_ppm = 400.0  # below NTP's 500 ppm limit
    clock = StampClock(clocks.monotonic_ns, clocks.system_ns)
    for _ in range(5000):  # 10 s of 2 ms ticks: the clock slews 4 ms
        clocks.advance(2_000_000)
        clock.update()
    assert abs(clock.system_ns(clocks.mono) - (clocks.mono + clocks.offset)) < 100_000
    clocks.offset += 3_600_000_000_000  # the system clock steps by an hour
    clocks.advance(2_000_000)
    clock.update()
    assert abs(clock.system_ns(clocks.mono) - (clocks.mono + clocks.offset)) < 100_000


def test_stamp_round_trip() -> None:
    ns = 1_765_000_000_123_456_789
    sec, nsec = stamp_from_ns(ns)

    class _T:
        pass

    t = _T()
    t.sec, t.nanosec = sec, nsec
    assert stamp_to_ns(t) == ns and 0 <= nsec < 1_000_000_000

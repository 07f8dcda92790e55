"""PeriodicLoop and LoopStats: deadlines, skipping after a stall, error survival, statistics."""

from __future__ import annotations

import sys
import threading
import time

import pytest

from kbcrane_base.realtime import LoopStats, PeriodicLoop, apply_realtime


def test_stats_percentiles_and_overruns():
    stats = LoopStats(window=8, overrun_s=0.002)
    for period_ms in [1, 1, 1, 1, 1, 1, 1, 5]:
        stats.record(period_ms * 1_000_000, 100_000)
    snap = stats.snapshot()
    assert snap.ticks == 8
    assert snap.overruns == 1
    assert snap.period_max == pytest.approx(0.005)
    assert snap.period_p50 == pytest.approx(0.001)
    assert snap.rate_hz == pytest.approx(8 / 0.012)
    assert snap.max_gap == pytest.approx(0.005)


def test_stats_ring_keeps_only_the_window_but_counts_since_start():
    stats = LoopStats(window=4)
    for _ in range(4):
        stats.record(10_000_000, 0)  # 10 ms: all overruns
    for _ in range(4):
        stats.record(1_000_000, 0)
    snap = stats.snapshot()
    assert snap.period_max == pytest.approx(0.001)  # window forgot the old ones
    assert snap.overruns == 4 and snap.ticks == 8  # counters did not
    assert snap.max_gap == pytest.approx(0.010)


def test_empty_stats():
    snap = LoopStats().snapshot()
    assert snap.ticks == 0 and snap.rate_hz == 0.0


def test_loop_ticks_at_its_period_and_stops():
    ticks: list[int] = []
    loop = PeriodicLoop(0.002, ticks.append, name="t")
    loop.start()
    time.sleep(0.3)
    loop.stop()
    assert not loop.running
    n = len(ticks)
    assert 60 <= n <= 160, n  # 150 expected; wide bounds: this checks function, not timing
    assert all(b > a for a, b in zip(ticks, ticks[1:]))


def test_loop_skips_missed_deadlines_instead_of_bursting():
    ticks: list[int] = []

    def tick(now_ns: int) -> None:
        ticks.append(now_ns)
        if len(ticks) == 5:
            time.sleep(0.05)  # a 50 ms stall = 25 missed periods

    loop = PeriodicLoop(0.002, tick)
    loop.start()
    time.sleep(0.2)
    loop.stop()
    after_stall = [b - a for a, b in zip(ticks[4:], ticks[5:])][:4]
    # The tick after the stall comes at the next grid point, then normal periods: no burst of
    # back-to-back catch-up ticks.
    assert after_stall[0] >= 0.049e9
    assert all(gap > 0.0012e9 for gap in after_stall[1:]), after_stall
    assert loop.stats.overruns >= 1


def test_loop_survives_exceptions_and_reports_them():
    errors: list[BaseException] = []
    count = {"n": 0}
    done = threading.Event()

    def tick(_now: int) -> None:
        count["n"] += 1
        if count["n"] == 3:
            raise RuntimeError("boom")
        if count["n"] > 10:
            done.set()

    loop = PeriodicLoop(0.001, tick, on_error=errors.append)
    loop.start()
    assert done.wait(2.0)
    loop.stop()
    assert loop.stats.errors == 1
    assert isinstance(errors[0], RuntimeError)


def test_bad_period_is_refused():
    with pytest.raises(ValueError, match="period_s"):
        PeriodicLoop(0.0, lambda _n: None)


def test_realtime_request_reports_instead_of_raising():
    status = apply_realtime(0, -1)
    assert "normal scheduling" in status
    status = apply_realtime(99, 0)  # may be refused without CAP_SYS_NICE: reported either way
    assert "SCHED_FIFO 99" in status or "SCHED_FIFO priority 99" in status


def test_loop_start_lowers_the_gil_switch_interval_to_half_a_period_and_never_raises_it():
    old = sys.getswitchinterval()
    try:
        sys.setswitchinterval(0.005)
        loop = PeriodicLoop(0.001, lambda _t: None, name="gil")
        loop.start()
        loop.stop()
        assert sys.getswitchinterval() == pytest.approx(0.0005, rel=0.05)
        sys.setswitchinterval(0.0001)
        slow = PeriodicLoop(0.01, lambda _t: None, name="gil_slow")
        slow.start()
        slow.stop()
        assert sys.getswitchinterval() == pytest.approx(0.0001, rel=0.05)
    finally:
        sys.setswitchinterval(old)


def test_freeze_long_lived_takes_the_heap_out_of_the_collectors_walk() -> None:
    """What the nodes, the CAN emulator and kbcrane identify call at start: every object there is
    goes to the permanent generation, so a full collection right after walks none of them."""
    import gc

    from kbcrane_base.realtime import freeze_long_lived

    before = gc.get_freeze_count()
    kept = [[i] for i in range(10_000)]  # tracked containers
    try:
        freeze_long_lived()
        assert gc.get_freeze_count() >= before + len(kept)
        assert all(gc.is_tracked(x) for x in kept[:10])
        assert len(gc.get_objects(generation=2)) < len(kept)  # the oldest generation it walks is all but empty
    finally:
        gc.unfreeze()

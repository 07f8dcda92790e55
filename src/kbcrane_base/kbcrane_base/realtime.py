"""A periodic loop on a dedicated thread, on absolute deadlines, with timing statistics.

Why not an rclpy timer: Python timers and executors are costly (rclpy issues 520, 1389, 1452)
and a timer shares its thread with every other callback of the node; a dedicated thread that
sleeps to absolute deadlines keeps the period even when services or parameter changes run,
and its period jitters less than a timer's (figures: docs/measurements.md, 'Loop timing: rclpy
timer against a deadline loop').

The GIL: another thread of the process (the executor, a service) holding the GIL when the loop
wakes keeps it until it blocks or until Python's switch interval asks it to let go, 5 ms by
default, five periods. :class:`PeriodicLoop` sets the process's switch interval to half its period
(never longer than it was): with it the controller takes a new state on more of its ticks
(figures: docs/measurements.md, 'The GIL switch interval of the loop thread').

Garbage collection: a full collection walks every object of the process and holds the GIL
meanwhile; :func:`freeze_long_lived` takes what a process built at start out of that walk.

This module imports no rclpy: nodes and the CAN emulator share it.
"""

from __future__ import annotations

import gc
import os
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

_NS = 1_000_000_000


def freeze_long_lived() -> None:
    """Collect, then move every object the process has to the collector's permanent generation.

    Call it once at start, after building what lives as long as the process (modules, node,
    buffers): a full collection then walks only what was made after it, not the whole heap, so
    it does not pause a 1 kHz loop for longer than a watchdog's timeout (a full walk of a node
    process: tens of ms, and more under load; docs ros-from-pypi, docs/measurements.md 'Pauses
    of the test process').
    """
    gc.collect()
    gc.freeze()


@dataclass(frozen=True)
class LoopTiming:
    """A snapshot of loop timing over the statistics window.

    Periods and compute times in seconds; ``rate_hz`` over the window.
    """

    ticks: int  #: ticks since start
    rate_hz: float
    period_p50: float
    period_p99: float
    period_max: float
    compute_p50: float
    compute_max: float
    overruns: int  #: periods longer than the overrun threshold, since start
    max_gap: float  #: longest period since start [s]
    errors: int  #: exceptions raised by the tick function, since start

    def as_dict(self) -> dict[str, float]:
        """Flat dict for diagnostics and benchmarks (times in ms)."""
        return {
            "ticks": float(self.ticks),
            "rate_hz": self.rate_hz,
            "period_p50_ms": self.period_p50 * 1e3,
            "period_p99_ms": self.period_p99 * 1e3,
            "period_max_ms": self.period_max * 1e3,
            "compute_p50_ms": self.compute_p50 * 1e3,
            "compute_max_ms": self.compute_max * 1e3,
            "overruns": float(self.overruns),
            "max_gap_ms": self.max_gap * 1e3,
            "errors": float(self.errors),
        }


class LoopStats:
    """Fixed-size ring of the latest periods and compute times (no unbounded history)."""

    def __init__(self, window: int = 4096, overrun_s: float = 0.002) -> None:
        self._periods = np.zeros(window, dtype=np.int64)
        self._compute = np.zeros(window, dtype=np.int64)
        self._window = window
        self._overrun_ns = int(overrun_s * _NS)
        self._i = 0
        self._count = 0
        self.ticks = 0
        self.overruns = 0
        self.max_gap_ns = 0
        self.errors = 0
        self._lock = threading.Lock()

    def record(self, period_ns: int, compute_ns: int) -> None:
        """Record one tick: its period (time since the previous tick start) and compute time."""
        i = self._i
        self._periods[i] = period_ns
        self._compute[i] = compute_ns
        self._i = (i + 1) % self._window
        if self._count < self._window:
            self._count += 1
        self.ticks += 1
        if period_ns > self._overrun_ns:
            self.overruns += 1
        if period_ns > self.max_gap_ns:
            self.max_gap_ns = period_ns

    def snapshot(self) -> LoopTiming:
        """Percentiles over the window; counters since start."""
        n = self._count
        if n == 0:
            return LoopTiming(self.ticks, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self.overruns, 0.0, self.errors)
        periods = self._periods[:n].copy() if n < self._window else self._periods.copy()
        compute = self._compute[:n].copy() if n < self._window else self._compute.copy()
        p50, p99 = np.percentile(periods, [50, 99])
        total = periods.sum()
        return LoopTiming(
            ticks=self.ticks,
            rate_hz=float(n * _NS / total) if total > 0 else 0.0,
            period_p50=float(p50) / _NS,
            period_p99=float(p99) / _NS,
            period_max=float(periods.max()) / _NS,
            compute_p50=float(np.percentile(compute, 50)) / _NS,
            compute_max=float(compute.max()) / _NS,
            overruns=self.overruns,
            max_gap=self.max_gap_ns / _NS,
            errors=self.errors,
        )


def apply_realtime(priority: int, cpu: int) -> str:
    """Apply SCHED_FIFO ``priority`` (0 = leave) and CPU affinity (-1 = leave) to this thread.

    :returns: a human-readable status for diagnostics; never raises (refusal is reported,
        the loop still runs under the normal scheduler).
    """
    notes = []
    if cpu >= 0:
        try:
            os.sched_setaffinity(0, {cpu})
            notes.append(f"pinned to CPU {cpu}")
        except (OSError, ValueError) as exc:
            notes.append(f"affinity to CPU {cpu} refused: {exc}")
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            notes.append(f"SCHED_FIFO priority {priority}")
        except (OSError, ValueError) as exc:
            notes.append(f"SCHED_FIFO {priority} refused: {exc}")
    return "; ".join(notes) if notes else "normal scheduling (rt_priority 0, no affinity)"


class PeriodicLoop:
    """Call ``tick(now_ns)`` every ``period_s`` on a dedicated thread, on absolute deadlines.

    ``now_ns`` is ``time.monotonic_ns()`` at the start of the tick. A tick that ends after
    the next deadline makes the loop skip the missed deadlines (no burst of catch-up ticks,
    which would flood the outputs after a stall); the skip shows as an overrun.
    An exception in ``tick`` is counted and passed to ``on_error`` (default: ignored after
    counting) and the loop goes on: the tick function must leave outputs safe itself.
    """

    def __init__(
        self,
        period_s: float,
        tick: Callable[[int], None],
        name: str = "loop",
        rt_priority: int = 0,
        cpu: int = -1,
        overrun_s: float = 0.002,
        on_error: Callable[[BaseException], None] | None = None,
        window: int = 4096,
    ) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0, got {period_s}")
        self.period_ns = int(round(period_s * _NS))
        self._tick = tick
        self._name = name
        self._rt_priority = rt_priority
        self._cpu = cpu
        self._on_error = on_error
        self.stats = LoopStats(window=window, overrun_s=overrun_s)
        self.rt_status = "not started"
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start the thread (daemon, so a dying process is never held up by it), with the
        process's GIL switch interval at most half a period (see the module docstring)."""
        if self._thread is not None:
            return
        sys.setswitchinterval(min(sys.getswitchinterval(), self.period_ns / _NS / 2))
        self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 1.0) -> None:
        """Ask the loop to end and wait up to ``timeout`` seconds for it."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _run(self) -> None:
        self.rt_status = apply_realtime(self._rt_priority, self._cpu)
        period = self.period_ns
        mono = time.monotonic_ns
        sleep = time.sleep
        stats = self.stats
        deadline = mono()
        last_start = deadline
        first = True
        while not self._stop.is_set():
            start = mono()
            try:
                self._tick(start)
            except BaseException as exc:  # noqa: BLE001 - the loop must survive; outputs stay safe
                stats.errors += 1
                if self._on_error is not None:
                    self._on_error(exc)
            end = mono()
            if not first:
                stats.record(start - last_start, end - start)
            first = False
            last_start = start
            deadline += period
            if end >= deadline:
                # Late: skip the missed deadlines instead of bursting.
                deadline = end + period - (end - deadline) % period
            remaining = deadline - mono()
            if remaining > 0:
                sleep(remaining / _NS)

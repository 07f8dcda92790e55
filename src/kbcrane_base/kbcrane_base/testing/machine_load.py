"""What the machine did while a timing-sensitive test ran: CPU time by kind (user, system,
idle, steal) and the processes that took the most of it, from ``/proc`` at the start and the
end. A test whose graph may starve on a loaded machine puts this in its failure message, so
that a failure says whether the graph or something beside it had the CPU.

The kinds are the kernel's tick samples, which a 1 kHz loop's short bursts can fall between or
on (README, 'Limits and known gaps', the CAN path); a process's own time is scaled to the scheduler's exact runtime, so the per-process figures
and their sum are the ones to read for the graph, the kinds for steal and iowait."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

_PROC = Path("/proc")
#: Fields of the ``cpu`` line of /proc/stat, in order (proc(5)).
_CPU_FIELDS = ("user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal")


def _cpu_ticks(proc: Path = _PROC) -> dict[str, int]:
    """The summed ``cpu`` line of /proc/stat [clock ticks], by field name."""
    line = (proc / "stat").read_text().splitlines()[0].split()
    return {name: int(v) for name, v in zip(_CPU_FIELDS, line[1:], strict=False)}


def _process_ticks(proc: Path = _PROC) -> dict[int, tuple[str, int]]:
    """Per process: its command name and its user + system time [clock ticks]."""
    out: dict[int, tuple[str, int]] = {}
    for d in proc.iterdir():
        if not d.name.isdigit():
            continue
        try:
            raw = (d / "stat").read_text()
        except OSError:  # ended meanwhile
            continue
        # comm is in parentheses and may hold spaces; the fields after it are space-separated
        name = raw[raw.index("(") + 1 : raw.rindex(")")]
        rest = raw[raw.rindex(")") + 2 :].split()
        out[int(d.name)] = (name, int(rest[11]) + int(rest[12]))  # utime, stime (fields 14, 15)
    return out


@dataclass
class MachineLoad:
    """Start with :meth:`start`; :meth:`report` gives the CPU use since then, in cores."""

    proc: Path = _PROC
    _t0: float = 0.0
    _cpu0: dict[str, int] = field(default_factory=dict)
    _procs0: dict[int, tuple[str, int]] = field(default_factory=dict)

    def start(self) -> MachineLoad:
        self._t0 = time.monotonic()
        self._cpu0 = _cpu_ticks(self.proc)
        self._procs0 = _process_ticks(self.proc)
        return self

    def report(self, top: int = 8) -> str:
        """One paragraph: the machine's CPU by kind and the ``top`` processes by CPU over the
        span [cores = CPU seconds per second], and the load average now. A process that ended
        within the span is in the kinds but not in the list (/proc no longer has it)."""
        hz = os.sysconf("SC_CLK_TCK")
        span = max(time.monotonic() - self._t0, 1e-9)
        cpu1 = _cpu_ticks(self.proc)
        kinds = ", ".join(f"{k} {(cpu1[k] - self._cpu0.get(k, 0)) / hz / span:.2f}" for k in _CPU_FIELDS if k in cpu1)
        used = []
        for pid, (name, ticks) in _process_ticks(self.proc).items():
            before = self._procs0.get(pid)
            delta = ticks - (before[1] if before and before[0] == name else 0)
            if delta > 0:
                used.append((delta, pid, name))
        used.sort(reverse=True)
        procs = ", ".join(f"{name}[{pid}] {d / hz / span:.2f}" for d, pid, name in used[:top])
        total = sum(d for d, _, _ in used) / hz / span
        load = (self.proc / "loadavg").read_text().split()[:3]
        return (f"machine over {span:.1f} s, in cores of {os.cpu_count()}: {kinds}; "
                f"processes still running {total:.2f} together, the top ones: {procs}; load average {' '.join(load)}")

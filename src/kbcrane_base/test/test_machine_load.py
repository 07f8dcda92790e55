"""kbcrane_base.testing.machine_load: CPU by kind and by process, from /proc."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time

from kbcrane_base.testing.machine_load import MachineLoad


def test_the_cpu_kinds_add_up_to_the_machines_cores():
    load = MachineLoad().start()
    time.sleep(1.0)
    report = load.report()
    kinds = dict(re.findall(r"(user|nice|system|idle|iowait|irq|softirq|steal) (\d+\.\d\d)", report))
    assert set(kinds) == {"user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal"}, report
    # every core's time is in one of the kinds (clock ticks of 10 ms: 1 s holds 100 of them)
    assert abs(sum(float(v) for v in kinds.values()) - os.cpu_count()) < 0.1 * os.cpu_count(), report
    assert "load average" in report, report


def test_a_busy_process_is_counted_by_its_cpu_since_the_start():
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.3)  # CPU taken before the start is not counted
        load = MachineLoad().start()
        time.sleep(1.0)
        report = load.report()
    finally:
        busy.kill()
        busy.wait(5)
    m = re.search(rf"python[^,]*\[{busy.pid}\] (\d+\.\d\d)", report)
    assert m, report
    # one thread: at most one core; at least a fifth of one even beside a busy test machine
    assert 0.2 <= float(m.group(1)) <= 1.1, report

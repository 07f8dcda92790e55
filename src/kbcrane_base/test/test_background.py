"""kbcrane_base.background: a background observer's priorities and its session of its own.

Each case runs in a child process: an unprivileged process cannot switch back from SCHED_IDLE,
and the session cases need a process that does or does not lead its session."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

HAS_AUTOGROUP = os.path.exists("/proc/self/autogroup")

_APPLY = textwrap.dedent("""
    import os, threading
    from kbcrane_base.background import apply_background
    gate = threading.Event()
    early = threading.Thread(target=gate.wait, daemon=True)  # started before: must be moved too
    early.start()
    print(apply_background(19))
    late = []
    t = threading.Thread(target=lambda: late.append((os.sched_getscheduler(0), os.getpriority(os.PRIO_PROCESS, 0))))
    t.start(); t.join()
    seen = set()
    for x in (int(x) for x in os.listdir('/proc/self/task')):
        try:
            seen.add((os.sched_getscheduler(x), os.getpriority(os.PRIO_PROCESS, x)))
        except ProcessLookupError:
            pass  # the late thread, ended since the listing
    print(sorted(seen), late)
    print(open('/proc/self/autogroup').read().strip() if os.path.exists('/proc/self/autogroup') else 'none')
    gate.set(); early.join()
""")


def _run(code: str, own_session: bool, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          start_new_session=own_session, **kw)


def test_every_thread_idle_and_nice_19_and_its_own_sessions_autogroup():
    out = _run(_APPLY, own_session=True)
    assert out.returncode == 0, out.stderr
    status, threads, autogroup = out.stdout.splitlines()
    assert status.startswith("SCHED_IDLE, nice 19 ("), status
    want = (os.SCHED_IDLE, 19)
    assert threads == f"[{want}] [{want}]"
    if HAS_AUTOGROUP:
        assert "its session's autogroup at nice 19" in status
        assert autogroup.endswith("nice 19"), autogroup


@pytest.mark.skipif(not HAS_AUTOGROUP, reason="kernel without autogroups")
def test_a_shared_sessions_autogroup_is_left_alone():
    """Lowering a shared session's group would lower every process of the terminal or script
    it was started from (the nodes too): only the threads are lowered, and it says so."""
    with open("/proc/self/autogroup") as f:
        before = f.read().strip()
    out = _run(_APPLY, own_session=False)
    assert out.returncode == 0, out.stderr
    status, _, autogroup = out.stdout.splitlines()
    assert "sharing a session's autogroup" in status
    assert autogroup == before


_RERUN = textwrap.dedent("""
    import os, sys, threading, signal, time
    from kbcrane_base.background import OWN_SESSION_ENV, leads_own_session, rerun_in_own_session
    if os.environ.get(OWN_SESSION_ENV):
        stop = threading.Event()
        signal.signal(signal.SIGINT, lambda *_: stop.set())
        print('child', leads_own_session(), flush=True)
        stop.wait(20)
        sys.exit(3 if stop.is_set() else 4)
    interrupt = threading.Event()
    threading.Timer(1.0, interrupt.set).start()  # the command line's Ctrl-C
    rc = rerun_in_own_session([sys.executable, '-c', sys.argv[1]], interrupt)
    print('parent', leads_own_session(), rc, flush=True)
""")


@pytest.mark.skipif(not HAS_AUTOGROUP, reason="kernel without autogroups: nothing to rerun")
def test_rerun_in_own_session_passes_the_interrupt_and_the_exit_code():
    out = subprocess.run([sys.executable, "-c", _RERUN, _RERUN], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == ["child True", "parent False 3"]


def test_no_rerun_when_leading_its_own_session():
    code = ("import sys, threading; from kbcrane_base.background import rerun_in_own_session; "
            "print(rerun_in_own_session([sys.executable, '-c', 'raise SystemExit(9)'], threading.Event()))")
    out = _run(code, own_session=True)
    assert out.stdout.strip() == "None", out.stderr


_ORPHAN = textwrap.dedent("""
    import os, sys, threading, time
    from kbcrane_base.background import OWN_SESSION_ENV, rerun_in_own_session
    if os.environ.get(OWN_SESSION_ENV):
        rerun_in_own_session([], threading.Event())  # the child's side: end with the parent
        print(os.getpid(), flush=True)
        time.sleep(60)
        sys.exit(0)
    rerun_in_own_session([sys.executable, '-c', sys.argv[1]], threading.Event())
""")


@pytest.mark.skipif(not HAS_AUTOGROUP, reason="kernel without autogroups: nothing to rerun")
def test_the_child_ends_when_its_parent_is_killed():
    """A SIGKILL of the waiting parent (no chance to pass anything on) still ends the child."""
    import signal
    import time

    parent = subprocess.Popen([sys.executable, "-c", _ORPHAN, _ORPHAN], stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(10)
        end = time.monotonic() + 10
        while time.monotonic() < end:
            try:
                os.kill(child, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            os.kill(child, signal.SIGKILL)
            pytest.fail("the child outlived its killed parent")
    finally:
        if parent.poll() is None:
            parent.kill()

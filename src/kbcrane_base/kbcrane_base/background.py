"""Run a process as a background observer of the 1 kHz loops (``kbcrane view``): it waits for
them, they never wait for it.

Why more than ``nice 19``: with the kernel's autogroups (``/proc/sys/kernel/sched_autogroup_enabled``,
on by default on Ubuntu) every session (a terminal, a script started with ``setsid``, each
process a launcher starts in a session of its own) is one scheduling group, the groups share
the CPUs as equals, and a nice value or SCHED_IDLE counts only against processes of the same
session (sched(7)). A view started from another terminal than the nodes gets the CPU like a
node whatever its nice value: measured on the sim graph, a busy SCHED_IDLE process in a session
of its own cost the controller as much as one at nice 0 (bench/results.md, 'Live view'). So the
observer takes a session of its own (:func:`rerun_in_own_session`) and lowers that session's group to nice 19
(``/proc/self/autogroup``) besides its threads' own priority (:func:`apply_background`), and
cuts its work into short pieces (:func:`yield_cpu`).

Imports no rclpy.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import threading
import time
from collections.abc import Sequence

#: Set (to the waiting parent's PID) in the child that :func:`rerun_in_own_session` starts, so it
#: does not start another and ends with its parent.
OWN_SESSION_ENV = "KBCRANE_OWN_SESSION"

AUTOGROUP = "/proc/self/autogroup"


def leads_own_session() -> bool:
    """True when this process is its session's leader (so the session's autogroup is its own,
    shared only with the processes it starts)."""
    return os.getsid(0) == os.getpid()


def _own_threads() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:  # no /proc: this thread only
        return [0]


def apply_background(nice: int = 19) -> str:
    """Lower this process to a background observer: every thread (and every thread it starts
    later, which inherits it) at SCHED_IDLE and niceness ``nice``, and, when the process leads
    its own session, the session's autogroup at ``nice`` too (module docstring).

    SCHED_IDLE: within its group the thread runs only when nothing else there wants the CPU
    (sched(7)). An unprivileged process may switch to it and to a higher nice value (never back).

    :returns: a human-readable status; never raises (a refusal is reported, the process runs on).
    """
    tids = _own_threads()
    notes = [f"SCHED_IDLE, nice {nice} ({len(tids)} threads)"]
    refused = []
    for tid in tids:
        try:
            os.setpriority(os.PRIO_PROCESS, tid, max(nice, os.getpriority(os.PRIO_PROCESS, tid)))
            os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0))
        except ProcessLookupError:
            continue  # the thread ended since the listing: nothing to lower
        except (OSError, AttributeError) as exc:
            refused.append(f"thread {tid}: {exc}")
    if os.path.exists(AUTOGROUP):
        if leads_own_session():
            try:
                with open(AUTOGROUP, "w") as f:
                    f.write(str(nice))
                notes.append(f"its session's autogroup at nice {nice}")
            except OSError as exc:
                refused.append(f"autogroup nice {nice}: {exc}")
        else:
            notes.append("sharing a session's autogroup: weighs like the session's other processes")
    return "; ".join(refused) if refused else ", ".join(notes)


def _end_with(parent: int) -> None:
    """In the child: be sent SIGTERM when the waiting parent ends, however it ends (a SIGKILL
    of it would otherwise leave the child running, out of the terminal's reach)."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # it ended before the request took effect
        os.kill(os.getpid(), signal.SIGTERM)


def yield_cpu() -> None:
    """Between the pieces of an observer's periodic work (each well under a millisecond of CPU):
    a woken thread of a node that waits for this CPU gets it now rather than after the whole
    piece of work. Measured on the sim graph: the view's frame in one go (at 9 % of a core and
    30 Hz, about 3 ms of CPU each) doubled the controller's overruns even at SCHED_IDLE in a lowered session, cut into pieces it
    left them as they were (bench/results.md, 'Live view')."""
    os.sched_yield()


def rerun_in_own_session(argv: Sequence[str], interrupt: threading.Event, grace_s: float = 10.0) -> int | None:
    """Run ``argv`` (this same command) again as a child in a session of its own and wait for it,
    when this process shares its session and the kernel groups by session.

    :param argv: the command line to run (``sys.orig_argv`` of a console script).
    :param interrupt: the command line's Ctrl-C / SIGTERM event; passed on to the child as
        SIGINT (the child no longer hears the terminal); a hang-up of this process too. A child
        still running ``grace_s`` after that is killed.
    :returns: the child's exit code (128 + N when signal N ended it); None when there is nothing
        to do (this process leads its own session, is such a child already, or the kernel has no
        autogroups): go on in this process.
    """
    parent = os.environ.get(OWN_SESSION_ENV)
    if parent:
        _end_with(int(parent))
        return None
    if leads_own_session() or not os.path.exists(AUTOGROUP):
        return None
    child = subprocess.Popen(list(argv), start_new_session=True, env={**os.environ, OWN_SESSION_ENV: str(os.getpid())})
    old_hup = signal.signal(signal.SIGHUP, lambda *_: interrupt.set())
    deadline = None
    try:
        while True:
            try:
                rc = child.wait(timeout=0.1)
                return rc if rc >= 0 else 128 - rc
            except subprocess.TimeoutExpired:
                pass
            if interrupt.is_set() and deadline is None:
                child.send_signal(signal.SIGINT)
                deadline = time.monotonic() + grace_s
            elif deadline is not None and time.monotonic() > deadline:
                child.kill()
                deadline = math.inf  # killed once; the wait above reaps it
    except BaseException:  # a second Ctrl-C (KeyboardInterrupt): the child must not outlive us
        child.kill()
        child.wait()
        raise
    finally:
        signal.signal(signal.SIGHUP, old_hup)

"""``kbcrane move``, ``stop``, ``estop``, ``reset-estop`` and ``status``: goals and the graph's state."""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Callable
from typing import Any

from kbcrane_base.command import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_TIMEOUT, EXIT_UNREACHABLE, Command
from kbcrane_cli.common import crane_client, print_error
from kbcrane_path.waypoints_file import add_goal_arguments, load_goal


class _Progress:
    """Progress lines on stderr: one rewritten line on a terminal, else a line per change."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self._last_key: tuple[int, int] | None = None
        self._drawn = False

    def __call__(self, info: Any) -> None:
        if self.quiet:
            return
        pct = f" ({100 * info.elapsed / info.planned:.0f}%)" if info.planned > 0 else ""
        line = f"progress {info.describe(with_message=False)}{pct}" + (f": {info.message}" if info.message else "")
        if self.tty:
            sys.stderr.write("\r\x1b[K" + line)
            sys.stderr.flush()
            self._drawn = True
        elif (info.state, info.segment) != self._last_key:
            print(line, file=sys.stderr, flush=True)
        self._last_key = (info.state, info.segment)

    def end(self) -> None:
        if self._drawn:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self._drawn = False


def cmd_move(args: argparse.Namespace, interrupt: threading.Event) -> int:
    from kbcrane_cli.client import Interrupted, WaitTimeout

    goal = load_goal(args)
    waypoints, speed = [list(w) for w in goal.waypoints], goal.speed_scale
    with crane_client(args, interrupt) as crane:
        res = crane.move(waypoints, speed)
        if not res.accepted:
            print(f"rejected goal_id={res.goal_id}: {res.message}", flush=True)
            return EXIT_FAILED
        print(
            f"accepted goal_id={res.goal_id} duration={res.duration:.3f} waypoints={len(waypoints)}"
            + (f": {res.message}" if res.message else ""),
            flush=True,
        )
        if args.no_wait:
            return EXIT_OK
        limit = args.wait_timeout if args.wait_timeout is not None else 2.0 * res.duration + 10.0
        progress = _Progress(args.quiet)
        try:
            final = crane.wait_done(res.goal_id, timeout=limit, on_progress=progress)
        except Interrupted:
            progress.end()
            interrupt.clear()
            print(f"interrupted: stopping goal {res.goal_id}", file=sys.stderr, flush=True)
            try:
                stop = crane.stop(timeout=min(args.timeout, 2.0))
                print(f"stop success={str(stop.success).lower()}: {stop.message}", file=sys.stderr, flush=True)
            except Exception as exc:  # noqa: BLE001 - report, still exit 130
                print_error(f"stop failed: {exc}")
            return EXIT_INTERRUPTED
        except WaitTimeout as exc:
            progress.end()
            print_error(f"{exc}; the goal keeps running (kbcrane stop stops it)")
            return EXIT_TIMEOUT
        progress.end()
        word = "PREEMPTED" if final.preempted_by else final.state_name
        print(
            f"{word} goal_id={final.goal_id} elapsed={final.elapsed:.3f} planned={final.planned:.3f}"
            + (f" preempted_by={final.preempted_by}" if final.preempted_by else "")
            + (f": {final.message}" if final.message else ""),
            flush=True,
        )
        return EXIT_OK if final.done else EXIT_FAILED


def _trigger_command(name: str) -> Callable[[argparse.Namespace, threading.Event], int]:
    def run(args: argparse.Namespace, interrupt: threading.Event) -> int:
        with crane_client(args, interrupt) as crane:
            res = getattr(crane, name)()
        print(f"{name} success={str(res.success).lower()}" + (f": {res.message}" if res.message else ""), flush=True)
        return EXIT_OK if res.success else EXIT_FAILED

    return run


_LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


def _level(raw: Any) -> int:
    return raw[0] if isinstance(raw, (bytes, bytearray)) and raw else int(raw or 0)


def cmd_status(args: argparse.Namespace, interrupt: threading.Event) -> int:
    from diagnostic_msgs.msg import DiagnosticArray

    from kbcrane_base.qos import LISTEN_QOS

    with crane_client(args, interrupt) as crane:
        diags: dict[str, Any] = {}

        def on_diag(msg: Any) -> None:
            for s in msg.status:
                diags[s.name] = s

        crane.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, LISTEN_QOS)
        status = crane.latest_status(timeout=args.timeout)
        if status is None:
            print_error(f"no path_status on {crane.namespace}/path_status within {args.timeout:g} s: is the graph running?")
            return EXIT_UNREACHABLE
        # Every node publishes /diagnostics at 1 Hz: after the first array, listen one period
        # more to hear every node; give up on diagnostics after two windows of silence.
        crane.spin_until(lambda: bool(diags), min(args.timeout, 2 * args.diag_window))
        if diags:
            crane.spin_for(args.diag_window)
    print(
        f"path_status state={status.state_name} goal_id={status.goal_id} segment={status.segment}"
        f" segment_count={status.segment_count} elapsed={status.elapsed:.3f} planned={status.planned:.3f}"
        + (f": {status.message}" if status.message else ""),
        flush=True,
    )
    if not diags:
        print(f"diagnostics none within {min(args.timeout, 2 * args.diag_window):g} s", flush=True)
    for name in sorted(diags):
        s = diags[name]
        values = " ".join(f"{kv.key}={kv.value}" for kv in s.values)
        print(
            f"diagnostics {_LEVELS.get(_level(s.level), _level(s.level)):5s} {name}: {s.message}"
            + (f" ({values})" if values else ""),
            flush=True,
        )
    return EXIT_OK


def _args_move(p: argparse.ArgumentParser) -> None:
    add_goal_arguments(p)
    p.add_argument("--no-wait", action="store_true", help="return once the goal is accepted")
    p.add_argument(
        "--wait-timeout",
        type=float,
        default=None,
        help="seconds to wait for the goal to finish (default 2 x planned + 10)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")


def _args_none(p: argparse.ArgumentParser) -> None:
    pass


def _args_status(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--diag-window",
        type=float,
        default=1.1,
        help="seconds to keep collecting /diagnostics after the first array (1 Hz per node)",
    )



MOVE = Command("move through waypoints (inline or --file), wait and show progress", _args_move, cmd_move)
STOP = Command("controlled stop of the current goal (path node)", _args_none, _trigger_command("stop"))
STATUS = Command("latest path_status and a /diagnostics summary", _args_status, cmd_status)
ESTOP = Command("emergency stop (sim or hw node)", _args_none, _trigger_command("estop"))
RESET_ESTOP = Command("clear the emergency stop", _args_none, _trigger_command("reset_estop"))

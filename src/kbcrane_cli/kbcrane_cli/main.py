"""``kbcrane``: the command line of the kbcrane graph (it stands in for ``ros2 service call``,
``ros2 topic echo`` and ``ros2 bag record``, which PyPI does not provide).

Subcommands (names relative to ``--ns``, default ``$KBCRANE_NS`` or ``/kbcrane``)::

    kbcrane move 0.5,1.5,1.4 -0.5,1.6,1.3 [--speed-scale S] [--no-wait] [--wait-timeout S]
    kbcrane move --file waypoints.yaml|waypoints.csv
    kbcrane stop | estop | reset-estop
    kbcrane status
    kbcrane echo state|setpoint|command|status [--count N] [--rate HZ]
    kbcrane record OUT.mcap [--duration S]
    kbcrane plot RUN.mcap [--out DIR] [--window moving|all] [--tool-point MODULE:FUNC]
    kbcrane plan --from X,Y,Z 0.5,1.5,1.4 ... | --file F [--params FILE] [--json]   (offline)
    kbcrane param list|get|set control|path|sim|hw|NODE [NAME ...] [NAME=VALUE ...] [--file F]
    kbcrane tune ...        (from kbcrane_control)

Every subcommand, this package's own too, is an entry point of the group ``kbcrane.command``
(:mod:`kbcrane_base.command`), as ros2cli's are: ``plan`` comes from kbcrane_path, ``tune`` from
kbcrane_control; an installed package adds its own.

Exit codes (scripts may rely on them):

=====  ==========================================================================================
code   meaning
=====  ==========================================================================================
0      ok: goal accepted (``--no-wait``) or DONE; service succeeded; echo/record/plot finished;
       ``plan`` planned the waypoints
1      refused: goal rejected, aborted, stopped or preempted; a Trigger service said success=false;
       ``plan``: the path node would reject the waypoints (the reason is printed)
2      usage: bad arguments, bad waypoint file (message names the line/row), unreadable recording
3      graph not reachable: a service not available or not answering within ``--timeout``,
       path_status silent, no message on an echoed topic, nothing recorded from the namespace
4      timeout: the goal not over within ``--wait-timeout`` (it keeps running; ``kbcrane stop``)
130    interrupted (Ctrl-C / SIGTERM); ``move`` sends ``stop`` first. ``record`` ends with 0.
=====  ==========================================================================================

Output: results on stdout as ``key=value`` words after a leading keyword (``accepted``,
``rejected``, ``DONE``, ``ABORTED``, ...); progress and errors (``kbcrane: error: ...``) on stderr.
Only one rclpy node per invocation (``kbcrane_cli_<pid>``), its service clients made once.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import threading
from collections.abc import Sequence
from importlib.metadata import entry_points
from typing import Any

from kbcrane_base.command import (
    ENTRY_POINT_GROUP,
    EXIT_INTERRUPTED,
    EXIT_UNREACHABLE,
    EXIT_USAGE,
    Command,
    UsageError,
)
from kbcrane_cli.common import print_error

DEFAULT_NS = os.environ.get("KBCRANE_NS", "/kbcrane")

EPILOG = """\
exit codes: 0 ok/done, 1 rejected/aborted/stopped or service said no, 2 usage or bad input file,
3 graph not reachable (service not available within --timeout, topic silent),
4 timeout waiting for the goal to finish, 130 interrupted (move sends stop first).
Names are relative to --ns (default $KBCRANE_NS or /kbcrane); /diagnostics is absolute.
"""


# ----------------------------------------------------------------------------------------
# Signals: set an event instead of raising inside rclpy, so the context stays usable.
# ----------------------------------------------------------------------------------------
def install_interrupt() -> threading.Event:
    """SIGINT and SIGTERM set the returned event (a second SIGINT raises KeyboardInterrupt)."""
    event = threading.Event()

    def handler(signum: int, _frame: Any) -> None:
        if event.is_set() and signum == signal.SIGINT:
            raise KeyboardInterrupt
        event.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return event


def installed_commands() -> dict[str, Command]:
    """Every subcommand installed in the ``kbcrane.command`` entry-point group, by name.

    An entry point that fails to load is left out with a warning naming it, so one broken
    package does not take the whole command line down.
    """
    commands: dict[str, Command] = {}
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        try:
            cmd = ep.load()
        except Exception as exc:  # noqa: BLE001 - report the package, keep the others
            print(f"kbcrane: warning: subcommand '{ep.name}' ({ep.value}) does not load: {exc}",
                  file=sys.stderr, flush=True)
            continue
        if not isinstance(cmd, Command):
            print(f"kbcrane: warning: '{ep.name}' ({ep.value}) is not a kbcrane_base.command.Command",
                  file=sys.stderr, flush=True)
            continue
        commands[ep.name] = cmd
    return commands


def build_parser(commands: dict[str, Command]) -> argparse.ArgumentParser:
    """The argparse parser of the given subcommands."""
    parser = argparse.ArgumentParser(
        prog="kbcrane",
        description="Command line of the kbcrane ROS 2 graph.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--ns", default=DEFAULT_NS, help="crane namespace (default %(default)s)")
    parser.add_argument(
        "--timeout", type=float, default=5.0, help="seconds to wait for a service / first message (default %(default)s)"
    )
    # The same options after the subcommand; SUPPRESS keeps the top-level value unless given.
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--ns", default=argparse.SUPPRESS, help="crane namespace")
    common.add_argument("--timeout", type=float, default=argparse.SUPPRESS, help="seconds to wait for the graph")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, cmd in commands.items():
        p = sub.add_parser(
            name,
            help=cmd.help,
            description=cmd.help,
            parents=[common],
            epilog=EPILOG,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        cmd.add_arguments(p)
    return parser


_NEGATIVE_NUMBER = re.compile(r"^-(\d|\.\d)")


def protect_negative_numbers(argv: Sequence[str]) -> list[str]:
    """Let ``-0.5,1.6,1.3`` be a positional: argparse takes it for an option otherwise
    (its negative-number rule only matches a single number). A leading space makes argparse
    treat the word as positional; the waypoint parser strips it."""
    return [" " + a if _NEGATIVE_NUMBER.match(a) else a for a in argv]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``kbcrane`` console script; returns the exit code (see the table)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = installed_commands()
    parser = build_parser(commands)
    args = parser.parse_args(protect_negative_numbers(argv))  # exits 2 on usage errors
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    if args.timeout < 0:
        print_error("--timeout must be >= 0")
        return EXIT_USAGE
    cmd = commands[args.command]
    # Graph commands turn SIGINT/SIGTERM into an event (see install_interrupt); the others
    # (plot) keep Python's default Ctrl-C.
    interrupt = install_interrupt() if cmd.uses_graph else threading.Event()
    from kbcrane_cli.client import GraphUnavailable, Interrupted

    try:
        return cmd.run(args, interrupt)
    except UsageError as exc:
        print_error(str(exc))
        return EXIT_USAGE
    except GraphUnavailable as exc:
        print_error(str(exc))
        return EXIT_UNREACHABLE
    except (Interrupted, KeyboardInterrupt):
        print("interrupted", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())

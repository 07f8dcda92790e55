"""The extension point of the ``kbcrane`` command line: a subcommand, its exit codes, its errors.

Packages add subcommands as ros2cli's do: an entry point in the group :data:`ENTRY_POINT_GROUP`
(``setup.py``: ``entry_points={"kbcrane.command": ["plan = kbcrane_path.plan_command:PLAN"]}``)
naming a :class:`Command`. The command line (package ``kbcrane_cli``) lists every installed one;
a package that is not installed simply has no subcommand. This module lives in the base package
so that a package offering a subcommand need not import the command line. Pure: no rclpy.
"""

from __future__ import annotations

import argparse
import threading
from collections.abc import Callable
from dataclasses import dataclass

#: The entry-point group of kbcrane subcommands (as ros2cli's ``ros2cli.command``).
ENTRY_POINT_GROUP = "kbcrane.command"

EXIT_OK = 0
EXIT_FAILED = 1  #: refused: rejected, aborted, a service said no
EXIT_USAGE = 2  #: bad arguments or input file (the message names it)
EXIT_UNREACHABLE = 3  #: the graph did not answer within --timeout
EXIT_TIMEOUT = 4  #: the goal not over within --wait-timeout
EXIT_INTERRUPTED = 130  #: Ctrl-C / SIGTERM


class UsageError(Exception):
    """Bad arguments or input; the command line prints it and exits with :data:`EXIT_USAGE`."""


@dataclass(frozen=True)
class Command:
    """One subcommand.

    :param help: one line for ``kbcrane --help``.
    :param add_arguments: adds the subcommand's arguments to its parser.
    :param run: runs it: ``run(args, interrupt) -> exit code``; ``interrupt`` is set on
        Ctrl-C / SIGTERM for commands that use the graph. May raise :class:`UsageError`.
    :param uses_graph: it talks to the ROS graph (Ctrl-C becomes ``interrupt``; offline
        commands keep Python's KeyboardInterrupt).
    """

    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, threading.Event], int]
    uses_graph: bool = True

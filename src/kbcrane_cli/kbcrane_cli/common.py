"""What the kbcrane subcommands share: the error line, number formatting, the graph client."""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Sequence
from typing import Any


def print_error(text: str) -> None:
    """``kbcrane: error: TEXT`` on stderr (results go to stdout)."""
    print(f"kbcrane: error: {text}", file=sys.stderr, flush=True)


def fmt_vec(values: Sequence[float], digits: int = 4) -> str:
    return "[" + ", ".join(f"{v:.{digits}f}" for v in values) + "]"


def crane_client(args: argparse.Namespace, interrupt: threading.Event) -> Any:
    """The one rclpy client of this invocation, in ``--ns`` with ``--timeout``."""
    from kbcrane_cli.client import CraneClient

    return CraneClient(args.ns, timeout=args.timeout, interrupt=interrupt)

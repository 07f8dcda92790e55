"""``kbcrane view``: watch the crane live, in Foxglove (WebSocket) and in an offline web page.

Registered in the ``kbcrane.command`` entry-point group (setup.py). Everything it serves binds
to 127.0.0.1 unless ``--bind`` says otherwise; Stop and E-stop only with ``--allow-commands``.
"""

from __future__ import annotations

import argparse
import threading

from kbcrane_base.command import Command


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=int, default=8765, help="Foxglove WebSocket port (default %(default)s)")
    p.add_argument("--http-port", type=int, default=8080, help="the page's HTTP port (default %(default)s)")
    p.add_argument("--bind", default="127.0.0.1",
                   help="address to listen on (default %(default)s: this machine only; 0.0.0.0 for every "
                        "interface, anyone who reaches it sees the crane)")
    p.add_argument("--allow-commands", action="store_true",
                   help="the page shows Stop and E-stop and Foxglove gets stop / estop services")
    p.add_argument("--rate", type=float, default=30.0, help="frames per second (default %(default)s)")
    p.add_argument("--params", default=None, help="the crane's parameters file (default: the installed one)")
    p.add_argument("--rope-length", type=float, default=None,
                   help="rope from the tool point to the payload [m] (default: the crane file's rope_length)")
    p.add_argument("--duration", type=float, default=0.0, help="seconds to serve (0: until Ctrl-C)")


def _run(args: argparse.Namespace, interrupt: threading.Event) -> int:
    from kbcrane_base.command import UsageError
    from kbcrane_view.view_node import run_view

    if not args.rate > 0:
        raise UsageError(f"--rate must be > 0, got {args.rate}")
    for name in ("port", "http_port"):
        if not 0 <= getattr(args, name) <= 65535:
            raise UsageError(f"--{name.replace('_', '-')} must be 0..65535")
    args.ns = getattr(args, "ns", "/kbcrane")
    args.timeout = getattr(args, "timeout", 5.0)
    return run_view(args, interrupt)


VIEW = Command(
    help="watch the crane live: a Foxglove WebSocket server (3D scene, topics) and a web page",
    add_arguments=_args,
    run=_run,
    uses_graph=True,
)

"""``kbcrane param list|get|set``: stands in for ``ros2 param`` (not on PyPI)."""

from __future__ import annotations

import argparse
import threading
from typing import Any

from kbcrane_base.command import EXIT_FAILED, EXIT_OK, Command, UsageError
from kbcrane_cli.common import crane_client, print_error


def cmd_param(args: argparse.Namespace, interrupt: threading.Event) -> int:
    from kbcrane_base.params_file import ParamsFileError, load_node_params
    from kbcrane_cli.client import NODE_SHORT_NAMES, node_path
    from kbcrane_cli.param_text import ParamTextError, format_value, split_assignment

    if args.action != "set" and args.file:
        raise UsageError("--file is for 'kbcrane param set'")
    values: dict[str, Any] = {}
    if args.action == "set":
        try:
            if args.file and args.items:
                raise UsageError("give NAME=VALUE pairs or --file, not both")
            if args.file:
                node_name = NODE_SHORT_NAMES.get(args.node, args.node).rsplit("/", 1)[-1]
                values = load_node_params(node_name, args.file, include_shared=False)
                if not values:
                    raise UsageError(f"{args.file} has no parameters for {node_name} (a '/**/{node_name}' section)")
            elif args.items:
                values = dict(split_assignment(item) for item in args.items)
            else:
                raise UsageError("nothing to set: give NAME=VALUE pairs or --file FILE")
        except (ParamTextError, ParamsFileError) as exc:
            raise UsageError(str(exc)) from None
    with crane_client(args, interrupt) as crane:
        full = node_path(crane.namespace, args.node)
        if args.action == "list":
            for name in crane.list_parameters(args.node):
                print(name, flush=True)
            return EXIT_OK
        if args.action == "set":
            try:
                res = crane.set_parameters(args.node, values)
            except ParamTextError as exc:
                raise UsageError(str(exc)) from None
            print(f"set success={str(res.success).lower()}" + (f": {res.message}" if not res.success else ""), flush=True)
            if not res.success:
                return EXIT_FAILED
            names = list(values)
        else:
            names = args.items or crane.list_parameters(args.node)
        got = crane.get_parameters(args.node, names)
        missing = [n for n, v in got.items() if v is None]
        for name, v in got.items():
            if v is not None:
                kind, value = v
                print(f"{name}={format_value(value)}" if kind else f"{name}: not set (the node's built-in default applies)",
                      flush=True)
        if missing:
            print_error(f"{full} declares no parameter {', '.join(repr(m) for m in missing)} (kbcrane param list {args.node})")
            return EXIT_FAILED
        return EXIT_OK


def _args_param(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("list", "get", "set"), help="list names, get values, set values (atomically)")
    p.add_argument("node", help="control, path, sim, hw, or a node name (relative to --ns unless it starts with /)")
    p.add_argument("items", nargs="*", metavar="NAME | NAME=VALUE",
                   help="get: names (default all); set: NAME=VALUE, VALUE in YAML (0.02, true, [5.0, 5.0, 20.0])")
    p.add_argument("--file", help="set: every parameter of the node's section of a parameters file "
                   "(e.g. kbcrane tune's kbcrane_control_gains.yaml)")



PARAM = Command("list, get or set a node's parameters (k_p while running, ...)", _args_param, cmd_param)

"""``kbcrane plan``: an offline dry run of a goal, planned as the path node plans it (eqs 18-28)
from the same parameters file; nothing is sent anywhere. A subcommand of the ``kbcrane`` command
line through the ``kbcrane.command`` entry-point group."""

from __future__ import annotations

import argparse
import json
import threading

from kbcrane_base.command import EXIT_FAILED, EXIT_OK, Command, UsageError
from kbcrane_path.waypoints_file import add_goal_arguments, load_goal


def cmd_plan(args: argparse.Namespace, interrupt: threading.Event) -> int:
    """Plan the waypoints as the path node would, from the same parameters file, and print
    what the crane would do; nothing is sent anywhere."""
    from kbcrane_base.param_values import ConfigError
    from kbcrane_base.params_file import ParamsFileError, load_with_overrides
    from kbcrane_path.plan_report import format_plan, plan_report
    from kbcrane_path.planner import PlannerConfig, plan_waypoints
    from kbcrane_path.validation import PlanError, check_start
    from kbcrane_path.waypoints_file import WaypointsFileError, parse_inline

    goal = load_goal(args)
    waypoints, speed = [list(w) for w in goal.waypoints], goal.speed_scale
    if args.start is not None:
        try:
            start = parse_inline([args.start.strip()]).waypoints[0]
        except WaypointsFileError as exc:
            raise UsageError(f"--from {str(exc).removeprefix('waypoint 1 ')}") from None
    elif goal.start is not None:
        start = goal.start
    else:
        raise UsageError("--from X,Y,Z is needed (the crane's position; only a --file with 'start' gives one)")
    try:
        cfg = PlannerConfig.from_params(load_with_overrides("kbcrane_path_node", args.params, args.override or ()))
    except (ParamsFileError, ConfigError) as exc:
        raise UsageError(str(exc)) from None
    try:
        check_start(start, cfg.limits)
    except PlanError as exc:  # the user's --from, not the goal: a usage error
        raise UsageError(f"--from: {exc}") from None
    try:
        plan = plan_waypoints(start, waypoints, cfg, speed_scale=speed)
    except PlanError as exc:
        print(f"rejected: {exc}", flush=True)
        return EXIT_FAILED
    report = plan_report(
        plan, cfg.limits.names, cfg.limits.units, cfg.pump_flow_max if cfg.budget_enabled else None
    )
    print(json.dumps(report, indent=2) if args.json else format_plan(report), end="\n" if args.json else "", flush=True)
    return EXIT_OK


def _args_plan(p: argparse.ArgumentParser) -> None:
    add_goal_arguments(p)
    p.add_argument(
        "--from", dest="start", metavar="X,Y,Z",
        help="the crane's position when the goal would start (kbcrane echo state shows it; "
        "default: the --file's 'start')",
    )
    p.add_argument("--params", help="the crane's parameters file (default: the installed kbcrane_bringup "
                   "config/hmf2020k4.yaml)")
    p.add_argument("--override", action="append", metavar="FILE",
                   help="a parameters file read after the crane file (repeatable), as the run scripts' "
                   "--override; a bare name is looked up beside the crane file (beyond_paper.yaml)")
    p.add_argument("--json", action="store_true", help="the plan as JSON (per segment: time, limiting actuator, ...)")


PLAN = Command("offline: what a goal would do (segment times, limiting actuator, speeds)", _args_plan, cmd_plan,
               uses_graph=False)

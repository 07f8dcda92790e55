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
    kbcrane tune ...        (kbcrane_control.tuning_cli, when installed)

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
import importlib
import json
import math
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_UNREACHABLE = 3
EXIT_TIMEOUT = 4
EXIT_INTERRUPTED = 130

DEFAULT_NS = os.environ.get("KBCRANE_NS", "/kbcrane")

#: Subcommands implemented in other packages: name -> (module, help). The module provides
#: ``main(argv: list[str]) -> int`` (argv: the words after the subcommand; it parses its own
#: options and --help) and is imported only when the subcommand is used, so ``kbcrane``
#: works without it (``kbcrane tune`` belongs to kbcrane_control).
EXTERNAL_COMMANDS = {"tune": ("kbcrane_control.tuning_cli", "tune the controller gains (kbcrane_control)")}

EPILOG = """\
exit codes: 0 ok/done, 1 rejected/aborted/stopped or service said no, 2 usage or bad input file,
3 graph not reachable (service not available within --timeout, topic silent),
4 timeout waiting for the goal to finish, 130 interrupted (move sends stop first).
Names are relative to --ns (default $KBCRANE_NS or /kbcrane); /diagnostics is absolute.
"""


class UsageError(Exception):
    """Bad input from the user (exit 2)."""


def _err(text: str) -> None:
    print(f"kbcrane: error: {text}", file=sys.stderr, flush=True)


def _fmt_vec(values: Sequence[float], digits: int = 4) -> str:
    return "[" + ", ".join(f"{v:.{digits}f}" for v in values) + "]"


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


def _client(args: argparse.Namespace, interrupt: threading.Event):
    from kbcrane_cli.client import CraneClient

    return CraneClient(args.ns, timeout=args.timeout, interrupt=interrupt)


# ----------------------------------------------------------------------------------------
# move / stop / estop / reset-estop / status
# ----------------------------------------------------------------------------------------
def _load_goal(args: argparse.Namespace) -> tuple[list[tuple[float, ...]], float]:
    from kbcrane_path.waypoints_file import WaypointsFileError, load_waypoints_file, parse_inline

    try:
        if args.file and args.waypoints:
            raise UsageError("give waypoints inline or with --file, not both")
        if args.file:
            wl = load_waypoints_file(args.file)
        elif args.waypoints:
            wl = parse_inline(args.waypoints)
        else:
            raise UsageError("no waypoints: give them inline (kbcrane move 0.5,1.5,1.4 ...) or with --file")
    except WaypointsFileError as exc:
        raise UsageError(str(exc)) from None
    speed = (
        args.speed_scale if args.speed_scale is not None else (wl.speed_scale if wl.speed_scale is not None else 1.0)
    )
    return [list(wp) for wp in wl.waypoints], float(speed)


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

    waypoints, speed = _load_goal(args)
    with _client(args, interrupt) as crane:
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
                _err(f"stop failed: {exc}")
            return EXIT_INTERRUPTED
        except WaitTimeout as exc:
            progress.end()
            _err(f"{exc}; the goal keeps running (kbcrane stop stops it)")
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
        with _client(args, interrupt) as crane:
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

    with _client(args, interrupt) as crane:
        diags: dict[str, Any] = {}

        def on_diag(msg: Any) -> None:
            for s in msg.status:
                diags[s.name] = s

        crane.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, LISTEN_QOS)
        status = crane.latest_status(timeout=args.timeout)
        if status is None:
            _err(f"no path_status on {crane.namespace}/path_status within {args.timeout:g} s: is the graph running?")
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


# ----------------------------------------------------------------------------------------
# echo
# ----------------------------------------------------------------------------------------
def _stamp(msg: Any) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _format_state(msg: Any) -> str:
    names = list(msg.name) or [f"a{i}" for i in range(len(msg.position))]
    pos = " ".join(f"{n}={p:.4f}" for n, p in zip(names, msg.position))
    vel = f" velocity={_fmt_vec(msg.velocity)}" if len(msg.velocity) else ""
    return f"t={_stamp(msg):.3f} {pos}{vel}"


def _format_setpoint(msg: Any) -> str:
    return (
        f"t={_stamp(msg):.3f} goal_id={msg.goal_id} segment={msg.segment} moving={int(msg.moving)}"
        f" position={_fmt_vec(msg.position)} velocity={_fmt_vec(msg.velocity)}"
    )


_CMD_STATES = {0: "RUN", 1: "HOLD", 2: "NEUTRAL"}


def _format_command(msg: Any) -> str:
    return (
        f"t={_stamp(msg):.3f} state={_CMD_STATES.get(msg.state, msg.state)} u={_fmt_vec(msg.u, 3)}"
        f" u_raw={_fmt_vec(msg.u_raw, 3)} e={_fmt_vec(msg.position_error, 4)}"
    )


def _format_status(msg: Any) -> str:
    from kbcrane_cli.client import PathStatusInfo

    return f"t={_stamp(msg):.3f} {PathStatusInfo.from_msg(msg).describe()}"


def _echo_topics() -> dict[str, tuple[str, Any, Callable[[Any], str], Any]]:
    from sensor_msgs.msg import JointState

    from kbcrane_base.qos import LISTEN_QOS, STATUS_QOS
    from kbcrane_msgs.msg import ActuatorSetpoint, PathStatus, ValveCommand

    return {
        "state": ("actuator_state", JointState, _format_state, LISTEN_QOS),
        "setpoint": ("setpoint", ActuatorSetpoint, _format_setpoint, LISTEN_QOS),
        "command": ("valve_command", ValveCommand, _format_command, LISTEN_QOS),
        "status": ("path_status", PathStatus, _format_status, STATUS_QOS),
    }


ECHO_CHOICES = ("state", "setpoint", "command", "status")


def cmd_echo(args: argparse.Namespace, interrupt: threading.Event) -> int:
    """Print a topic. The subscription is polled raw (as the recorder does): messages are
    taken as CDR bytes and only the printed ones are deserialized, so echoing a 1 kHz
    stream at 10 lines/s costs little CPU on a machine that also runs the graph."""
    from rclpy.serialization import deserialize_message

    from kbcrane_cli.recorder import never_called, polled_group

    topic, msg_type, fmt, qos = _echo_topics()[args.topic]
    period = 1.0 / args.rate if args.rate > 0 else 0.0
    received = printed = 0
    last = -math.inf

    def show(data: bytes) -> None:
        nonlocal printed, last
        print(fmt(deserialize_message(data, msg_type)), flush=True)
        printed += 1
        now = time.monotonic()
        # Keep the average at --rate despite the poll granularity, without bursts after a gap.
        last = max(last + period, now - period)

    with _client(args, interrupt) as crane:
        sub = crane.node.create_subscription(
            msg_type, topic, never_called, qos, raw=True, callback_group=polled_group()
        )
        name = f"{crane.namespace.rstrip('/')}/{topic}"
        first_deadline = time.monotonic() + args.timeout if args.timeout > 0 else math.inf
        while not interrupt.is_set() and not (args.count and printed >= args.count):
            newest = None
            with sub.handle:
                while (got := sub.handle.take_message(msg_type, True)) is not None:
                    received += 1
                    if period == 0.0:
                        show(got[0])
                        if args.count and printed >= args.count:
                            break
                    else:
                        newest = got[0]
            if newest is not None and time.monotonic() - last >= period:
                show(newest)
            if received == 0 and time.monotonic() > first_deadline:
                _err(f"no message on {name} within {args.timeout:g} s: is the graph running?")
                return EXIT_UNREACHABLE
            crane.spin_once(0.002 if period == 0.0 else min(0.01, period / 4))
        if interrupt.is_set():
            return EXIT_INTERRUPTED
    return EXIT_OK


# ----------------------------------------------------------------------------------------
# record
# ----------------------------------------------------------------------------------------
def record_topics(namespace: str) -> list[Any]:
    """The five kbcrane topics with the subscription QoS the recorder uses."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from kbcrane_base.qos import LISTEN_QOS, STATUS_QOS
    from kbcrane_cli.client import join_name
    from kbcrane_cli.recorder import RecordTopic
    from kbcrane_msgs.msg import ActuatorSetpoint, PathStatus, ValveCommand

    # Best effort matches reliable and best-effort writers of the 1 kHz streams; depth 100
    # absorbs executor hiccups of up to 0.1 s without loss. path_status is reliable +
    # transient local (its writer's profile), so the recording starts with the current status.
    return [
        RecordTopic(join_name(namespace, "actuator_state"), JointState, LISTEN_QOS),
        RecordTopic(join_name(namespace, "setpoint"), ActuatorSetpoint, LISTEN_QOS),
        RecordTopic(join_name(namespace, "valve_command"), ValveCommand, LISTEN_QOS),
        RecordTopic(join_name(namespace, "path_status"), PathStatus, STATUS_QOS),
        RecordTopic("/diagnostics", DiagnosticArray, LISTEN_QOS),
    ]


def cmd_record(args: argparse.Namespace, interrupt: threading.Event) -> int:
    import socket

    from kbcrane_cli.recorder import McapSink, Recorder

    out = Path(args.out)
    if out.suffix.lower() != ".mcap":
        raise UsageError(f"{out}: the output file must end in .mcap")
    if out.exists() and not args.force:
        raise UsageError(f"{out} exists (use --force to overwrite)")
    if not out.parent.is_dir():
        raise UsageError(f"{out.parent} is not a directory")
    with _client(args, interrupt) as crane:
        topics = record_topics(crane.namespace)
        sink = McapSink(
            out,
            compression=args.compression,
            metadata={
                "namespace": crane.namespace,
                "host": socket.gethostname(),
                "start_time_ns": str(time.time_ns()),
                "tool": "kbcrane record",
            },
        )
        try:
            recorder = Recorder(
                crane.node,
                sink,
                topics,
                on_first_message=lambda name: print(f"receiving {name}", file=sys.stderr, flush=True),
            )
            print(
                f"recording {len(topics)} topics of {crane.namespace} to {out}"
                + (f" for {args.duration:g} s" if args.duration else " until Ctrl-C"),
                file=sys.stderr,
                flush=True,
            )
            start = time.monotonic()
            end = start + args.duration if args.duration else math.inf
            while not interrupt.is_set() and time.monotonic() < end:
                recorder.poll()
                # Doubles as the poll period: waits up to 2 ms unless another callback is ready.
                crane.spin_once(0.002)
            elapsed = time.monotonic() - start
            recorder.close()
        finally:
            stats = sink.close()
    total = sum(stats.counts.values())
    print(f"recorded file={out} duration={elapsed:.2f} messages={total} dropped={stats.dropped}", flush=True)
    for t in topics:
        n = stats.counts.get(t.name, 0)
        print(f"  {t.name}: {n} messages ({n / elapsed if elapsed > 0 else 0:.0f}/s)", flush=True)
    # /diagnostics is shared by every node on the domain: only the crane's own topics tell
    # whether its graph was heard.
    if sum(stats.counts.get(t.name, 0) for t in topics if t.name.startswith(crane.namespace.rstrip("/") + "/")) == 0:
        _err(f"nothing recorded from {crane.namespace} in {elapsed:.1f} s: is the graph running in that namespace?")
        return EXIT_UNREACHABLE
    return EXIT_OK


# ----------------------------------------------------------------------------------------
# plot
# ----------------------------------------------------------------------------------------
def _units_for(names: Sequence[str], params: str | None) -> list[str]:
    """Unit labels from the parameters file when its actuator names match the recording's."""
    from kbcrane_base.params_file import ParamsFileError, load_node_params

    blank = [""] * len(names)
    try:
        p = load_node_params("kbcrane_path_node", params)
    except ParamsFileError:
        return blank  # units are labels only: a recording plots without them
    if list(p.get("actuator_names", [])) != list(names):
        return blank
    units = p.get("actuator_units", blank)
    return [str(u) for u in units] if len(units) == len(names) else blank


def cmd_plot(args: argparse.Namespace, interrupt: threading.Event) -> int:
    from kbcrane_cli.plots import ToolPointError, plot_run, resolve_tool_point
    from kbcrane_cli.recording import RecordingError, load_run
    from kbcrane_cli.summary import moving_window, summarize

    try:
        run = load_run(args.recording, args.ns_plot)
    except RecordingError as exc:
        raise UsageError(str(exc)) from None
    out = (
        Path(args.out)
        if args.out
        else Path(args.recording).with_suffix("").with_name(Path(args.recording).stem + "_plots")
    )
    try:
        tool_point = None if args.no_tool_point else resolve_tool_point(args.tool_point, args.params)
    except ToolPointError as exc:
        raise UsageError(str(exc)) from None
    units = _units_for(run.names, args.params)
    window = moving_window(run.sp_t, run.sp_moving, settle=args.settle) if args.window == "moving" else None
    summary = summarize(
        run.names,
        run.sp_t,
        run.sp_x,
        run.state_t,
        run.state_x,
        run.cmd_t if len(run.cmd_t) else None,
        run.cmd_u,
        run.cmd_u_raw,
        units=units,
        window=window,
    )
    try:
        written = plot_run(run, out, units=units, tool_point=tool_point)
    except ToolPointError as exc:
        raise UsageError(f"{exc} (--no-tool-point skips that plot)") from None
    md = out / "summary.md"
    md.write_text(
        f"# Run summary: {Path(args.recording).name}\n\nnamespace {run.namespace}, window "
        f"{summary.t_start:.2f}..{summary.t_end:.2f} s ({args.window})\n\n" + summary.to_markdown()
    )
    js = out / "summary.json"
    js.write_text(
        json.dumps(
            {
                "recording": str(args.recording),
                "namespace": run.namespace,
                "window": args.window,
                "counts": run.counts,
                **summary.to_dict(),
            },
            indent=2,
        )
    )
    print(summary.to_markdown(), end="", flush=True)
    for p in [*written, md, js]:
        print(f"wrote {p}", flush=True)
    if tool_point is None and not args.no_tool_point:
        print(
            "note: no forward kinematics (kbcrane_sim.kinematics.tool_point) available: tool-point plot"
            " skipped (--tool-point MODULE:FUNC gives one)",
            file=sys.stderr,
            flush=True,
        )
    return EXIT_OK


# ----------------------------------------------------------------------------------------
# param (stands in for ros2 param list / get / set / load)
# ----------------------------------------------------------------------------------------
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
    with _client(args, interrupt) as crane:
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
            _err(f"{full} declares no parameter {', '.join(repr(m) for m in missing)} (kbcrane param list {args.node})")
            return EXIT_FAILED
        return EXIT_OK


# ----------------------------------------------------------------------------------------
# plan (offline: no ROS)
# ----------------------------------------------------------------------------------------
def cmd_plan(args: argparse.Namespace, interrupt: threading.Event) -> int:
    """Plan the waypoints as the path node would, from the same parameters file, and print
    what the crane would do; nothing is sent anywhere."""
    from kbcrane_base.param_values import ConfigError
    from kbcrane_base.params_file import ParamsFileError, load_node_params
    from kbcrane_path.plan_report import format_plan, plan_report
    from kbcrane_path.planner import PlannerConfig, plan_waypoints
    from kbcrane_path.validation import PlanError, check_start
    from kbcrane_path.waypoints_file import WaypointsFileError, parse_inline

    waypoints, speed = _load_goal(args)
    try:
        start = parse_inline([args.start.strip()]).waypoints[0]
    except WaypointsFileError as exc:
        raise UsageError(f"--from {str(exc).removeprefix('waypoint 1 ')}") from None
    try:
        cfg = PlannerConfig.from_params(load_node_params("kbcrane_path_node", args.params))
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


# ----------------------------------------------------------------------------------------
# the parser and the dispatch table
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Command:
    """One subcommand: help text, a function adding its arguments, and the function to run."""

    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, threading.Event], int]
    uses_graph: bool = True


def _args_waypoints(p: argparse.ArgumentParser) -> None:
    """The goal, as ``move`` and ``plan`` take it."""
    p.add_argument(
        "waypoints",
        nargs="*",
        metavar="X,Y,Z",
        help="waypoint positions in actuator order [rad, m, m], one argument per waypoint",
    )
    p.add_argument("-f", "--file", help="YAML or CSV file of waypoints (see kbcrane_path.waypoints_file)")
    p.add_argument(
        "-s",
        "--speed-scale",
        type=float,
        default=None,
        help="scale of the velocity limits in (0, 1] (default: the file's, else 1)",
    )


def _args_move(p: argparse.ArgumentParser) -> None:
    _args_waypoints(p)
    p.add_argument("--no-wait", action="store_true", help="return once the goal is accepted")
    p.add_argument(
        "--wait-timeout",
        type=float,
        default=None,
        help="seconds to wait for the goal to finish (default 2 x planned + 10)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")


def _args_plan(p: argparse.ArgumentParser) -> None:
    _args_waypoints(p)
    p.add_argument(
        "--from", dest="start", required=True, metavar="X,Y,Z",
        help="the crane's position when the goal would start (kbcrane echo state shows it)",
    )
    p.add_argument("--params", help="the crane's parameters file (default config/hmf2020k4.yaml)")
    p.add_argument("--json", action="store_true", help="the plan as JSON (per segment: time, limiting actuator, ...)")


def _args_param(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("list", "get", "set"), help="list names, get values, set values (atomically)")
    p.add_argument("node", help="control, path, sim, hw, or a node name (relative to --ns unless it starts with /)")
    p.add_argument("items", nargs="*", metavar="NAME | NAME=VALUE",
                   help="get: names (default all); set: NAME=VALUE, VALUE in YAML (0.02, true, [5.0, 5.0, 20.0])")
    p.add_argument("--file", help="set: every parameter of the node's section of a parameters file "
                   "(e.g. kbcrane tune's kbcrane_control_gains.yaml)")


def _args_none(p: argparse.ArgumentParser) -> None:
    pass


def _args_status(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--diag-window",
        type=float,
        default=1.1,
        help="seconds to keep collecting /diagnostics after the first array (1 Hz per node)",
    )


def _args_echo(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "topic", choices=ECHO_CHOICES, help="state=actuator_state, setpoint, command=valve_command, status=path_status"
    )
    p.add_argument("-n", "--count", type=int, default=0, help="exit after N lines (0: until Ctrl-C)")
    p.add_argument("-r", "--rate", type=float, default=10.0, help="at most HZ lines per second (0: every message)")


def _args_record(p: argparse.ArgumentParser) -> None:
    p.add_argument("out", help="output file, OUT.mcap")
    p.add_argument("-d", "--duration", type=float, default=0.0, help="seconds to record (0: until Ctrl-C/SIGTERM)")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    p.add_argument("--force", action="store_true", help="overwrite OUT.mcap")


def _args_plot(p: argparse.ArgumentParser) -> None:
    p.add_argument("recording", help="RUN.mcap (kbcrane record, sim or real crane)")
    p.add_argument("-o", "--out", help="output folder (default: RUN_plots next to the file)")
    p.add_argument(
        "--window",
        choices=("moving", "all"),
        default="moving",
        help="summary over the goal's motion (+ --settle s) or the whole recording",
    )
    p.add_argument("--settle", type=float, default=1.0, help="seconds after the motion kept in the window")
    p.add_argument(
        "--tool-point",
        metavar="MODULE:FUNC",
        help="forward kinematics (N,n)->(N,3) [m] for the tool-point plot (default: kbcrane_sim's)",
    )
    p.add_argument("--no-tool-point", action="store_true", help="skip the tool-point plot")
    p.add_argument("--params", help="parameters file for units and kinematics (default config/hmf2020k4.yaml)")
    p.add_argument(
        "--recording-ns", dest="ns_plot", default=None, help="crane namespace inside the recording (default: detected)"
    )


COMMANDS: dict[str, Command] = {
    "move": Command("move through waypoints (inline or --file), wait and show progress", _args_move, cmd_move),
    "stop": Command("controlled stop of the current goal (path node)", _args_none, _trigger_command("stop")),
    "status": Command("latest path_status and a /diagnostics summary", _args_status, cmd_status),
    "estop": Command("emergency stop (sim or hw node)", _args_none, _trigger_command("estop")),
    "reset-estop": Command("clear the emergency stop", _args_none, _trigger_command("reset_estop")),
    "echo": Command("print a topic, rate limited", _args_echo, cmd_echo),
    "record": Command("record every kbcrane topic to MCAP (Foxglove, rosbag2)", _args_record, cmd_record),
    "plot": Command("paper-like figures and a summary table from a recording", _args_plot, cmd_plot, False),
    "param": Command("list, get or set a node's parameters (k_p while running, ...)", _args_param, cmd_param),
    "plan": Command("offline: what a goal would do (segment times, limiting actuator, speeds)", _args_plan, cmd_plan, False),
}


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of every built-in subcommand (external ones are listed in the help)."""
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
    for name, cmd in COMMANDS.items():
        p = sub.add_parser(
            name,
            help=cmd.help,
            description=cmd.help,
            parents=[common],
            epilog=EPILOG,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        cmd.add_arguments(p)
    for name, (_module, text) in EXTERNAL_COMMANDS.items():
        sub.add_parser(name, help=text, add_help=False)
    return parser


_NEGATIVE_NUMBER = re.compile(r"^-(\d|\.\d)")


def protect_negative_numbers(argv: Sequence[str]) -> list[str]:
    """Let ``-0.5,1.6,1.3`` be a positional: argparse takes it for an option otherwise
    (its negative-number rule only matches a single number). A leading space makes argparse
    treat the word as positional; the waypoint parser strips it."""
    return [" " + a if _NEGATIVE_NUMBER.match(a) else a for a in argv]


def _run_external(name: str, argv: list[str]) -> int:
    module_name = EXTERNAL_COMMANDS[name][0]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            _err(f"'kbcrane {name}' is not available: {module_name} is not installed")
            return EXIT_USAGE
        raise
    return int(module.main(argv) or 0)


def _command_index(argv: Sequence[str]) -> int | None:
    """Index of the subcommand word, skipping the global options (``--ns X``, ``--timeout S``)."""
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in ("--ns", "--timeout"):
            i += 2
        elif a.startswith("-"):  # other options, and --ns=X / --timeout=S
            i += 1
        else:
            return i
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``kbcrane`` console script; returns the exit code (see the table)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # External subcommands get their arguments untouched (their own parser and --help).
    i = _command_index(argv)
    if i is not None and argv[i] in EXTERNAL_COMMANDS:
        return _run_external(argv[i], argv[i + 1 :])
    parser = build_parser()
    args = parser.parse_args(protect_negative_numbers(argv))  # exits 2 on usage errors
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    if hasattr(args, "waypoints"):
        args.waypoints = [w.strip() for w in args.waypoints]
    if args.timeout < 0:
        _err("--timeout must be >= 0")
        return EXIT_USAGE
    cmd = COMMANDS[args.command]
    # Graph commands turn SIGINT/SIGTERM into an event (see install_interrupt); the others
    # (plot) keep Python's default Ctrl-C.
    interrupt = install_interrupt() if cmd.uses_graph else threading.Event()
    from kbcrane_cli.client import GraphUnavailable, Interrupted

    try:
        return cmd.run(args, interrupt)
    except UsageError as exc:
        _err(str(exc))
        return EXIT_USAGE
    except GraphUnavailable as exc:
        _err(str(exc))
        return EXIT_UNREACHABLE
    except (Interrupted, KeyboardInterrupt):
        print("interrupted", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())

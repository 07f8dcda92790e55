"""Waypoint lists for ``kbcrane move``: inline text, YAML files and CSV files.

Pure module (no rclpy, no messages): returns plain tuples of floats in actuator space, one
value per actuator in the configured order (default hmf2020k4: slew [rad], main cylinder [m],
knuckle cylinder [m]; paper eq 14). Whether the count and the values fit the crane is the path
node's job (it rejects a goal naming the waypoint); here only what a file alone can tell is
checked: every value a finite number, every waypoint the same length as the first.
Every error names the file and the line (YAML) or row (CSV) so the user can fix it.

Accepted layouts
----------------
Inline (one argument per waypoint)::

    kbcrane move 0.5,1.5,1.4 -0.5,1.6,1.3

YAML: a list of waypoints, or a mapping with ``waypoints`` and optionally ``speed_scale`` and
``start``; each waypoint a list of numbers or a mapping with ``position``. ``start`` is where the
list is meant to begin: the offline tools start there (``kbcrane plan`` without ``--from``, the
tuner); a goal sent to the crane always starts from its measured position::

    speed_scale: 0.5
    start: [0.0, 1.5, 1.4]
    waypoints:
      - [0.5, 1.5, 1.4]
      - position: [-0.5, 1.6, 1.3]

CSV: one waypoint per row, comma separated; blank rows and rows starting with ``#`` are
skipped; a first row that is not numeric is a header (e.g. ``slew,main,knuckle``) and is
skipped too.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from kbcrane_base.command import UsageError

Waypoint = tuple[float, ...]


class WaypointsFileError(ValueError):
    """A waypoint list cannot be read; the message names the file and the line or row."""


@dataclass(frozen=True)
class WaypointList:
    """Waypoints read from a file or the command line.

    :param waypoints: positions per waypoint, actuator order [rad or m].
    :param speed_scale: the file's ``speed_scale`` (YAML only), or None when it has none.
    :param start: the file's ``start`` (YAML only), or None when it has none.
    """

    waypoints: tuple[Waypoint, ...]
    speed_scale: float | None = None
    start: Waypoint | None = None


def _number(text: object, where: str, shown: str | None = None) -> float:
    """``text`` as a finite float; ``shown`` is how the user wrote it (for the message)."""
    shown = repr(text) if shown is None else repr(shown)
    if isinstance(text, bool):  # YAML true/false would otherwise become 1.0/0.0
        raise WaypointsFileError(f"{where}: {shown} is not a number")
    try:
        value = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise WaypointsFileError(f"{where}: {shown} is not a number") from None
    if not math.isfinite(value):
        raise WaypointsFileError(f"{where}: {shown} is not a finite number")
    return value


def _check_lengths(waypoints: Sequence[Waypoint], wheres: Sequence[str]) -> None:
    if not waypoints:
        return
    n = len(waypoints[0])
    for wp, where in zip(waypoints, wheres):
        if len(wp) != n:
            raise WaypointsFileError(f"{where}: {len(wp)} values, expected {n} (as in the first waypoint)")


def parse_inline(args: Sequence[str]) -> WaypointList:
    """Parse command-line waypoints, one argument each: ``"0.5,1.5,1.4"``.

    :raises WaypointsFileError: naming the argument (1-based) and the bad value.
    """
    waypoints: list[Waypoint] = []
    wheres: list[str] = []
    for i, arg in enumerate(args, start=1):
        where = f"waypoint {i} ({arg.strip()!r})"
        parts = [p for p in arg.replace(";", ",").split(",")]
        if not arg.strip() or any(not p.strip() for p in parts):
            raise WaypointsFileError(f"{where}: expected comma-separated numbers like 0.5,1.5,1.4")
        waypoints.append(tuple(_number(p.strip(), where) for p in parts))
        wheres.append(where)
    if not waypoints:
        raise WaypointsFileError("no waypoints given")
    _check_lengths(waypoints, wheres)
    return WaypointList(tuple(waypoints))


def parse_csv_text(text: str, name: str = "<csv>") -> WaypointList:
    """Parse CSV text (see the module docstring). Rows are counted from 1 as an editor does.

    :raises WaypointsFileError: ``"<name> row 4: 'abc' is not a number"`` and the like.
    """
    waypoints: list[Waypoint] = []
    wheres: list[str] = []
    seen_data = False
    for row_no, row in enumerate(csv.reader(io.StringIO(text)), start=1):
        cells = [c.strip() for c in row]
        if not any(cells) or cells[0].startswith("#"):
            continue
        where = f"{name} row {row_no}"
        if not seen_data:
            seen_data = True
            try:
                [float(c) for c in cells]
            except ValueError:
                continue  # a header row: names, not numbers
        if any(c == "" for c in cells):
            raise WaypointsFileError(f"{where}: empty cell in {','.join(cells)!r}")
        waypoints.append(tuple(_number(c, where) for c in cells))
        wheres.append(where)
    if not waypoints:
        raise WaypointsFileError(f"{name}: no waypoints in the file")
    _check_lengths(waypoints, wheres)
    return WaypointList(tuple(waypoints))


def _yaml_where(name: str, node: yaml.Node) -> str:
    return f"{name} line {node.start_mark.line + 1}"


def _yaml_waypoint(node: yaml.Node, name: str) -> Waypoint:
    where = _yaml_where(name, node)
    if isinstance(node, yaml.MappingNode):
        pos = [v for k, v in node.value if isinstance(k, yaml.ScalarNode) and k.value == "position"]
        if not pos:
            raise WaypointsFileError(f"{where}: a waypoint mapping needs a 'position' list")
        node = pos[0]
        where = _yaml_where(name, node)
    if not isinstance(node, yaml.SequenceNode):
        raise WaypointsFileError(f"{where}: a waypoint must be a list of numbers, got {_describe(node)}")
    if not node.value:
        raise WaypointsFileError(f"{where}: empty waypoint")
    values = []
    for item in node.value:
        if not isinstance(item, yaml.ScalarNode):
            raise WaypointsFileError(f"{_yaml_where(name, item)}: expected a number, got {_describe(item)}")
        value = _plain_scalar(item)
        values.append(_number(value, _yaml_where(name, item), item.value))
    return tuple(values)


def _plain_scalar(node: yaml.ScalarNode) -> object:
    """A scalar as YAML reads it (``.nan``, ``true``, ``1e3``); quoted scalars stay text."""
    if node.style is not None:
        return node.value
    try:
        return yaml.safe_load(node.value)
    except yaml.YAMLError:
        return node.value


def _describe(node: yaml.Node) -> str:
    if isinstance(node, yaml.ScalarNode):
        return repr(node.value)
    return "a mapping" if isinstance(node, yaml.MappingNode) else "a list"


def parse_yaml_text(text: str, name: str = "<yaml>") -> WaypointList:
    """Parse YAML text (see the module docstring); errors name the line (1-based).

    :raises WaypointsFileError: for YAML syntax errors and for bad waypoints.
    """
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise WaypointsFileError(f"{name}{line}: not valid YAML ({problem})") from None
    if root is None:
        raise WaypointsFileError(f"{name}: the file is empty")
    speed_scale: float | None = None
    start: Waypoint | None = None
    seq = root
    if isinstance(root, yaml.MappingNode):
        keys = {k.value: (k, v) for k, v in root.value if isinstance(k, yaml.ScalarNode)}
        unknown = sorted(set(keys) - {"waypoints", "speed_scale", "start"})
        if unknown:
            k, _ = keys[unknown[0]]
            raise WaypointsFileError(
                f"{_yaml_where(name, k)}: unknown key {unknown[0]!r} (expected 'waypoints', 'speed_scale', 'start')"
            )
        if "waypoints" not in keys:
            raise WaypointsFileError(f"{_yaml_where(name, root)}: no 'waypoints' key")
        seq = keys["waypoints"][1]
        if "speed_scale" in keys:
            node = keys["speed_scale"][1]
            where = _yaml_where(name, node)
            if not isinstance(node, yaml.ScalarNode):
                raise WaypointsFileError(f"{where}: speed_scale must be a number")
            speed_scale = _number(_plain_scalar(node), where, node.value)
        if "start" in keys:
            start = _yaml_waypoint(keys["start"][1], name)
    if not isinstance(seq, yaml.SequenceNode):
        raise WaypointsFileError(f"{_yaml_where(name, seq)}: expected a list of waypoints, got {_describe(seq)}")
    if not seq.value:
        raise WaypointsFileError(f"{_yaml_where(name, seq)}: the waypoint list is empty")
    waypoints = [_yaml_waypoint(item, name) for item in seq.value]
    _check_lengths(waypoints, [_yaml_where(name, item) for item in seq.value])
    if start is not None and len(start) != len(waypoints[0]):
        raise WaypointsFileError(
            f"{_yaml_where(name, keys['start'][1])}: start has {len(start)} values, the waypoints {len(waypoints[0])}"
        )
    return WaypointList(tuple(waypoints), speed_scale, start)


def load_waypoints_file(path: str | Path) -> WaypointList:
    """Read a ``.yaml``/``.yml`` or ``.csv`` file (other suffixes: YAML if it parses as such).

    :raises WaypointsFileError: missing/unreadable file, or a bad line/row (named).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise WaypointsFileError(f"{p}: cannot read the file ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise WaypointsFileError(f"{p}: not a text file (UTF-8)") from None
    if p.suffix.lower() == ".csv":
        return parse_csv_text(text, str(p))
    return parse_yaml_text(text, str(p))


def load_demo_path() -> WaypointList:
    """The demo waypoint list installed with kbcrane (``share/kbcrane_bringup/config/demo_path.yaml``:
    the sim demo, the tuner and the closed-loop tests), with its ``start``."""
    from kbcrane_base.share import demo_path_file

    return load_waypoints_file(demo_path_file())


def add_goal_arguments(p: argparse.ArgumentParser) -> None:
    """The goal's arguments, as ``kbcrane move`` and ``kbcrane plan`` take it: inline waypoints,
    ``--file``, ``--speed-scale``."""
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


def load_goal(args: argparse.Namespace) -> WaypointList:
    """The goal of :func:`add_goal_arguments`' arguments: waypoints, the speed scale in effect
    (``--speed-scale``, else the file's, else 1) and the file's ``start`` (None when it has none).

    :raises UsageError: none or both of inline and --file, or a bad waypoint (named).
    """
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
    return WaypointList(wl.waypoints, float(speed), wl.start)

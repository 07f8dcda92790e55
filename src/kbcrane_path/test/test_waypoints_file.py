"""Waypoint lists (kbcrane_path.waypoints_file): inline, YAML and CSV, ``start``, and their error messages."""

from __future__ import annotations

import pytest

from kbcrane_path.waypoints_file import (
    WaypointsFileError,
    load_waypoints_file,
    parse_csv_text,
    parse_inline,
    parse_yaml_text,
)


def test_inline_waypoints() -> None:
    wl = parse_inline(["0.5,1.5,1.4", " -0.5,1.6,1.3"])
    assert wl.waypoints == ((0.5, 1.5, 1.4), (-0.5, 1.6, 1.3))
    assert wl.speed_scale is None


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["1,2,abc"], "waypoint 1 ('1,2,abc'): 'abc' is not a number"),
        (["1,2,3", "1,2"], "waypoint 2 ('1,2'): 2 values, expected 3"),
        (["1,,3"], "waypoint 1"),
        (["1,nan,3"], "not a finite number"),
        ([], "no waypoints"),
    ],
)
def test_inline_errors(args: list[str], needle: str) -> None:
    with pytest.raises(WaypointsFileError, match=None) as info:
        parse_inline(args)
    assert needle in str(info.value)


YAML_CASES = {
    "list": "- [0.5, 1.5, 1.4]\n- [-0.5, 1.6, 1.3]\n",
    "mapping": "speed_scale: 0.5\nwaypoints:\n  - [0.5, 1.5, 1.4]\n  - position: [-0.5, 1.6, 1.3]\n",
    "block": "waypoints:\n  - - 0.5\n    - 1.5\n    - 1.4\n  - [-0.5, 1.6, 1.3]\n",
}


@pytest.mark.parametrize("name", sorted(YAML_CASES))
def test_yaml_layouts(name: str) -> None:
    wl = parse_yaml_text(YAML_CASES[name], "w.yaml")
    assert wl.waypoints == ((0.5, 1.5, 1.4), (-0.5, 1.6, 1.3))
    assert wl.speed_scale == (0.5 if name == "mapping" else None)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("- [0.5, 1.5, 1.4]\n- [0.5, oops, 1.4]\n", "w.yaml line 2: 'oops' is not a number"),
        ("- [0.5, 1.5, 1.4]\n- [0.5, 1.5]\n", "w.yaml line 2: 2 values, expected 3"),
        ("- [0.5, 1.5, 1.4]\n- [0.5, .nan, 1.4]\n", "w.yaml line 2"),
        ("- [0.5, 1.5, 1.4]\n- [0.5, true, 1.4]\n", "line 2: 'true' is not a number"),
        ("waypoints:\n  - [1, 2, 3]\n  - 7\n", "w.yaml line 3: a waypoint must be a list"),
        ("waypoints: []\n", "w.yaml line 1: the waypoint list is empty"),
        ("speed: 1\nwaypoints: [[1, 2, 3]]\n", "w.yaml line 1: unknown key 'speed'"),
        ("speed_scale: 1\n", "no 'waypoints' key"),
        ("waypoints:\n  - position: 3\n", "line 2: a waypoint must be a list"),
        ("- [1, 2, 3\n- [4, 5, 6]\n", "w.yaml line 2: not valid YAML"),
        ("", "the file is empty"),
        ("just text\n", "expected a list of waypoints"),
    ],
)
def test_yaml_errors_name_the_line(text: str, needle: str) -> None:
    with pytest.raises(WaypointsFileError) as info:
        parse_yaml_text(text, "w.yaml")
    assert needle in str(info.value)


def test_csv_header_comments_blank_rows() -> None:
    text = "# demo\nslew,main,knuckle\n0.5, 1.5, 1.4\n\n-0.5,1.6,1.3\n"
    assert parse_csv_text(text, "w.csv").waypoints == ((0.5, 1.5, 1.4), (-0.5, 1.6, 1.3))
    assert parse_csv_text("1,2,3\n", "w.csv").waypoints == ((1.0, 2.0, 3.0),)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("slew,main,knuckle\n0.5,1.5,1.4\n0.5,x,1.4\n", "w.csv row 3: 'x' is not a number"),
        ("0.5,1.5,1.4\n0.5,1.5\n", "w.csv row 2: 2 values, expected 3"),
        ("0.5,1.5,1.4\n0.5,,1.4\n", "w.csv row 2: empty cell"),
        ("0.5,1.5,1.4\n0.5,inf,1.4\n", "w.csv row 2: 'inf' is not a finite number"),
        ("slew,main,knuckle\n", "no waypoints"),
    ],
)
def test_csv_errors_name_the_row(text: str, needle: str) -> None:
    with pytest.raises(WaypointsFileError) as info:
        parse_csv_text(text, "w.csv")
    assert needle in str(info.value)


def test_load_file_by_suffix(tmp_path) -> None:
    (tmp_path / "a.csv").write_text("1,2,3\n")
    (tmp_path / "a.yaml").write_text("- [1, 2, 3]\n")
    assert load_waypoints_file(tmp_path / "a.csv").waypoints == ((1.0, 2.0, 3.0),)
    assert load_waypoints_file(tmp_path / "a.yaml").waypoints == ((1.0, 2.0, 3.0),)
    with pytest.raises(WaypointsFileError, match="cannot read the file"):
        load_waypoints_file(tmp_path / "missing.yaml")


def test_yaml_start_is_read_and_checked() -> None:
    wl = parse_yaml_text("start: [0.0, 1.5, 1.4]\nwaypoints:\n  - [0.5, 1.5, 1.4]\n")
    assert wl.start == (0.0, 1.5, 1.4) and wl.waypoints == ((0.5, 1.5, 1.4),)
    with pytest.raises(WaypointsFileError, match="line 1: start has 2 values, the waypoints 3"):
        parse_yaml_text("start: [0.0, 1.5]\nwaypoints:\n  - [0.5, 1.5, 1.4]\n", "f.yaml")
    assert parse_yaml_text("- [0.5, 1.5, 1.4]\n").start is None


def test_the_installed_demo_path() -> None:
    from kbcrane_path.waypoints_file import load_demo_path

    demo = load_demo_path()
    assert demo.start == (0.0, 1.5, 1.4) and len(demo.waypoints) == 7 and demo.waypoints[-1] == demo.start

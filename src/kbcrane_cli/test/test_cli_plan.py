"""``kbcrane plan`` (offline) and what it reports: segment times, the actuator setting each one
(eq 24), speeds (eq 25, 27) and pump flow. No ROS node is started."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from kbcrane_base.params_file import load_node_params
from kbcrane_base.share import default_crane_file
from kbcrane_cli.main import main
from kbcrane_path.plan_report import L_PER_MIN, format_plan, plan_report
from kbcrane_path.planner import Plan, PlannerConfig, plan_waypoints

CFG = PlannerConfig.from_params(load_node_params("kbcrane_path_node"))
START = [0.0, 1.50, 1.40]
LO = np.asarray(CFG.limits.position_min)
HI = np.asarray(CFG.limits.position_max)


def _budget_cfg(budget: float) -> PlannerConfig:
    params = load_node_params("kbcrane_path_node")
    params["pump_flow_max"] = budget
    return PlannerConfig.from_params(params)


def test_the_slowest_actuator_sets_the_segment_time() -> None:
    # Segment 1 moves the slew far (omega_n 1 rad/s: 6 s ramps, eq 17), segment 2 only the main
    # cylinder, segment 3 the knuckle a long way and the others a little.
    wps = [[0.6, 1.50, 1.40], [0.6, 1.62, 1.40], [0.58, 1.61, 1.57]]
    plan = plan_waypoints(START, wps, CFG)
    assert plan.limiting_actuator.tolist() == [0, 1, 2]
    # eq 24: T~ is the limiting actuator's own T^, and no other actuator's T^ is larger.
    for k, i in enumerate(plan.limiting_actuator):
        assert plan.segment_times[k] == plan.min_times[k, i] == plan.min_times[k].max()
    report = plan_report(plan, CFG.limits.names, CFG.limits.units)
    assert [s["limited_by"] for s in report["segments"]] == ["slew", "main", "knuckle"]
    assert report["duration"] == plan.duration
    assert report["segments"][1]["peak_velocity"][0] == 0.0  # the slew holds in segment 2


def test_a_stretched_segment_names_the_pump_budget() -> None:
    wps = [[1.0, 1.67, 1.55], [1.0, 1.67, 1.55], [1.01, 1.67, 1.55]]
    start = [-1.0, 1.33, 1.25]
    free = plan_waypoints(start, wps, _budget_cfg(1.0))  # budget far above the peak: no stretch
    cfg = _budget_cfg(0.3 * free.peak_flow)
    plan = plan_waypoints(start, wps, cfg)
    assert plan.segment_times[0] > free.segment_times[0]
    limiting = plan.limiting_actuator.tolist()
    assert limiting[0] == -1  # stretched by the budget
    assert limiting[2] >= 0  # the small last move fits the budget: an actuator sets it
    report = plan_report(plan, cfg.limits.names, cfg.limits.units, cfg.pump_flow_max)
    assert report["segments"][0]["limited_by"] == "pump budget"
    assert report["segments"][0]["peak_flow"] == pytest.approx(cfg.pump_flow_max, rel=1e-6)
    text = format_plan(report)
    assert f"budget_l_min={cfg.pump_flow_max * L_PER_MIN:.1f}" in text.splitlines()[0]
    assert "segment 1: " in text and "set by pump budget" in text


position = st.floats(0.0, 1.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(position, position, position), min_size=1, max_size=6), st.floats(0.05, 1.0))
def test_limiting_actuator_invariants(fractions, scale) -> None:
    wps = [LO + np.asarray(f) * (HI - LO) for f in fractions]
    plan = plan_waypoints(START, wps, CFG, speed_scale=scale)
    limiting = plan.limiting_actuator
    assert limiting.shape == (len(wps),) and (limiting >= 0).all()  # no budget in the file
    rows = np.arange(len(wps))
    np.testing.assert_array_equal(plan.segment_times, plan.min_times[rows, limiting])
    assert (plan.min_times <= plan.segment_times[:, None]).all()


def test_stop_and_hold_plans_have_no_limiting_actuator() -> None:
    plan = plan_waypoints(START, [[0.3, 1.5, 1.4]], CFG)
    assert plan.stop_at(2.0).limiting_actuator is None
    assert Plan.hold(START, CFG).limiting_actuator is None
    with pytest.raises(ValueError, match="not a path plan"):
        plan_report(plan.stop_at(2.0), CFG.limits.names, CFG.limits.units)


# ---------------------------------------------------------------------------------- CLI
def test_cli_prints_the_plan_the_path_node_would_make(capsys) -> None:
    wps = [[0.4, 1.56, 1.34], [-0.2, 1.47, 1.43]]
    expected = plan_waypoints(START, wps, CFG)
    rc = main(["plan", "--from", "0,1.5,1.4", "0.4,1.56,1.34", "-0.2,1.47,1.43"])
    out = capsys.readouterr().out.splitlines()
    assert rc == 0
    assert out[0] == f"planned duration={expected.duration:.3f} segments=2 speed_scale=1 peak_flow_l_min=" + (
        f"{expected.peak_flow * L_PER_MIN:.1f}"
    )
    assert out[1] == "  from [0.000 rad, 1.500 m, 1.400 m]"
    assert out[2].startswith(f"  segment 1: {expected.segment_times[0]:.3f} s, set by slew; to [0.400 rad, 1.560 m")
    assert len(out) == 4


def test_cli_json_and_a_file_and_the_speed_scale(tmp_path: Path, capsys) -> None:
    goal = tmp_path / "goal.yaml"
    goal.write_text(yaml.safe_dump({"speed_scale": 0.5, "waypoints": [[-0.3, 1.52, 1.42]]}))
    rc = main(["plan", "--from", "-0.1,1.5,1.4", "--file", str(goal), "--json"])
    assert rc == 0
    report = json.loads(capsys.readouterr().out)
    expected = plan_waypoints([-0.1, 1.5, 1.4], [[-0.3, 1.52, 1.42]], CFG, speed_scale=0.5)
    assert report["duration"] == pytest.approx(expected.duration, rel=1e-12)
    assert report["speed_scale"] == 0.5 and report["start"] == [-0.1, 1.5, 1.4]
    assert report["names"] == ["slew", "main", "knuckle"] and report["pump_flow_max"] is None
    assert main(["plan", "--from", "-0.1,1.5,1.4", "--file", str(goal), "-s", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["speed_scale"] == 1.0  # the option beats the file


def test_cli_another_crane_file(tmp_path: Path, capsys) -> None:
    doc = yaml.safe_load(default_crane_file().read_text())
    doc["/**/kbcrane_path_node"]["ros__parameters"]["pump_flow_max"] = 2.0e-4
    crane = tmp_path / "crane.yaml"
    crane.write_text(yaml.safe_dump(doc))
    assert main(["plan", "--from", "-1,1.33,1.25", "--params", str(crane), "1,1.67,1.55"]) == 0
    out = capsys.readouterr().out
    assert "budget_l_min=12.0" in out.splitlines()[0] and "set by pump budget" in out


def test_cli_shows_the_time_sway_suppression_adds(tmp_path: Path, capsys) -> None:
    """Issue #18: with a rope and sway_suppression in the crane file, the added time (zvd: one
    pendulum period per segment, 2 pi sqrt(3 / 9.81) = 3.475 s here) on the first line and its own."""
    doc = yaml.safe_load(default_crane_file().read_text())
    doc["/**"]["ros__parameters"]["rope_length"] = 3.0
    doc["/**/kbcrane_path_node"]["ros__parameters"]["sway_suppression"] = True
    crane = tmp_path / "crane.yaml"
    crane.write_text(yaml.safe_dump(doc))
    assert main(["plan", "--from", "0,1.5,1.4", "--params", str(crane), "0.4,1.56,1.34", "0.1,1.5,1.4"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "sway_added_s=6.949" in out[0], out[0]
    assert out[1].startswith("  sway suppression for a pendulum period of 3.475 s: +6.949 s over the paper's"), out[1]
    assert main(["plan", "--from", "0,1.5,1.4", "--params", str(crane), "--json", "0.4,1.56,1.34"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["sway_added_time"] == pytest.approx(report["sway_period"], rel=1e-12)


@pytest.mark.parametrize(
    ("argv", "rc", "where", "message"),
    [
        (["--from", "0,1.5,1.4", "9,1.56,1.34"], 1, "out", "rejected: waypoint 0: slew = 9 rad is above position_max 1.5 rad"),
        (["--from", "0,1.5,1.4", "0.1,1.5,1.4", "0.2,1.5"], 2, "err", "waypoint 2 ('0.2,1.5'): 2 values, expected 3"),
        (["--from", "0,1.5", "0.4,1.56,1.34"], 2, "err", "--from: start position has 2 values, expected 3"),
        (["--from", "0,1.5,abc", "0.4,1.56,1.34"], 2, "err", "--from ('0,1.5,abc'): 'abc' is not a number"),
        (["--from", "0,1.5,1.4", "-s", "2", "0.4,1.56,1.34"], 1, "out", "speed_scale must be in (0, 1], got 2"),
        (["--from", "0,1.5,1.4", "--params", "/nonexistent.yaml", "0.4,1.5,1.4"], 2, "err",
         "cannot read parameters file /nonexistent.yaml"),
        (["--from", "0,1.5,1.4"], 2, "err", "no waypoints"),
    ],
)
def test_cli_bad_input_names_the_problem(argv, rc, where, message, capsys) -> None:
    assert main(["plan", *argv]) == rc
    captured = capsys.readouterr()
    assert message in (captured.out if where == "out" else captured.err)


def test_cli_from_is_required_unless_the_file_has_a_start(capsys, tmp_path) -> None:
    assert main(["plan", "0.4,1.56,1.34"]) == 2
    assert "--from X,Y,Z is needed" in capsys.readouterr().err
    no_start = tmp_path / "w.yaml"
    no_start.write_text("waypoints:\n  - [0.4, 1.56, 1.34]\n")
    assert main(["plan", "--file", str(no_start)]) == 2


def test_cli_plans_a_file_from_its_start(capsys) -> None:
    """The installed demo path carries its start: ``kbcrane plan --file`` needs no --from."""
    from kbcrane_base.share import demo_path_file
    from kbcrane_path.waypoints_file import load_demo_path

    demo = load_demo_path()
    assert main(["plan", "--file", str(demo_path_file()), "--json"]) == 0
    from_file = json.loads(capsys.readouterr().out)
    assert main(["plan", "--file", str(demo_path_file()), "--from", ",".join(map(str, demo.start)), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == from_file
    assert len(from_file["segments"]) == 7

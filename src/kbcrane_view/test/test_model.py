"""The view's model: decimation, trails, the planned path, the page's JSON."""

from __future__ import annotations

import json
import math

import pytest

from kbcrane_view.model import PointTrail, RateLimiter, StatusInfo, ViewModel


def test_rate_limiter_keeps_the_rate_on_absolute_deadlines_and_skips_missed_frames():
    lim = RateLimiter(30.0)
    # polled every ms for 10 s: 300 frames, not one more
    frames = sum(lim.due(k * 0.001) for k in range(10_000))
    assert frames == 300
    lim = RateLimiter(30.0)
    assert lim.due(0.0)
    assert not lim.due(0.01)
    assert lim.due(5.0)  # after a stall: one frame, then the rate again (no burst)
    assert not lim.due(5.001)
    assert lim.wait_time(5.001) == pytest.approx(1 / 30 - 0.001)
    with pytest.raises(ValueError):
        RateLimiter(0.0)


def test_trail_keeps_points_a_step_apart_and_is_bounded():
    trail = PointTrail(max_points=10, min_step=0.01)
    assert trail.add((0, 0, 0))
    assert not trail.add((0.005, 0, 0))  # at rest: nothing new
    assert not trail.add((math.nan, 0, 0))
    for k in range(1, 30):
        trail.add((0.02 * k, 0, 0))
    assert len(trail) == 10
    assert trail.points()[-1] == pytest.approx((0.58, 0, 0))


def test_planned_path_follows_x_ref_while_a_goal_moves_and_restarts_with_a_new_goal(geom):
    m = ViewModel(geom)
    hold = ([0.0] * 3, [0.0] * 3, 1)
    m.update_command(*hold, [0.0, 1.5, 1.4])  # no status yet: no plan
    m.update_status(StatusInfo(state=0, goal_id=0))
    m.update_command(*hold, [0.0, 1.5, 1.4])  # idle: no plan
    assert len(m.plan) == 0
    m.update_status(StatusInfo(state=1, goal_id=1))
    for k in range(20):
        m.update_command(*hold, [0.01 * k, 1.5, 1.4])
    assert len(m.plan) == 20
    assert m.setpoint == [0.19, 1.5, 1.4]
    m.update_status(StatusInfo(state=2, goal_id=1))  # stopping: still this goal's path
    m.update_command(*hold, [0.2, 1.5, 1.4])
    m.update_status(StatusInfo(state=3, goal_id=1))  # done: the plan stays drawn
    m.update_command(*hold, [0.3, 1.5, 1.4])
    assert len(m.plan) == 21
    m.update_command([0.0] * 3, [0.0] * 3, 2, [math.nan] * 3)  # NEUTRAL: x_ref is NaN
    m.update_status(StatusInfo(state=1, goal_id=2))
    m.update_command(*hold, [0.2, 1.5, 1.4])
    assert len(m.plan) == 1


def test_page_state_is_json_with_the_positions_status_and_views(geom):
    m = ViewModel(geom, allow_commands=True)
    s = m.page_state(now=0.0)
    assert s["position"] is None and s["status"] is None and "side" not in s
    m.update_state([0.25, 1.51, 1.39], [0.1, 0.0, 0.0], now=10.0)
    m.update_command([0.5, 0.0, -0.1], [0.001, math.nan, 0.0], state=0, position_reference=[0.251, 1.51, 1.39])
    m.update_status(StatusInfo(state=2, goal_id=3, segment=1, segment_count=4, elapsed=1.0, planned=9.0))
    m.update_diagnostics([{"name": "kbcrane_control_node: loop", "level": 1, "message": "slow"}])
    s = json.loads(json.dumps(m.page_state(now=10.5), allow_nan=False))
    assert s["position"] == [0.25, 1.51, 1.39]
    assert s["error"] == [0.001, None, 0.0]  # NaN is null in JSON
    assert s["valve_state"] == "RUN"
    assert s["setpoint"] == [0.251, 1.51, 1.39]
    assert s["status"]["state"] == "STOPPING" and s["status"]["goal_id"] == 3
    assert s["state_age"] == pytest.approx(0.5)
    assert s["commands"] is True
    assert s["diagnostics"] == [{"name": "kbcrane_control_node: loop", "level": "WARN", "message": "slow"}]
    assert s["tool"] == pytest.approx(list(m.pose.tool), abs=1e-4)
    assert set(s["side"]) == {"column", "main_boom", "knuckle_boom", "main_cylinder", "knuckle_cylinder"}
    assert len(s["trail"]["top"]) == 1


def test_the_payload_swings_with_payload_state(geom):
    """update_sway moves the drawn payload sideways (top view), the page carries the angles."""
    roped = geom.__class__(**{**geom.__dict__, "payload_mass": 200.0, "rope_length": 3.0})
    m = ViewModel(roped)
    m.update_state((0.0, 1.5, 1.4), now=1.0)
    still = m.page_state(now=1.0)
    m.update_sway((0.0, 0.2))
    m.update_sway((float("nan"), 0.0))  # ignored
    m.update_state((0.0, 1.5, 1.4), now=1.1)
    swung = m.page_state(now=1.1)
    assert still["top"]["rope"][1][1] == pytest.approx(still["top"]["rope"][0][1], abs=1e-4)  # straight down
    assert swung["top"]["rope"][1][1] - swung["top"]["rope"][0][1] == pytest.approx(3.0 * math.sin(0.2), abs=1e-3)
    assert swung["sway"] == [0.0, 0.2]

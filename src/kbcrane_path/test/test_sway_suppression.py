"""sway_suppression (issue #18): segment profiles that leave a pendulum of the rope's length no
residual sway, still synchronized (eq 24), within a_max (eq 17) and the speed limits (eq 9)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kbcrane_base.params_file import load_node_params
from kbcrane_path.planner import SWAY_METHODS, ConfigError, PlannerConfig, pendulum_period, plan_waypoints
from kbcrane_path.waypoints_file import load_demo_path

DT = 0.001


@pytest.fixture(scope="module")
def paper() -> PlannerConfig:
    return PlannerConfig.from_params(load_node_params("kbcrane_path_node"))


def _suppressed(cfg: PlannerConfig, rope: float = 3.0, method: str = SWAY_METHODS[0]) -> PlannerConfig:
    return dataclasses.replace(cfg, rope_length=rope, sway_suppression=True, sway_method=method)


def _waypoints(cfg: PlannerConfig, seed: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    lo = np.asarray(cfg.limits.position_min)
    hi = np.asarray(cfg.limits.position_max)
    pts = rng.uniform(lo, hi, (m + 1, lo.size))
    # Some actuators still in some segments, and some short moves (triangle profiles).
    still = rng.random((m, lo.size)) < 0.2
    for k in range(m):
        pts[k + 1] = np.where(still[k], pts[k], pts[k + 1])
        if rng.random() < 0.3:
            pts[k + 1] = pts[k] + 0.05 * (pts[k + 1] - pts[k])
    return pts[0], pts[1:]


def _residual(v: np.ndarray, omega: float) -> np.ndarray:
    """Residual swing amplitude (per unit) of an undamped oscillator at ``omega`` driven by the
    acceleration whose velocity is ``v`` (T, N), starting and ending at rest: |int a e^{i w t}|
    = w |int v e^{i w t}| (by parts) [m/s or rad/s]."""
    t = np.arange(v.shape[0]) * DT
    return omega * np.abs((v * np.exp(1j * omega * t)[:, None]).sum(axis=0) * DT)


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 4), rope=st.floats(0.5, 10.0), scale=st.sampled_from([1.0, 0.5]),
       method=st.sampled_from(SWAY_METHODS))
def test_suppressed_plans_are_synchronized_and_within_the_limits(paper, seed, m, rope, scale, method) -> None:
    cfg = _suppressed(paper, rope, method)
    start, wps = _waypoints(paper, seed, m)
    plan = plan_waypoints(start, wps, cfg, speed_scale=scale)
    ref = plan_waypoints(start, wps, paper, speed_scale=scale)
    assert plan.sway_period == pytest.approx(pendulum_period(rope))
    assert plan.duration >= ref.duration - 1e-9
    assert plan.unsuppressed_duration == pytest.approx(ref.duration)
    # Each segment: every actuator starts and ends it at standstill on the waypoints (eq 24:
    # one timing for all), exactly at the segment's end.
    ends = plan.segment_start_times
    for k in range(plan.segment_count):
        for t, target in ((ends[k], start if k == 0 else wps[k - 1]), (ends[k + 1], wps[k])):
            pos, vel, _ = plan.sample(t)
            np.testing.assert_allclose(pos, target, atol=1e-9)
            np.testing.assert_allclose(vel, 0.0, atol=1e-9)
    # Speeds (eq 9) and accelerations (eq 17) over the whole plan, both directions.
    ts = np.arange(0.0, plan.duration + DT, DT)
    _, v = plan.sample_many(ts)
    v_lim = np.where(v > 0, cfg.v_limit(np.ones(v.shape[1], bool)), cfg.v_limit(np.zeros(v.shape[1], bool))) * scale
    assert np.all(np.abs(v) <= v_lim * (1 + 1e-9) + 1e-12)
    acc = np.diff(v, axis=0) / DT
    a_lim = np.maximum(cfg.a_limit(np.ones(v.shape[1], bool)), cfg.a_limit(np.zeros(v.shape[1], bool))) * scale
    assert np.all(np.abs(acc) <= a_lim * (1 + 1e-6) + 1e-9)
    # The sample_into path (the node's 500 Hz loop) and the vectorized one agree.
    pos_many, vel_many = plan.sample_many(ts[::499])
    for j, t in enumerate(ts[::499]):
        p1, v1, _ = plan.sample(t)
        np.testing.assert_allclose(p1, pos_many[j], atol=1e-12)
        np.testing.assert_allclose(v1, vel_many[j], atol=1e-12)


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 3), rope=st.floats(1.0, 8.0), method=st.sampled_from(SWAY_METHODS))
def test_no_residual_sway_per_actuator_and_segment(paper, seed, m, rope, method) -> None:
    """The linear pendulum's residual after each segment, from each actuator's acceleration
    (the tool point's acceleration is their sum through the Jacobian): nil with suppression,
    where the paper's segments leave some."""
    omega = 2.0 * math.pi / pendulum_period(rope)
    start, wps = _waypoints(paper, seed, m)
    plan = plan_waypoints(start, wps, _suppressed(paper, rope, method))
    for k in range(plan.segment_count):
        t0, t1 = plan.segment_start_times[k], plan.segment_start_times[k + 1]
        _, v = plan.sample_many(np.arange(t0, t1, DT))
        res = _residual(v, omega)
        a = plan.segment_acceleration[k]
        # Discretization only (1 ms samples of 1-10 s pulses): below 1 % of a / omega, the
        # scale of what the paper's segments leave (test_paper_segments_do_leave_sway).
        assert np.all(res <= 0.01 * a / omega + 1e-9), (k, res, a / omega)


def test_paper_segments_do_leave_sway(paper) -> None:
    """The property above is not trivial: on the demo path the paper's segments leave a residual
    of the order of a / omega."""
    demo = load_demo_path()
    omega = 2.0 * math.pi / pendulum_period(3.0)
    plan = plan_waypoints(demo.start, demo.waypoints, paper)
    worst = 0.0
    for k in range(plan.segment_count):
        t0, t1 = plan.segment_start_times[k], plan.segment_start_times[k + 1]
        _, v = plan.sample_many(np.arange(t0, t1, DT))
        worst = max(worst, float((_residual(v, omega) / (plan.segment_acceleration[k] / omega + 1e-12)).max()))
    assert worst > 0.3


def test_off_or_no_rope_is_the_paper(paper) -> None:
    demo = load_demo_path()
    ref = plan_waypoints(demo.start, demo.waypoints, paper)
    for cfg in (dataclasses.replace(paper, rope_length=3.0), dataclasses.replace(paper, sway_suppression=True)):
        plan = plan_waypoints(demo.start, demo.waypoints, cfg)
        assert plan.sway_period == 0.0
        np.testing.assert_array_equal(plan.segment_times, ref.segment_times)
        ts = np.linspace(0.0, ref.duration, 777)
        np.testing.assert_array_equal(plan.sample_many(ts)[0], ref.sample_many(ts)[0])


@pytest.mark.parametrize("method", SWAY_METHODS)
def test_added_time_per_segment(paper, method) -> None:
    """What each method adds to the paper's plan of the demo path (7 segments, L = 3 m): the
    shapers their length per segment exactly, the ramps at most two periods per segment."""
    demo = load_demo_path()
    ref = plan_waypoints(demo.start, demo.waypoints, paper)
    plan = plan_waypoints(demo.start, demo.waypoints, _suppressed(paper, 3.0, method))
    period = pendulum_period(3.0)
    added = plan.segment_times - ref.segment_times
    print(f"{method}: demo path {ref.duration:.2f} s -> {plan.duration:.2f} s ({plan.duration / ref.duration:.3f}x)")
    shaper = {"zvd": period, "zv": 0.5 * period, "ramps": 0.0, "ramps+zv": 0.5 * period, "spacing": 0.0,
              "spacing+zv": 0.5 * period, "spacing+zv_booms": 0.0, "spacing+zv_fit": 0.0}[method]
    timed = method.startswith(("ramps", "spacing"))
    assert np.all(added >= shaper - 1e-9)
    assert np.all(added <= shaper + (2.0 * period if timed else 0.0) + 1e-9)
    assert plan.duration - plan.unsuppressed_duration == pytest.approx(added.sum())


def test_stop_during_a_suppressed_plan(paper) -> None:
    """A controlled stop from a suppressed plan decelerates within a_max and holds."""
    demo = load_demo_path()
    plan = plan_waypoints(demo.start, demo.waypoints, _suppressed(paper, 3.0))
    t = 0.37 * plan.duration
    pos, vel, _ = plan.sample(t)
    stop = plan.stop_at(t)
    p0, v0, _ = stop.sample(0.0)
    np.testing.assert_allclose(p0, pos, atol=1e-12)
    np.testing.assert_allclose(v0, vel, atol=1e-12)
    _, v_end, _ = stop.sample(stop.duration)
    assert np.all(v_end == 0.0)


def test_config_validation(paper) -> None:
    with pytest.raises(ConfigError, match="rope_length"):
        dataclasses.replace(paper, rope_length=-1.0)
    with pytest.raises(ConfigError, match="sway_suppression"):
        dataclasses.replace(paper, sway_suppression="yes")
    raw = dict(load_node_params("kbcrane_path_node"))
    raw["sway_suppression"] = 1
    with pytest.raises(ConfigError, match="sway_suppression"):
        PlannerConfig.from_params(raw)
    raw["sway_suppression"] = True
    raw["rope_length"] = True
    with pytest.raises(ConfigError, match="rope_length"):
        PlannerConfig.from_params(raw)
    raw["rope_length"] = 2.0
    raw["sway_method"] = "magic"
    with pytest.raises(ConfigError, match="sway_method"):
        PlannerConfig.from_params(raw)
    raw["sway_method"] = "zv"
    cfg = PlannerConfig.from_params(raw)
    assert cfg.sway_period == pytest.approx(2.0 * math.pi * math.sqrt(2.0 / 9.81))


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 4), rope=st.floats(0.5, 10.0))
def test_spacing_is_never_slower_than_ramps(paper, seed, m, rope) -> None:
    """spacing offers every actuator the ramps' option too, so no segment of it is longer; where
    its own spacing fits, it is shorter (the random lists of bench_sway: 1.05x of the paper's
    time mean against 1.11x for ramps)."""
    start, wps = _waypoints(paper, seed, m)
    ramps = plan_waypoints(start, wps, _suppressed(paper, rope, "ramps"))
    spacing = plan_waypoints(start, wps, _suppressed(paper, rope, "spacing"))
    assert np.all(spacing.segment_times <= ramps.segment_times * (1 + 1e-9) + 1e-9)


def test_spacing_on_a_short_slew_segment(paper) -> None:
    """A slew-only move too short for its ramps (a triangle, eq 22) takes the first spacing
    that fits: the slow-down starts one period after the speed-up, the ramp dx / (a T_p)."""
    period = pendulum_period(3.0)
    a = float(paper.a_limit(np.ones(3, bool))[0])
    dx = 0.8 * a * period**2  # sqrt(dx / a) < T_p: the paper's triangle has ramps under a period
    start = np.asarray(paper.limits.position_min) + 0.1
    plan = plan_waypoints(start, [start + np.array([dx, 0.0, 0.0])], _suppressed(paper, 3.0, "spacing"))
    ramp = dx / (a * period)
    assert plan.ramp_times[0, 0] == pytest.approx(ramp)
    assert plan.duration == pytest.approx(period + ramp)
    assert plan.unsuppressed_duration == pytest.approx(2.0 * math.sqrt(dx / a))


def test_spacing_in_blocks_of_segments_is_the_same_plan(paper, monkeypatch) -> None:
    """sway_free_spacing tests its candidates a block of segments at a time (a long list on a
    short rope would otherwise build a (segments x candidates x actuators x spacings) array of
    GBs): any block size gives the same plan."""
    import kbcrane_path.planner as planner

    start, wps = _waypoints(paper, 5, 40)
    cfg = _suppressed(paper, 1.0, "spacing")
    whole = plan_waypoints(start, wps, cfg)
    monkeypatch.setattr(planner, "_SPACING_TEST_SIZE", 50)  # one segment per block
    blocks = plan_waypoints(start, wps, cfg)
    np.testing.assert_array_equal(blocks.segment_times, whole.segment_times)
    np.testing.assert_array_equal(blocks.ramp_times, whole.ramp_times)


def _gain_drift_residual(v: np.ndarray, omega: float, drift: float) -> np.ndarray:
    """:func:`_residual` of the tool's motion when an actuator's gain to the tool (the
    linkage's Jacobian) changes by ``drift`` (relative) linearly over the segment."""
    ramp = 1.0 + drift * np.linspace(0.0, 1.0, v.shape[0])[:, None]
    return _residual(v * ramp, omega)


def test_spacing_zv_booms_cancels_each_booms_ramp_where_spacing_does_not(paper) -> None:
    """Why spacing+zv_booms: spacing cancels a ramp's swing against the other ramp's, so a
    Jacobian that differs between the segment's ends leaves a swing; ZV on the booms cancels
    each ramp within T_p / 2. A boom move with its gain 30 % higher at the end: spacing leaves
    a residual of the order of the drift, spacing+zv_booms nearly none; the slew (not shaped)
    keeps spacing's profile, and both leave the undrifted pendulum still."""
    rope = 3.0
    omega = 2.0 * math.pi / pendulum_period(rope)
    start = np.array([0.0, 1.40, 1.30])
    wp = np.array([[0.3, 1.52, 1.45]])
    plans = {m: plan_waypoints(start, wp, _suppressed(paper, rope, m)) for m in ("spacing", "spacing+zv_booms")}
    res = {}
    for m, plan in plans.items():
        _, v = plan.sample_many(np.arange(0.0, plan.duration, DT))
        a = plan.segment_acceleration[0]
        assert np.all(_residual(v, omega) <= 0.01 * a / omega + 1e-9), m
        res[m] = _gain_drift_residual(v, omega, 0.3) / (a / omega)
    print(res)
    assert np.all(res["spacing"][1:] > 0.05)  # the booms: a swing of the order of the drift
    assert np.all(res["spacing+zv_booms"][1:] < 0.35 * res["spacing"][1:])  # measured 0.25, 0.06
    # the slew's row is spacing's (the same velocity profile over the segment's first T~)
    sp, zb = plans["spacing"], plans["spacing+zv_booms"]
    assert zb.duration >= sp.duration - 1e-9
    ts = np.arange(0.0, sp.duration, 0.01)
    if zb.duration == pytest.approx(sp.duration):
        np.testing.assert_allclose(zb.sample_many(ts)[1][:, 0], sp.sample_many(ts)[1][:, 0], atol=1e-12)


def test_spacing_zv_booms_needs_a_slew(paper) -> None:
    limits = dataclasses.replace(paper.limits, names=("swing", "main", "knuckle"))
    with pytest.raises(ConfigError, match="needs an actuator named 'slew'"):
        dataclasses.replace(paper, limits=limits, rope_length=3.0, sway_suppression=True, sway_method="spacing+zv_booms")



def test_zv_everywhere_within_switches_the_shortest_segments_first() -> None:
    """spacing+zv_fit's choice: ZV on every actuator while the plan fits the factor; past it the
    shortest segments by the paper take ZV on the booms only, no more of them than needed."""
    from kbcrane_path.planner import zv_everywhere_within

    paper_time = np.array([10.0, 2.0, 6.0, 3.0])
    every_time = paper_time + 1.0  # ZV everywhere: +1 s each before the shaper
    booms_time = paper_time + np.array([0.2, 0.0, 0.5, 0.0])
    half = 0.5
    # 1.6x fits everything: ZV on every segment
    assert zv_everywhere_within(every_time, booms_time, paper_time, 1.6, half).all()
    # total 27 s against 1.2 x 21 = 25.2 s: the shortest (2 s) saves 1 s, then the 3 s one 1 s
    got = zv_everywhere_within(every_time, booms_time, paper_time, 1.2, half)
    np.testing.assert_array_equal(got, [True, False, True, False])
    chosen = np.where(got, every_time, booms_time) + half
    assert chosen.sum() <= 1.2 * paper_time.sum()
    # nothing fits: every segment that saves time switches, the others keep ZV everywhere
    got = zv_everywhere_within(every_time, np.array([11.0, 2.5, 6.5, 4.0]), paper_time, 1.0, half)
    np.testing.assert_array_equal(got, [True, False, False, True])


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 6), factor=st.floats(1.0, 1.6))
def test_spacing_zv_fit_is_one_of_the_two_per_segment_and_fits_the_factor(paper, seed, m, factor) -> None:
    """Each segment of spacing+zv_fit is that segment of spacing+zv or of spacing+zv_booms, the
    plan within sway_time_factor times the paper's whenever spacing+zv_booms's is; all
    spacing+zv where that fits, all spacing+zv_booms where nothing does."""
    start, wps = _waypoints(paper, seed, m)
    fit_cfg = dataclasses.replace(_suppressed(paper, 3.0, "spacing+zv_fit"), sway_time_factor=factor)
    fit = plan_waypoints(start, wps, fit_cfg)
    every = plan_waypoints(start, wps, _suppressed(paper, 3.0, "spacing+zv"))
    booms = plan_waypoints(start, wps, _suppressed(paper, 3.0, "spacing+zv_booms"))
    ref = plan_waypoints(start, wps, paper)
    for k in range(fit.segment_count):
        pick = every if fit.segment_times[k] == pytest.approx(every.segment_times[k], abs=1e-12) else booms
        assert fit.segment_times[k] == pytest.approx(pick.segment_times[k], abs=1e-12)
        # the same motion over the segment, local time from its start
        tau = np.linspace(0.0, fit.segment_times[k], 97)
        p_fit, v_fit = fit.sample_many(fit.segment_start_times[k] + tau)
        p_pick, v_pick = pick.sample_many(pick.segment_start_times[k] + tau)
        np.testing.assert_allclose(p_fit, p_pick, atol=1e-9)
        np.testing.assert_allclose(v_fit, v_pick, atol=1e-9)
    if every.duration <= factor * ref.duration:
        np.testing.assert_array_equal(fit.segment_times, every.segment_times)
    elif booms.duration <= factor * ref.duration:
        assert fit.duration <= factor * ref.duration * (1 + 1e-12)
    assert fit.duration <= max(every.duration, booms.duration) + 1e-9


def test_sway_time_factor_is_validated(paper) -> None:
    raw = dict(load_node_params("kbcrane_path_node"))
    raw["sway_time_factor"] = 0.9
    with pytest.raises(ConfigError, match="sway_time_factor must be >= 1"):
        PlannerConfig.from_params(raw)
    raw["sway_time_factor"] = "fast"
    with pytest.raises(ConfigError, match="sway_time_factor"):
        PlannerConfig.from_params(raw)
    raw["sway_time_factor"] = 1.3
    assert PlannerConfig.from_params(raw).sway_time_factor == 1.3

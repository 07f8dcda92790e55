"""Path generator core: eqs 18-28 against a scalar transcription of the paper, the choices where
the paper is silent, exact arrival, sampling, controlled stop, flow budget, configuration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kbcrane_base.limits import ActuatorLimits
from kbcrane_base.param_values import ConfigError
from kbcrane_base.params_file import load_node_params
from kbcrane_path.planner import Plan, PlanError, PlannerConfig, plan_waypoints

CFG = PlannerConfig.from_params(load_node_params("kbcrane_path_node"))
LO = np.array(CFG.limits.position_min)
HI = np.array(CFG.limits.position_max)
MID = 0.5 * (LO + HI)
REL = 1e-12  # rounding allowance on limit checks


def paper_segment(x_from: list[float], x_to: list[float], cfg: PlannerConfig, scale: float = 1.0):
    """Eqs 19-25 transcribed literally, one actuator at a time (the test's reference).

    Returns T~, and per actuator (T^_r, v^, sign).
    """
    lim = cfg.limits
    t_hat, tr_hat, dxs, signs, vmax = [], [], [], [], []
    for i in range(lim.n):
        d = x_to[i] - x_from[i]
        dx = abs(d)  # eq 19
        out = d > 0
        v = scale * lim.u_threshold * (lim.v_max_out[i] if out else lim.v_max_in[i])  # eq 9
        a = lim.omega_n[i] * v / 6.0  # eq 17
        tr = v / a  # eq 20
        t = (dx + tr * v) / v  # eq 21
        if tr > t / 2:  # eq 22, 23
            th = 2 * math.sqrt(dx / a)
            trh = th / 2
        else:
            th, trh = t, tr
        t_hat.append(th)
        tr_hat.append(trh)
        dxs.append(dx)
        signs.append(math.copysign(1.0, d) if d != 0 else 0.0)
        vmax.append(v)
    t_common = max(t_hat)  # eq 24
    v_hat = [dxs[i] / (t_common - tr_hat[i]) if dxs[i] > 0 else 0.0 for i in range(lim.n)]  # eq 25
    return t_common, tr_hat, v_hat, signs


def limits_for(
    n: int, v_out: list[float], v_in: list[float], omega: list[float], lo: float = -2.0, hi: float = 2.0
) -> PlannerConfig:
    lim = ActuatorLimits(
        names=tuple(f"a{i}" for i in range(n)),
        units=tuple("m" for _ in range(n)),
        v_max_out=tuple(v_out),
        v_max_in=tuple(v_in),
        u_threshold=0.8,
        omega_n=tuple(omega),
        position_min=tuple(lo for _ in range(n)),
        position_max=tuple(hi for _ in range(n)),
    )
    return PlannerConfig(limits=lim)


# ----------------------------------------------------------------------------- equations
def test_limits_follow_eq9_and_eq17_from_tables() -> None:
    # Table 2 derated by 0.8 (eq 9); eq 17 on the derated speed: T_r = 6 / omega_n (eq 15).
    pos = np.ones(3, dtype=bool)
    np.testing.assert_allclose(CFG.v_limit(pos), [0.08, 0.0256, 0.0288])
    np.testing.assert_allclose(CFG.v_limit(~pos), [0.08, 0.0368, 0.0376])
    np.testing.assert_allclose(CFG.v_limit(pos) / CFG.a_limit(pos), [6.0, 1.5, 1.2])
    np.testing.assert_allclose(CFG.v_limit(~pos) / CFG.a_limit(~pos), [6.0, 1.5, 1.2])


# Single-actuator segments of the slew (v = 0.08 rad/s, a = 0.08 / 6): hand-computed times.
SLEW_TABLE = [
    # dx [rad], T~ [s], T^_r [s], v^ [rad/s]
    (1.0, 1.0 / 0.08 + 6.0, 6.0, 0.08),  # trapezoid, eq 21
    (0.48, 12.0, 6.0, 0.08),  # dx = T_r v_max: the boundary, both branches agree
    (0.12, 2 * math.sqrt(0.12 / (0.08 / 6)), math.sqrt(0.12 / (0.08 / 6)), 0.12 / math.sqrt(0.12 / (0.08 / 6))),
]


@pytest.mark.parametrize("dx, t_expected, tr_expected, v_expected", SLEW_TABLE)
def test_single_actuator_times(dx: float, t_expected: float, tr_expected: float, v_expected: float) -> None:
    start = [0.0, MID[1], MID[2]]
    plan = plan_waypoints(start, [[dx, MID[1], MID[2]]], CFG)
    assert plan.duration == pytest.approx(t_expected, rel=1e-12)
    assert plan.ramp_times[0, 0] == pytest.approx(tr_expected, rel=1e-12)
    assert plan.segment_peak_velocity[0, 0] == pytest.approx(v_expected, rel=1e-12)
    # the other two do not move
    assert np.all(plan.segment_peak_velocity[0, 1:] == 0.0)


def test_direction_dependent_limits() -> None:
    # Main cylinder: out 0.8 * 0.032, in 0.8 * 0.046 m/s; a long stroke runs at the top speed.
    up = plan_waypoints([0.0, 1.33, MID[2]], [[0.0, 1.67, MID[2]]], CFG)
    down = plan_waypoints([0.0, 1.67, MID[2]], [[0.0, 1.33, MID[2]]], CFG)
    assert up.segment_peak_velocity[0, 1] == pytest.approx(0.0256, rel=1e-12)
    assert down.segment_peak_velocity[0, 1] == pytest.approx(-0.0368, rel=1e-12)
    assert up.duration == pytest.approx(0.34 / 0.0256 + 1.5, rel=1e-12)
    assert down.duration == pytest.approx(0.34 / 0.0368 + 1.5, rel=1e-12)


def test_triangular_actuator_with_common_time_from_another() -> None:
    """Eq 22/23 choice: the short mover keeps T^_r = T^ / 2 of its own triangle (eq 23) and
    gets v^ from eq 25 with the longer T~: a low trapezoid within both limits."""
    start = [0.0, 1.50, MID[2]]
    plan = plan_waypoints(start, [[1.0, 1.501, MID[2]]], CFG)  # slew long, main 1 mm
    a_main = CFG.a_limit(np.ones(3, dtype=bool))[1]  # extending
    tr_main = math.sqrt(0.001 / a_main)
    t_common = 1.0 / 0.08 + 6.0
    assert plan.duration == pytest.approx(t_common, rel=1e-12)
    assert plan.ramp_times[0, 1] == pytest.approx(tr_main, rel=1e-12)
    v_main = plan.segment_peak_velocity[0, 1]
    assert v_main == pytest.approx(0.001 / (t_common - tr_main), rel=1e-12)
    assert v_main / tr_main <= a_main * (1 + REL)
    assert v_main <= 0.0256


def test_zero_distance_actuator_and_still_segment() -> None:
    """Eq 25 choice for dx = 0: v^ = 0; a segment where nothing moves takes zero time."""
    start = MID.tolist()
    plan = plan_waypoints(start, [start, [0.3, MID[1], MID[2]], [0.3, MID[1], MID[2]]], CFG)
    assert plan.segment_times[0] == 0.0 and plan.segment_times[2] == 0.0
    assert plan.segment_times[1] > 0.0
    assert np.all(plan.segment_peak_velocity[[0, 2]] == 0.0)
    assert np.all(plan.segment_peak_velocity[1, 1:] == 0.0)
    x, v, _ = plan.sample(0.5 * plan.duration)
    assert x[1] == MID[1] and x[2] == MID[2] and v[1] == 0.0 and v[2] == 0.0
    only = plan_waypoints(start, [start], CFG)
    assert only.duration == 0.0
    x, v, k = only.sample(1.0)
    assert np.array_equal(x, MID) and np.all(v == 0.0) and k == 0


def test_speed_scale_keeps_ramp_time() -> None:
    """Speed scale s: v_max -> s v_max, a_max from eq 17 on it, so T_r = 6 / omega_n (eq 15)."""
    start = [0.0, 1.33, 1.23]
    goal = [[1.4, 1.67, 1.57]]
    full = plan_waypoints(start, goal, CFG)
    half = plan_waypoints(start, goal, CFG, speed_scale=0.5)
    np.testing.assert_allclose(half.ramp_times[0], [6.0, 1.5, 1.2], rtol=1e-12)
    assert half.segment_peak_velocity[0, 0] == pytest.approx(0.04, rel=1e-12)
    assert half.duration == pytest.approx(1.4 / 0.04 + 6.0, rel=1e-12)
    assert full.duration == pytest.approx(1.4 / 0.08 + 6.0, rel=1e-12)
    assert half.summary()["speed_scale"] == 0.5


@pytest.mark.parametrize("scale", [0.0, -0.1, 1.0000001, math.nan, math.inf, "fast"])
def test_bad_speed_scale(scale: object) -> None:
    with pytest.raises(PlanError, match="speed_scale"):
        plan_waypoints(MID, [MID], CFG, speed_scale=scale)  # type: ignore[arg-type]


def test_matches_paper_transcription_on_a_fixed_list() -> None:
    wps = [[0.5, 1.60, 1.30], [0.5, 1.60, 1.30], [-0.2, 1.40, 1.50], [-0.21, 1.41, 1.50], [1.4, 1.33, 1.57]]
    start = [0.0, 1.50, 1.40]
    plan = plan_waypoints(start, wps, CFG)
    prev = start
    for k, wp in enumerate(wps):
        t_common, _tr_hat, v_hat, signs = paper_segment(prev, wp, CFG)
        assert plan.segment_times[k] == pytest.approx(t_common, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(plan.segment_peak_velocity[k], np.array(v_hat) * np.array(signs), rtol=1e-12)
        prev = wp


# ----------------------------------------------------------------------------- validation
REJECTS = [
    ([], "waypoint list is empty"),
    ([[0.0, 1.5]], r"waypoint 0 has 2 values, expected 3 \(slew, main, knuckle\)"),
    ([[0.0, 1.5, 1.4], [0.0, 1.5, 1.4, 9.0]], "waypoint 1 has 4 values, expected 3"),
    ([[0.0, 1.5, 1.4], [0.0, math.nan, 1.4]], "waypoint 1: main is NaN"),
    ([[0.0, 1.5, 1.4], [0.0, 1.5, 1.4], [math.inf, 1.5, 1.4]], r"waypoint 2: slew is \+inf"),
    ([[0.0, 1.5, -math.inf]], "waypoint 0: knuckle is -inf"),
    ([[0.0, 1.9, 1.4]], "waypoint 0: main = 1.9 m is above position_max 1.68 m"),
    ([[0.0, 1.5, 1.4], [-1.6, 1.5, 1.4]], "waypoint 1: slew = -1.6 rad is below position_min -1.5 rad"),
    ([[0.0, 1.5, "x"]], "waypoint 0: values must be numbers"),
    ([[0.0, 1.5, 1.4], 7.0], "waypoint 1 has 1 values"),
]


@pytest.mark.parametrize("waypoints, message", REJECTS)
def test_rejects_name_index_and_problem(waypoints: list, message: str) -> None:
    with pytest.raises(PlanError, match=message) as info:
        plan_waypoints(MID, waypoints, CFG)
    if "waypoint " in message and "list" not in message:
        assert info.value.index == int(message.split()[1].rstrip(":"))


def test_too_many_waypoints() -> None:
    wps = np.tile(MID, (CFG.max_waypoints + 1, 1))
    with pytest.raises(PlanError, match="10001 waypoints, more than max_waypoints = 10000"):
        plan_waypoints(MID, wps, CFG)
    assert plan_waypoints(MID, wps[:-1], CFG).segment_count == 10000


def test_limits_are_inclusive() -> None:
    plan = plan_waypoints(MID, [LO, HI], CFG)
    assert np.array_equal(plan.end, HI)


@pytest.mark.parametrize(
    "start, message",
    [([0.0, 1.5], "start position has 2 values, expected 3"), ([0.0, math.nan, 1.4], "start position: main is NaN")],
)
def test_bad_start(start: list, message: str) -> None:
    with pytest.raises(PlanError, match=message):
        plan_waypoints(start, [MID], CFG)


def test_start_outside_limits_is_accepted() -> None:
    # The measured position may sit just past a limit (end stop, noise): the plan moves inward.
    start = [0.0, HI[1] + 0.003, MID[2]]
    plan = plan_waypoints(start, [MID], CFG)
    xs, _ = plan.sample_many(np.linspace(0, plan.duration, 500))
    assert np.all(np.diff(xs[:, 1]) <= 0.0)


# ----------------------------------------------------------------------------- configuration
def test_config_from_file() -> None:
    assert CFG.max_waypoints == 10_000
    assert CFG.pump_flow_max == 0.0 and not CFG.budget_enabled
    assert CFG.has_areas


@pytest.mark.parametrize(
    "override, message",
    [
        ({"max_waypoints": 0}, "max_waypoints must be an integer >= 1"),
        ({"max_waypoints": 2.5}, "max_waypoints"),
        ({"max_waypoints": True}, "max_waypoints"),
        ({"pump_flow_max": -1.0}, "pump_flow_max must be >= 0"),
        ({"pump_flow_max": "lots"}, "pump_flow_max.* must be a number"),
        ({"pump_flow_max": 1e-3, "area_out": None}, "needs area_out and area_in"),
        ({"area_in": [1.0, 2.0]}, "area_in has 2 values, expected 3"),
        ({"area_out": [1.0, 0.0, 1.0]}, "area_out of 'main' must be > 0"),
        ({"v_max_in": [0.1, -0.046, 0.047]}, "v_max_in of 'main' must be > 0"),
        ({"omega_n": [1.0, 4.0]}, "omega_n"),
    ],
)
def test_config_errors_name_the_parameter(override: dict, message: str) -> None:
    params = load_node_params("kbcrane_path_node")
    params.update(override)
    params = {k: v for k, v in params.items() if v is not None}
    with pytest.raises(ConfigError, match=message):
        PlannerConfig.from_params(params)


# ----------------------------------------------------------------------------- exact arrival
def test_exact_arrival_without_drift_over_thousands_of_segments() -> None:
    rng = np.random.default_rng(7)
    wps = rng.uniform(LO, HI, (5000, 3))
    wps[::7] = wps[np.maximum(np.arange(0, 5000, 7) - 1, 0)]  # repeated points: dx = 0 segments
    plan = plan_waypoints(LO, wps, CFG)
    ends = plan.segment_start_times[1:]
    for k in range(0, 5000, 97):
        x, v, seg = plan.sample(float(ends[k]))
        assert np.array_equal(x, wps[k]), k  # bit for bit
        assert np.all(v == 0.0)
    xs, vs = plan.sample_many(ends)
    assert np.array_equal(xs, wps)
    assert np.all(vs == 0.0)
    x, v, seg = plan.sample(plan.duration + 100.0)
    assert np.array_equal(x, wps[-1]) and np.all(v == 0.0) and seg == 4999


def test_sample_clamps_and_matches_sample_many() -> None:
    plan = plan_waypoints(MID, [[0.4, 1.45, 1.3], [-0.3, 1.6, 1.5]], CFG)
    x, v, k = plan.sample(-1.0)
    assert np.array_equal(x, MID) and np.all(v == 0.0) and k == 0
    ts = np.concatenate([[-1.0], np.linspace(0.0, plan.duration, 3001), [plan.duration + 1.0]])
    xs, vs = plan.sample_many(ts)
    out_x, out_v = np.empty(3), np.empty(3)
    for j, t in enumerate(ts):
        k = plan.sample_into(float(t), out_x, out_v)
        np.testing.assert_allclose(out_x, xs[j], rtol=0, atol=1e-15)
        np.testing.assert_allclose(out_v, vs[j], rtol=0, atol=1e-15)
        assert k == plan.segment_at(float(t))


def test_summary_contents() -> None:
    plan = plan_waypoints(MID, [[0.4, 1.45, 1.3], [-0.3, 1.6, 1.5]], CFG)
    s = plan.summary()
    assert s["kind"] == "path" and s["segment_count"] == 2
    assert s["duration"] == pytest.approx(sum(s["segment_times"]))
    assert len(s["peak_velocity_out"]) == 3 and len(s["peak_velocity_in"]) == 3
    assert s["peak_velocity_in"][1] > 0 and s["peak_velocity_out"][1] > 0
    assert s["peak_flow"] == pytest.approx(max(s["segment_peak_flow"]))
    assert np.shape(s["segment_peak_velocity"]) == (2, 3)


# ----------------------------------------------------------------------------- properties
@st.composite
def crane_and_path(draw: st.DrawFn):
    """A random crane (1-4 actuators, asymmetric limits) and a random waypoint list that mixes
    long moves, tiny moves (triangles), repeats (dx = 0) and speed scales."""
    n = draw(st.integers(1, 4))
    speeds = st.floats(0.005, 0.5)
    cfg = limits_for(
        n,
        [draw(speeds) for _ in range(n)],
        [draw(speeds) for _ in range(n)],
        [draw(st.floats(0.5, 20.0)) for _ in range(n)],
    )
    m = draw(st.integers(1, 8))
    # Coordinates on a 1e-6 grid plus tiny moves >= 1e-9: a move of 1e-290 lasts ~1e-145 s,
    # which vanishes against the resolution of the segment start times, so "the sample at
    # that segment's end" would be ill-defined (it is the next waypoint's instant).
    coord = st.floats(-2.0, 2.0).map(lambda v: round(v, 6))
    tiny = st.one_of(st.floats(1e-9, 1e-3), st.floats(-1e-3, -1e-9))
    pts = [draw(st.lists(coord, min_size=n, max_size=n))]
    for _ in range(m):
        kind = draw(st.sampled_from(["far", "tiny", "same", "axis"]))
        prev = pts[-1]
        if kind == "far":
            nxt = draw(st.lists(coord, min_size=n, max_size=n))
        elif kind == "tiny":
            nxt = [p + draw(tiny) if abs(p) < 1.99 else p for p in prev]
        elif kind == "same":
            nxt = list(prev)
        else:
            nxt = list(prev)
            j = draw(st.integers(0, n - 1))
            nxt[j] = draw(coord)
        pts.append(nxt)
    scale = draw(st.sampled_from([1.0, 1.0, 0.5, 0.13]))
    return cfg, pts[0], pts[1:], scale


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(crane_and_path())
def test_profile_properties(case) -> None:
    cfg, start, wps, scale = case
    plan = plan_waypoints(start, wps, cfg, speed_scale=scale)
    wps_a = np.asarray(wps, dtype=float)
    starts = plan.segment_start_times
    prev = np.asarray(start, dtype=float)
    for k in range(plan.segment_count):
        target = wps_a[k]
        d = target - prev
        pos = d > 0
        v_lim = cfg.v_limit(pos) * scale
        a_lim = cfg.a_limit(pos) * scale
        # segment time = eqs 21-24 (independent transcription)
        t_ref, _, v_hat_ref, _signs = paper_segment(prev.tolist(), target.tolist(), cfg, scale)
        assert plan.segment_times[k] == pytest.approx(t_ref, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(np.abs(plan.segment_peak_velocity[k]), v_hat_ref, rtol=1e-9, atol=1e-300)
        # limits on the profile parameters: |v| <= derated v_max of its direction, |a| <= a_max
        assert np.all(np.abs(plan.segment_peak_velocity[k]) <= v_lim * (1 + REL))
        assert np.all(plan.segment_acceleration[k] <= a_lim * (1 + REL))
        t0, t1 = starts[k], starts[k + 1]
        if t1 > t0:
            ts = np.linspace(t0, t1, 401)
            xs, vs = plan.sample_many(ts)
            # the steps between the float times actually sampled (late short segments: uneven)
            dt = np.diff(ts)[:, None]
            # sampled limits (finite differences of a piecewise-linear velocity never exceed a)
            assert np.all(np.abs(vs) <= v_lim * (1 + REL))
            if np.all(dt > 0):
                acc = np.abs(np.diff(vs, axis=0)) / dt
                assert np.all(acc <= a_lim * (1 + 1e-7) + 1e-12)
                # position is continuous and consistent with the velocity (eq 28)
                assert np.all(np.abs(np.diff(xs, axis=0)) <= v_lim * dt * (1 + 1e-7) + 1e-12)
            # no sign change inside a segment; every mover runs on the whole open interval
            moving = d != 0
            assert np.all(vs * np.sign(d) >= 0.0)
            inner = vs[1:-1][:, moving]
            if inner.size:
                assert np.all(inner != 0.0), "an actuator starts late or finishes early"
            # synchronized standstill at both ends, exact arrival
            assert np.all(vs[0] == 0.0) and np.all(vs[-1] == 0.0)
            assert np.array_equal(xs[0], prev) and np.array_equal(xs[-1], target)
            # monotone between the two waypoints
            lo, hi = np.minimum(prev, target), np.maximum(prev, target)
            assert np.all(xs >= lo - 1e-12) and np.all(xs <= hi + 1e-12)
        prev = target


# ----------------------------------------------------------------------------- controlled stop
@settings(max_examples=80, deadline=None)
@given(crane_and_path(), st.floats(0.0, 1.0))
def test_controlled_stop(case, frac: float) -> None:
    cfg, start, wps, scale = case
    plan = plan_waypoints(start, wps, cfg, speed_scale=scale)
    t = frac * plan.duration
    x_now, v_now, k = plan.sample(t)
    stop = plan.stop_at(t)
    assert stop.kind == "stop" and stop.stopped_in_segment == k
    assert np.array_equal(stop.start, x_now)
    x0, v0, _ = stop.sample(0.0)
    np.testing.assert_allclose(x0, x_now, rtol=0, atol=1e-15)
    np.testing.assert_allclose(v0, v_now, rtol=0, atol=1e-15)
    a_full = cfg.a_limit(v_now > 0)
    # each actuator stops in |v| / a_max: the shortest stop within eq 17
    np.testing.assert_allclose(stop.duration, np.max(np.abs(v_now) / a_full), rtol=1e-12, atol=1e-300)
    if stop.duration > 1e-9:  # (a stop from 1e-300 m/s lasts too short to sample)
        ts = np.linspace(0.0, stop.duration, 301)
        _xs, vs = stop.sample_many(ts)
        dt = ts[1] - ts[0]
        assert np.all(np.abs(np.diff(vs, axis=0)) / dt <= a_full * (1 + 1e-7) + 1e-12)
        assert np.all(vs * np.sign(v_now) >= 0.0)  # decelerates, never reverses
    # holds the reached point, which lies between here and the waypoint being approached
    xe, ve, _ = stop.sample(stop.duration + 5.0)
    assert np.all(ve == 0.0) and np.array_equal(xe, stop.end)
    target = plan.waypoints[k]
    lo, hi = np.minimum(x_now, target), np.maximum(x_now, target)
    assert np.all(stop.end >= lo) and np.all(stop.end <= hi)
    np.testing.assert_allclose(stop.end, x_now + v_now * np.abs(v_now) / (2 * a_full), rtol=1e-12, atol=1e-12)
    # stopping a stop changes nothing; stopping after the end holds the last waypoint
    again = stop.stop_at(0.3 * stop.duration)
    np.testing.assert_allclose(again.end, stop.end, rtol=0, atol=1e-12)
    after = plan.stop_at(plan.duration + 1.0)
    assert after.duration == 0.0 and np.array_equal(after.end, plan.end)


def test_stop_at_top_speed_and_hold_plan() -> None:
    plan = plan_waypoints([-1.4, 1.33, 1.23], [[1.4, 1.67, 1.57]], CFG)
    stop = plan.stop_at(15.0)  # slew on its plateau at 0.08 rad/s
    assert stop.duration == pytest.approx(6.0, rel=1e-9)  # 0.08 / (0.08 / 6)
    hold = Plan.hold(MID, CFG)
    assert hold.duration == 0.0 and hold.kind == "hold"
    x, v, k = hold.sample(3.0)
    assert np.array_equal(x, MID) and np.all(v == 0.0) and k == 0
    assert hold.stop_at(1.0).duration == 0.0


# ----------------------------------------------------------------------------- flow budget
def budget_cfg(budget: float) -> PlannerConfig:
    params = load_node_params("kbcrane_path_node")
    params["pump_flow_max"] = budget
    return PlannerConfig.from_params(params)


def sampled_flow(plan: Plan, cfg: PlannerConfig, ts: np.ndarray) -> np.ndarray:
    _, vs = plan.sample_many(ts)
    area = np.where(vs > 0, np.asarray(cfg.area_out), np.asarray(cfg.area_in))
    return (area * np.abs(vs)).sum(axis=1)


def test_peak_flow_is_sum_of_plateaus_and_matches_samples() -> None:
    plan = plan_waypoints([-1.0, 1.33, 1.25], [[1.0, 1.67, 1.55], [0.2, 1.4, 1.3]], CFG)
    for k in range(2):
        ts = np.linspace(plan.segment_start_times[k], plan.segment_start_times[k + 1], 20001)
        q = sampled_flow(plan, CFG, ts)
        assert q.max() <= plan.segment_peak_flow[k] * (1 + 1e-12)
        assert q.max() == pytest.approx(plan.segment_peak_flow[k], rel=1e-6)


@pytest.mark.parametrize("budget", [3.0e-4, 1.0e-4, 2.0e-5])
def test_budget_stretches_to_the_limit(budget: float) -> None:
    cfg = budget_cfg(budget)
    wps = [[1.0, 1.67, 1.55], [0.2, 1.4, 1.3], [0.2, 1.4, 1.3], [0.21, 1.401, 1.3]]
    start = [-1.0, 1.33, 1.25]
    free = plan_waypoints(start, wps, CFG)
    tight = plan_waypoints(start, wps, cfg)
    for k in range(len(wps)):
        assert tight.segment_peak_flow[k] <= budget
        if free.segment_peak_flow[k] > budget:
            # stretched, and minimally so: the budget is met with equality
            assert tight.segment_times[k] > free.segment_times[k]
            assert tight.segment_peak_flow[k] == pytest.approx(budget, rel=1e-9)
        else:
            assert tight.segment_times[k] == free.segment_times[k]
        ts = np.linspace(tight.segment_start_times[k], tight.segment_start_times[k + 1], 5001)
        assert sampled_flow(tight, cfg, ts).max() <= budget * (1 + 1e-12)
    # limits still hold and waypoints are still reached exactly
    assert np.array_equal(tight.sample_many(tight.segment_start_times[1:])[0], np.asarray(wps))


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-1.5, 1.5), st.floats(1.32, 1.68), st.floats(1.22, 1.58)), min_size=1, max_size=6),
    st.floats(1e-5, 5e-4),
)
def test_budget_property(wps: list, budget: float) -> None:
    cfg = budget_cfg(budget)
    plan = plan_waypoints(MID, wps, cfg)
    free = plan_waypoints(MID, wps, CFG)
    assert np.all(plan.segment_peak_flow <= budget)
    assert np.all(plan.segment_times >= free.segment_times)
    stretched = plan.segment_times > free.segment_times
    np.testing.assert_allclose(plan.segment_peak_flow[stretched], budget, rtol=1e-9)

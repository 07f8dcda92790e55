"""External oracle: every segment's duration equals ruckig's time-synchronized minimum duration.

With infinite jerk ruckig plans acceleration-limited (trapezoidal) profiles; given each
segment's direction limits (v_max of eq 9 and a_max of eq 17 for the direction that segment
moves each actuator in, times the speed scale) and standstill at both ends, its synchronized
duration is the time-optimal one, which eqs 21-24 must reproduce. Ruckig is an independent
implementation (PyPI ``ruckig``, pinned in scripts/requirements.txt).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory

from kbcrane_base.limits import ActuatorLimits
from kbcrane_base.params_file import load_node_params
from kbcrane_path.planner import PlannerConfig, plan_waypoints

CFG = PlannerConfig.from_params(load_node_params("kbcrane_path_node"))


def ruckig_durations(start: np.ndarray, wps: np.ndarray, cfg: PlannerConfig, scale: float) -> np.ndarray:
    n = cfg.limits.n
    otg = Ruckig(n)
    traj = Trajectory(n)
    inp = InputParameter(n)
    inp.synchronization = Synchronization.Time
    inp.max_jerk = [math.inf] * n
    inp.current_velocity = [0.0] * n
    inp.current_acceleration = [0.0] * n
    inp.target_velocity = [0.0] * n
    inp.target_acceleration = [0.0] * n
    out = np.empty(len(wps))
    prev = start
    for k, wp in enumerate(wps):
        positive = wp > prev
        v = cfg.v_limit(positive) * scale
        a = cfg.a_limit(positive) * scale
        inp.current_position = prev.tolist()
        inp.target_position = wp.tolist()
        inp.max_velocity = v.tolist()
        inp.min_velocity = (-v).tolist()
        inp.max_acceleration = a.tolist()
        inp.min_acceleration = (-a).tolist()
        result = otg.calculate(inp, traj)
        assert result in (Result.Working, Result.Finished), (k, result)
        out[k] = traj.duration
        prev = wp
    return out


def random_path(rng: np.random.Generator, cfg: PlannerConfig, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Waypoints mixing full-range moves, short moves (triangles), single-axis moves, repeats."""
    lo = np.array(cfg.limits.position_min)
    hi = np.array(cfg.limits.position_max)
    n = lo.size
    pts = [rng.uniform(lo, hi)]
    for _ in range(m):
        prev = pts[-1]
        kind = rng.integers(4)
        if kind == 0:
            nxt = rng.uniform(lo, hi)
        elif kind == 1:
            nxt = np.clip(prev + rng.normal(0.0, 0.002, n) * (hi - lo), lo, hi)
        elif kind == 2:
            nxt = prev.copy()
            j = rng.integers(n)
            nxt[j] = rng.uniform(lo[j], hi[j])
        else:
            nxt = prev.copy() if rng.random() < 0.5 else np.clip(prev + rng.normal(0.0, 0.05, n), lo, hi)
        pts.append(nxt)
    return pts[0], np.array(pts[1:])


@pytest.mark.parametrize("scale", [1.0, 0.35])
def test_segment_durations_match_ruckig_on_crane(scale: float) -> None:
    rng = np.random.default_rng(2020 + int(scale * 100))
    start, wps = random_path(rng, CFG, 1200)
    plan = plan_waypoints(start, wps, CFG, speed_scale=scale)
    expected = ruckig_durations(start, wps, CFG, scale)
    np.testing.assert_allclose(plan.segment_times, expected, rtol=0, atol=1e-6)
    assert plan.segment_count >= 1000


def test_segment_durations_match_ruckig_on_random_cranes() -> None:
    """Random cranes with 1-6 actuators and strongly asymmetric limits, 1000 segments in all."""
    rng = np.random.default_rng(17)
    total = 0
    for n in (1, 2, 3, 4, 5, 6):
        lim = ActuatorLimits(
            names=tuple(f"a{i}" for i in range(n)),
            units=tuple("m" for _ in range(n)),
            v_max_out=tuple(rng.uniform(0.01, 0.5, n)),
            v_max_in=tuple(rng.uniform(0.01, 0.5, n)),
            u_threshold=float(rng.uniform(0.5, 1.0)),
            omega_n=tuple(rng.uniform(0.5, 15.0, n)),
            position_min=tuple(-rng.uniform(0.1, 3.0, n)),
            position_max=tuple(rng.uniform(0.1, 3.0, n)),
        )
        cfg = PlannerConfig(limits=lim)
        start, wps = random_path(rng, cfg, 170)
        plan = plan_waypoints(start, wps, cfg)
        expected = ruckig_durations(start, wps, cfg, 1.0)
        np.testing.assert_allclose(plan.segment_times, expected, rtol=0, atol=1e-6)
        total += plan.segment_count
    assert total >= 1000

"""ROS-free closed loop over the demo path: path core + controller core + sim core at 1 kHz.

The paper's simulation results (Section 5.2) with the Table 4 gains: max |e| < 0.01 m on the
cylinders and < 0.04 rad on the slew (Fig 15), max valve input ~0.8 = u_threshold (Fig 14) and
no long saturation, no oscillation in u (RMS du/dt reported, loosely bounded). One batch run
also carries a second gain set, as the GA tuner runs its population.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from kbcrane_cli.summary import valve_entries_per_segment

pytest.importorskip("kbcrane_sim.plant")

from kbcrane_control.control_law import TABLE4_K_P
from kbcrane_control.tuning.closed_loop import run_closed_loop
from kbcrane_path.waypoints_file import load_demo_path


@pytest.fixture(scope="module")
def demo_run():
    gains = np.array([TABLE4_K_P, np.array(TABLE4_K_P) * 0.5])
    return run_closed_loop(gains, seed=0)


def test_demo_path_meets_paper_tracking(demo_run) -> None:
    r = demo_run
    s = r.summary(0)
    print("\nclosed loop, demo path, Table 4 gains:\n" + json.dumps(s, indent=1))
    print(f"wall {r.wall_time:.1f} s for {r.k} copies x {r.duration:.1f} s ({r.real_time_factor:.0f} crane-s per s)")
    assert r.plan_duration > 60.0 and len(load_demo_path().waypoints) >= 6
    assert r.max_abs_e[0, 0] < 0.04, "slew"
    assert np.all(r.max_abs_e[0, 1:] < 0.01), "cylinders"


def test_demo_path_valve_inputs(demo_run) -> None:
    r = demo_run
    # ~0.8 = u_threshold at the derated top speed (every actuator reaches it on the demo path).
    assert np.all(np.abs(r.max_abs_u_raw[0] - 0.8) <= 0.08), r.max_abs_u_raw[0]
    # Never saturated for long (the paper's lab test saturated "slightly").
    assert np.all(r.longest_saturation[0] <= 0.1), r.longest_saturation[0]
    # No sustained oscillation: a 1 Hz oscillation of amplitude 0.25 would already give ~1.1 /s.
    assert np.all(r.rms_du_raw_dt[0] < 1.5), r.rms_du_raw_dt[0]
    assert np.all(np.isfinite(r.rms_du_dt[0]))


def test_batch_copy_with_other_gains_differs(demo_run) -> None:
    r = demo_run
    assert r.k == 2
    np.testing.assert_allclose(r.k_p[1], np.array(TABLE4_K_P) * 0.5)
    assert r.objective[0] != r.objective[1]
    # Half the P gain tracks worse on the cylinders (the feed-forward carries both).
    assert r.rms_e[1, 1] > r.rms_e[0, 1]


# -- issue 17: the preset beyond the paper on a crane that differs from its file -----------------
def _mismatched_crane(rng: np.random.Generator):
    from kbcrane_base.params_file import load_node_params
    from kbcrane_sim.plant import SimParams

    p = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    return p.replace(
        payload_mass=300.0,
        valve_deadband_out=tuple(np.add(p.valve_deadband_out, rng.uniform(-0.03, 0.03, 3))),
        valve_deadband_in=tuple(np.add(p.valve_deadband_in, rng.uniform(-0.03, 0.03, 3))),
        **{k: tuple(np.multiply(getattr(p, k), 1.3)) for k in ("friction_static", "friction_coulomb", "friction_viscous")},
    )


@pytest.mark.slow
@pytest.mark.parametrize("seed", [5, 11])
def test_preset_beyond_the_paper_on_a_mismatched_crane(seed: int) -> None:
    """Issue 17's "Must show" on the ROS-free closed loop: deadbands off by up to 0.03, 300 kg,
    friction x 1.3, a seeded random waypoint list. Preset: max |e| within 0.02 rad / 5 mm / 5 mm,
    at most 2 valve entries into open per segment, RMS du/dt at most half the paper's, at the
    goal within goal_tolerance after goal_time; the paper's method within 0.04 rad / 0.01 m."""
    from kbcrane_base.params_file import load_node_params, load_with_overrides
    from kbcrane_control.controller import ControllerConfig
    from kbcrane_control.tuning.closed_loop import default_planner_config
    from kbcrane_path.planner import plan_waypoints

    rng = np.random.default_rng(seed)
    sim = _mismatched_crane(rng)
    planner = default_planner_config()
    lo, hi = np.array(planner.limits.position_min), np.array(planner.limits.position_max)
    lo, hi = lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo)
    start = rng.uniform(lo, hi)
    wps = [rng.uniform(lo, hi) for _ in range(2)]
    path = load_node_params("kbcrane_path_node")
    settle = float(path["goal_time"])
    paper = ControllerConfig.from_params(load_node_params("kbcrane_control_node"))
    preset = ControllerConfig.from_params(load_with_overrides("kbcrane_control_node", None, ("beyond_paper.yaml",)))
    runs = {name: run_closed_loop(controller=cfg, sim_params=sim, start=start, waypoints=wps, planner=planner,
                                  settle=settle, record_every=1, seed=seed)
            for name, cfg in (("paper", paper), ("preset", preset))}
    edges = plan_waypoints(start, wps, planner).segment_start_times
    for name, r in runs.items():
        print(name, "max |e|", r.max_abs_e[0], "RMS du/dt", r.rms_du_dt[0], "final |e|", r.final_abs_e[0],
              "entries", valve_entries_per_segment(r.trace.t, r.trace.u[:, 0], edges).max(axis=0))
    p, b = runs["paper"], runs["preset"]
    assert b.max_abs_e[0, 0] <= 0.02 and np.all(b.max_abs_e[0, 1:] <= 0.005), b.max_abs_e[0]
    assert valve_entries_per_segment(b.trace.t, b.trace.u[:, 0], edges).max() <= 2
    assert np.all(b.rms_du_dt[0] <= 0.5 * p.rms_du_dt[0]), (b.rms_du_dt[0], p.rms_du_dt[0])
    # DONE as the path node decides it: within goal_tolerance of the last waypoint at some
    # instant of the goal_time after the plan's end.
    after = b.trace.t >= b.plan_duration
    inside = np.all(np.abs(b.trace.x[after, 0] - wps[-1]) < np.asarray(path["goal_tolerance"]), axis=1)
    assert inside.any(), np.abs(b.trace.x[after, 0] - wps[-1]).min(axis=0)
    assert p.max_abs_e[0, 0] <= 0.04 and np.all(p.max_abs_e[0, 1:] <= 0.01), p.max_abs_e[0]

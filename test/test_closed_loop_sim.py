"""ROS-free closed loop over the demo path: path core + controller core + sim core at 1 kHz.

The paper's simulation results (Section 5.2) with the Table 4 gains: max |e| < 0.01 m on the
cylinders and < 0.04 rad on the slew (Fig 15), max valve input ~0.8 = u_threshold (Fig 14) and
no long saturation, no oscillation in u (RMS du/dt reported, loosely bounded). One batch run
also carries a second gain set, as the GA tuner runs its population.
"""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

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
@functools.cache
def _preset_draws():
    """bench/bench_preset_draws.py as a module (loaded once): the draw and the figures live there."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "bench" / "bench_preset_draws.py"
    spec = importlib.util.spec_from_file_location("bench_preset_draws", path)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_preset_draws"] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


def _check_preset_on_a_mismatched_crane(seed: int) -> None:
    """Issue 17's "Must show" on one seeded draw (bench_preset_draws.draw: deadbands off by up to
    0.03, 300 kg, friction x 1.3, two waypoints). Preset: max |e| within 0.02 rad / 5 mm / 5 mm,
    at most 2 valve entries into open per segment, RMS du/dt at most half the paper's, within
    goal_tolerance of the last waypoint at some instant of goal_time after the plan's end (DONE
    as the path node decides it); the paper's method within 0.04 rad / 0.01 m."""
    figures = _preset_draws().run_draw(seed)
    print(json.dumps(figures))
    assert figures["misses"] == [], figures["misses"]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [5, 10, 11])
def test_preset_beyond_the_paper_on_a_mismatched_crane(seed: int) -> None:
    """Issue 17's "Must show" on the ROS-free closed loop, three seeded draws (seed 10 was the
    worst draw before the error filter: the main 5.2 mm, the knuckle 10 valve entries)."""
    _check_preset_on_a_mismatched_crane(seed)


#: The preset's valve hold in the direction of motion off (the preset before it), and its
#: options at planned rest off.
NO_HOLD = {"motion_hold": [0.0] * 3, "valve_rate_limit": [0.0] * 3}
NO_REST = {"rebound_in": [0.0] * 3, "rest_window": [0.0] * 3}


@pytest.mark.slow
@pytest.mark.parametrize("seed", [50, 51, 59])
def test_rest_options_stop_the_valves_hunting_at_the_goal(seed: int) -> None:
    """The preset's rebound_in and rest_window, with the valve hold off, on draws where without
    them a valve entered open more than twice in a segment at the goal (the main springing back
    1-2 mm each time its lowering valve closed above the goal): with them every limit holds,
    without them not. (With the hold the preset meets every limit on these draws either way.)"""
    draws = _preset_draws()
    base = NO_HOLD
    figures = draws.run_draw(seed, base)
    print(json.dumps(figures))
    assert figures["misses"] == [], figures["misses"]
    without = draws.run_draw(seed, {**base, **NO_REST})
    print(json.dumps(without))
    assert "entries > 2" in without["misses"], without["misses"]


@pytest.mark.slow
def test_a_lowered_boom_springs_back_when_its_valve_closes() -> None:
    """The plant behind rebound_in: the main lowered open loop (300 kg, valve at -0.3 for 1 s),
    then its valve shut: the boom rises 0.5-3 mm in the next second (the counterbalance valve's
    pilot line vents and the piston side's oil expands, eqs 4-5 and 10-13). Raised the same way
    it does not drop back (the main's only counterbalance valve is on its piston side)."""
    from kbcrane_base.params_file import load_node_params
    from kbcrane_control.tuning.closed_loop import default_plant
    from kbcrane_sim.plant import SimParams

    params = SimParams.from_params(load_node_params("kbcrane_sim_node")).replace(payload_mass=300.0)
    moved = {}
    for direction in (-1.0, 1.0):
        plant = default_plant(1, 0, params)
        plant.reset(np.array([0.0, 1.5, 1.4]))
        u = np.zeros((1, 3))
        for _ in range(500):  # settle
            plant.step(u)
        u[0, 1] = 0.3 * direction
        for _ in range(1000):
            plant.step(u)
        u[:] = 0.0
        at_close = float(plant.position[0, 1])
        for _ in range(1000):
            plant.step(u)
        moved[direction] = float(plant.position[0, 1]) - at_close
    print("after closing [mm]: lowered", moved[-1.0] * 1e3, "raised", moved[1.0] * 1e3)
    assert 0.0005 < moved[-1.0] < 0.003
    assert moved[1.0] > -0.0002


@pytest.mark.slow
@pytest.mark.parametrize("seed", [25, 28, 49])
def test_motion_hold_takes_in_the_draws_the_preset_missed(seed: int) -> None:
    """The valve held open in the direction of motion (motion_hold, valve_rate_limit) on draws
    the preset missed without it (bench_preset_draws: 56 of 60 then, 60 of 60 with it): the main
    5.58 / 5.29 / 5.13 mm while it lowered 300 kg slowly through its counterbalance valve, the
    valve closing and the boom springing back in a 1-2 Hz cycle; seed 28 also short of its goal,
    seed 49 with 30 knuckle entries. With it every limit holds; without it they miss again."""
    draws = _preset_draws()
    figures = draws.run_draw(seed)
    print(json.dumps(figures))
    assert figures["misses"] == [], figures["misses"]
    without = draws.run_draw(seed, NO_HOLD)
    print(json.dumps(without))
    assert "main > 5 mm" in without["misses"], without["misses"]


@pytest.mark.slow
def test_error_filter_takes_the_noise_out_of_the_presets_valve_activity() -> None:
    """The preset's error filter (10 ms) on draw 13 (a slow two-segment move, where the preset
    without it missed the RMS du/dt limit), with the smooth band it was built for (the valve hold
    and its rate limit off: the held valve follows eq 34's line, whose slope does not multiply
    the noise as the band's does): every valve's RMS du/dt falls to under half of the same
    controller's without the filter, and the tracking stays within the issue's limits."""
    from kbcrane_base.params_file import load_node_params, load_with_overrides
    from kbcrane_control.controller import ControllerConfig

    draws = _preset_draws()
    case = draws.draw(13)
    preset = ControllerConfig.from_params(load_with_overrides("kbcrane_control_node", None, ("beyond_paper.yaml",)))
    assert preset.error_filter == (0.01, 0.01, 0.01)
    preset = preset.replace(**NO_HOLD)
    settle = float(load_node_params("kbcrane_path_node")["goal_time"])
    runs = {name: run_closed_loop(controller=cfg, sim_params=case.sim, start=case.start, waypoints=case.waypoints,
                                  settle=settle, seed=13)
            for name, cfg in (("filter", preset), ("none", preset.replace(error_filter=(0.0, 0.0, 0.0))))}
    with_filter, without = runs["filter"].rms_du_dt[0], runs["none"].rms_du_dt[0]
    print("RMS du/dt with / without the filter:", with_filter.round(3), without.round(3))
    assert np.all(with_filter < 0.5 * without)
    assert np.all(runs["filter"].max_abs_e[0] <= [0.02, 0.005, 0.005])

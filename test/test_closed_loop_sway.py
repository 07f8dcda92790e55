"""ROS-free closed loop with a payload on a rope (issue #18): path core + controller core + sim
core at 1 kHz (kbcrane_control.tuning.closed_loop), on waypoint lists drawn at random (seeded).

With L = 3 m and 200 kg, sway_suppression (and the hanging-load preset with the controller's
sway feedback) against the paper's segments: the worst sway at the waypoints and after the goal
at most a quarter; the plan at most 1.2 times as long; the tracking within the paper's bounds (Fig 15: 0.04 rad slew, 0.01 m cylinders). And the
reaction: a swinging load changes the tracking error.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("kbcrane_sim.plant")

from kbcrane_base.params_file import load_node_params, load_with_overrides
from kbcrane_cli.summary import sway_figures
from kbcrane_control.controller import OPTIONS_OFF, ControllerConfig
from kbcrane_control.tuning.closed_loop import run_closed_loop
from kbcrane_path.planner import PlannerConfig, pendulum_period, plan_waypoints
from kbcrane_sim.plant import CraneSim, SimParams

ROPE = 3.0  #: [m]
PAYLOAD = 200.0  #: [kg]
SETTLE = 8.0  #: [s] after the plan's end, > 2 pendulum periods
#: The hanging-load preset beside the crane file: spacing+zv_fit, ff_lead, the sway feedback, the valve hold.
PRESET = "hanging_load.yaml"


class SwayRecorder:
    """A CraneSim for run_closed_loop that also keeps the rope's sway every ``every`` steps (and
    may start with a swing: ``initial_sway`` is applied after each reset)."""

    def __init__(self, sim: CraneSim, every: int = 10, initial_sway: tuple[float, float] | None = None) -> None:
        self.sim = sim
        self.every = every
        self.initial_sway = initial_sway
        self.steps = 0
        self.t: list[float] = []
        self.angle: list[np.ndarray] = []
        self.rate: list[np.ndarray] = []

    def reset(self, x0=None) -> None:
        self.sim.reset(x0)
        if self.initial_sway is not None:
            self.sim.set_sway(self.initial_sway)
        self.steps = 0
        self.t.clear()
        self.angle.clear()
        self.rate.clear()

    def step(self, u) -> None:
        self.sim.step(u)
        self.steps += 1
        if self.steps % self.every == 0:
            a, r = self.sim.sway()
            self.t.append(self.steps * self.sim.dt)
            self.angle.append(a[0])
            self.rate.append(r[0])

    def measure(self):
        return self.sim.measure()

    def sway(self):
        """The rope's angles and rates (what payload_state carries): the sway feedback's input."""
        return self.sim.sway()

    def measure_into(self, position, velocity, effort) -> None:
        self.sim.measure_into(position, velocity, effort)

    @property
    def position(self):
        return self.sim.position


def random_lists(cfg: PlannerConfig, count: int, waypoints: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(start, waypoints) uniform in the position box with a 5 % margin."""
    rng = np.random.default_rng(seed)
    lo = np.asarray(cfg.limits.position_min, dtype=float)
    hi = np.asarray(cfg.limits.position_max, dtype=float)
    lo, hi = lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo)
    return [(rng.uniform(lo, hi), rng.uniform(lo, hi, (waypoints, lo.size))) for _ in range(count)]


@pytest.fixture(scope="module")
def setup():
    sim_params = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    paper = PlannerConfig.from_params(load_node_params("kbcrane_path_node"))
    return sim_params.replace(rope_length=ROPE, payload_mass=PAYLOAD), paper


LISTS = 6  #: random waypoint lists, 3 waypoints each (seed 18; bench/bench_sway.py draws the same)


def _preset() -> tuple[PlannerConfig, ControllerConfig]:
    """The hanging-load preset's planner (for ROPE) and controller."""
    path = PlannerConfig.from_params(load_with_overrides("kbcrane_path_node", None, [PRESET]))
    ctrl = ControllerConfig.from_params(load_with_overrides("kbcrane_control_node", None, [PRESET]))
    assert ctrl.sway_feedback and path.sway_suppression
    return dataclasses.replace(path, rope_length=ROPE), ctrl


def _run_lists(sim_params, paper: PlannerConfig, seed: int,
               methods: tuple[tuple[str, PlannerConfig, ControllerConfig | None], ...]) -> list[dict]:
    """Per random list of draw ``seed`` and per (name, planner, controller): the closed loop's
    plan time, sway at the waypoints and after the goal, max |e|."""
    out = []
    for start, wps in random_lists(paper, LISTS, 3, seed):
        row = {}
        for name, cfg, ctrl in methods:
            plan = plan_waypoints(start, wps, cfg)
            rec = SwayRecorder(CraneSim(sim_params, k=1, seed=0))
            r = run_closed_loop(start=start, waypoints=wps, planner=cfg, plant=rec, settle=SETTLE, controller=ctrl)
            at_wp, after = sway_figures(np.array(rec.t), np.array(rec.angle), np.array(rec.rate),
                                         np.cumsum(plan.segment_times), plan.duration, pendulum_period(ROPE))
            row[name] = {"duration": plan.duration, "at_waypoints": at_wp, "after_goal": after,
                         "max_abs_e": r.max_abs_e[0].copy()}
            print(f"{name}: plan {plan.duration:.2f} s, sway at waypoints {at_wp:.4f} rad, after the goal "
                  f"{after:.4f} rad, max|e| {r.max_abs_e[0].round(4).tolist()}")
        out.append(row)
    return out


@pytest.fixture(scope="module")
def runs(setup) -> list[dict]:
    """Per list: the paper's plan and the suppressed one (the crane file's sway_method, zvd),
    each through the closed loop with the paper's controller, and the hanging-load preset
    (``preset``: its planner and controller): plan time, sway at the waypoints and after the
    goal, max |e|. (zvd with the controller's ff_lead alone, 0.24 / 0.19 of the paper's at
    1.25x / 1.68x, is bench_sway's, README 'Hanging payload'.)"""
    sim_params, paper = setup
    suppressed = dataclasses.replace(paper, rope_length=ROPE, sway_suppression=True)
    preset_path, preset = _preset()
    return _run_lists(sim_params, paper, 18, (("paper", paper, None), ("suppressed", suppressed, None),
                                              ("preset", preset_path, preset)))


def _worst(runs: list[dict], name: str, key: str) -> float:
    return max(r[name][key] for r in runs)


@pytest.mark.slow  # 6 lists x 3 runs of 15-90 s each at 1 kHz: about 35 s
def test_tracking_within_the_papers_bounds_with_a_hanging_load(runs) -> None:
    for r in runs:
        for name in ("paper", "suppressed", "preset"):
            e = r[name]["max_abs_e"]
            assert e[0] < 0.04, f"{name}: slew (paper Fig 15 bound)"
            assert np.all(e[1:] < 0.01), f"{name}: cylinders (paper Fig 15 bound)"


@pytest.mark.slow
def test_sway_suppression_reduces_the_residual_sway(runs) -> None:
    """Measured (zvd, these 6 lists): 0.28 of the paper's worst at the waypoints, 0.24 after the
    goal; the bound here is the regression guard, the issue's target is the preset's, below."""
    for key in ("at_waypoints", "after_goal"):
        assert _worst(runs, "suppressed", key) <= 0.4 * _worst(runs, "paper", key), key
    for r in runs:
        assert r["suppressed"]["after_goal"] < r["paper"]["after_goal"] or r["paper"]["after_goal"] < 0.01


@pytest.mark.slow
def test_issue_target_with_the_preset_quarter_sway_within_1_2x_the_plan_time(runs) -> None:
    """Issue #18's targets at once with the hanging-load preset (hanging_load.yaml:
    spacing+zv_fit, ff_lead, the sway feedback, the valve hold): the worst sway at the waypoints
    and after the goal at most a quarter of the paper's, every plan at most 1.2x the paper's.
    Measured on these lists: 0.18 and 0.12 of the paper's worst, plans at most 1.17x; other draws:
    test_preset_on_another_draw, bench/results.md 'Hanging payload'."""
    for key in ("at_waypoints", "after_goal"):
        assert _worst(runs, "preset", key) <= 0.25 * _worst(runs, "paper", key), key
    for r in runs:
        assert r["preset"]["duration"] <= 1.2 * r["paper"]["duration"]


@pytest.mark.slow  # 6 lists x 2 runs: about 22 s
def test_preset_on_another_draw(setup) -> None:
    """The quarter and the 1.2x on a draw spacing+zv_booms missed (seed 29: 0.27 of the paper's
    worst sway at the waypoints and after the goal; its booms' ZV in actuator space leaves the
    radial swing of a long boom move, bench/results.md 'Hanging payload'): spacing+zv_fit shapes
    every actuator there. Measured with the preset: 0.12 / 0.13 of the paper's worst at the
    waypoints / after the goal, plans at most 1.199x (the tightest of 21 draws on time). Seed 7,
    the other draw spacing+zv_booms missed, and the rest: bench/bench_sway.py --seed S."""
    sim_params, paper = setup
    preset_path, preset = _preset()
    rows = _run_lists(sim_params, paper, 29, (("paper", paper, None), ("preset", preset_path, preset)))
    for r in rows:
        for name in ("paper", "preset"):
            e = r[name]["max_abs_e"]
            assert e[0] < 0.04 and np.all(e[1:] < 0.01), (name, e)
        assert r["preset"]["duration"] <= 1.2 * r["paper"]["duration"] * (1 + 1e-12)
    for key in ("at_waypoints", "after_goal"):
        assert _worst(rows, "preset", key) <= 0.25 * _worst(rows, "paper", key), key


@pytest.mark.slow  # one list, two runs of 47 s at 1 kHz: about 8 s
def test_the_valve_hold_takes_out_the_swing_of_a_boom_springing_back(setup) -> None:
    """The preset's valve hold (issue 17's motion_hold, hanging_load.yaml): on slow lowerings the
    smooth band let a boom's valve close and the boom spring back through its counterbalance
    valve, a jolt at the tool that swings the load radially. On seed 8's third list (the draw's
    worst without the hold) the sway at the waypoints is 0.0198 rad without it and 0.0035 with
    it (the paper's segments: 0.078; bench_sway.py's loop: 0.0215 / 0.0035); bench/results.md
    'Hanging payload'."""
    sim_params, paper = setup
    preset_path, preset = _preset()
    assert preset.motion_hold == (2.0, 2.0, 2.0)
    no_hold = preset.replace(**{k: [OPTIONS_OFF[k]] * 3 for k in ("motion_hold", "motion_hold_retreat", "valve_rate_limit")})
    start, wps = random_lists(paper, LISTS, 3, 8)[2]
    plan = plan_waypoints(start, wps, preset_path)
    sway = {}
    for name, ctrl in (("hold", preset), ("no hold", no_hold)):
        rec = SwayRecorder(CraneSim(sim_params, k=1, seed=0))
        r = run_closed_loop(start=start, waypoints=wps, planner=preset_path, plant=rec, settle=SETTLE, controller=ctrl)
        sway[name] = sway_figures(np.array(rec.t), np.array(rec.angle), np.array(rec.rate),
                                  np.cumsum(plan.segment_times), plan.duration, pendulum_period(ROPE))
        assert r.max_abs_e[0][0] < 0.04 and np.all(r.max_abs_e[0][1:] < 0.01), (name, r.max_abs_e[0])
    print(sway)
    assert sway["hold"][0] <= 0.4 * sway["no hold"][0], sway


class FlippedSensor(SwayRecorder):
    """A hook sensor mounted the wrong way round: payload_state's tangential angle negated."""

    def sway(self):
        angle, rate = self.sim.sway()
        return angle * [1.0, -1.0], rate * [1.0, -1.0]


def test_a_sensor_with_the_wrong_sign_is_stopped_at_the_maximum_angle(setup) -> None:
    """With the tangential sign flipped the feedback drives the swing (0.45 rad measured
    without the stop); the controller's stop at sway_feedback_max_angle keeps it near that."""
    sim_params, paper = setup
    preset_path, preset = _preset()
    start, wps = random_lists(paper, LISTS, 3, 18)[5]  # the list of short segments: 17 s
    peaks = {}
    for name, cls in (("right", SwayRecorder), ("flipped", FlippedSensor)):
        rec = cls(CraneSim(sim_params, k=1, seed=0))
        run_closed_loop(start=start, waypoints=wps, planner=preset_path, plant=rec, settle=SETTLE, controller=preset)
        peaks[name] = float(np.abs(np.array(rec.angle)[:, 1]).max())
    print(peaks)
    assert peaks["right"] < 0.5 * preset.sway_feedback_max_angle
    # stopped the first time the (true) swing passes the maximum: it overshoots by at most what
    # a quarter period of the driven swing adds, and then swings freely, lightly damped
    assert preset.sway_feedback_max_angle < peaks["flipped"] < 1.5 * preset.sway_feedback_max_angle


def test_swinging_load_moves_the_tracking_error(setup) -> None:
    """The rope's pull acts on the booms: on the same short move the tracking error with a
    swinging load differs from the one with the load hanging still (and from a rigid one)."""
    sim_params, paper = setup
    start = np.array([0.0, 1.45, 1.35])
    wps = np.array([[0.15, 1.52, 1.42]])
    errors = {}
    for name, params, sway in (("rigid", sim_params.replace(rope_length=0.0), None),
                               ("still", sim_params, None), ("swinging", sim_params, (0.12, 0.08))):
        rec = SwayRecorder(CraneSim(params, k=1, seed=0), every=50, initial_sway=sway)
        r = run_closed_loop(start=start, waypoints=wps, planner=paper, plant=rec, settle=1.0, record_every=10)
        errors[name] = r.trace.e[:, 0, :]
    for other in ("still", "rigid"):
        diff = np.abs(errors["swinging"] - errors[other]).max(axis=0)
        print(other, diff)
        # Slew [rad], main and knuckle [m]: far above the sensors' resolution (0.1 mrad, 0.01 mm).
        assert diff[0] > 1e-3 and diff[1] > 5e-5 and diff[2] > 5e-5, (other, diff)

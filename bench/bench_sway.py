#!/usr/bin/env python3
"""Residual sway of a payload on a rope in the ROS-free closed loop: the paper's segments, the
sway-free ramps of the path generator (``sway_suppression``), and a zero-vibration (ZV) input
shaper for comparison (issue #18).

Per random waypoint list (seeded, uniform in the position box): the sim core (rope_length L,
payload_mass m), the controller core (eq 29 + eq 34, Table 4 gains, the crane file's
configuration) and the path core, at 1 kHz, as kbcrane_control.tuning.closed_loop runs them.
Printed per method, over all lists:

- ``sway_at_waypoints_rad``: the worst sway amplitude sqrt(phi^2 + (phi' / omega_p)^2) of
  the rope (radial and tangential combined) at the instants the plan reaches a waypoint;
- ``sway_after_goal_rad``: the worst |angle| in the ``--settle`` seconds after the plan's end;
- ``plan_time_ratio``: plan duration over the paper's (eqs 18-28) for the same list;
- ``max_abs_e``: max |x_ref - x| per actuator [rad, m, m] (the paper's bounds 0.04 / 0.01).

Methods: the path generator's ``sway_method`` values (kbcrane_path.planner: zvd, zv, ramps,
ramps+zv, spacing, spacing+zv) as it plans them, and two it does not offer, shaped here: ``scurve`` (each segment
through a moving average of one period: jerk-limited ramps) and ``ramps+ma``.

The controller is the crane file's (Table 4, eq 29 + eq 34) unless ``--override FILE`` gives
settings of its own (e.g. ``beyond_paper.yaml``, or ``bench/sway_ff_lead.yaml``: the acceleration
feed-forward lead only) for the suppressed methods; the reference ``paper`` keeps the paper's
controller (the paper's method) unless ``--override-paper``.

The controller's sway feedback (``sway_feedback_gain``, kbcrane_control.sway_feedback) runs as
the control node runs it, the rope's angle taken every 10 ms (payload_state's 100 Hz) and held:
on when the override turns it on (``hanging_load.yaml``), or ``--sway-gain K`` [1/s] for the
suppressed methods.

Usage: ``.venv/bin/python bench/bench_sway.py [--lists 6] [--waypoints 3] [--rope 3] [--mass 200]
[--override FILE] [--override-paper] [--sway-gain K]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time

import numpy as np

from kbcrane_base.params_file import load_node_params, load_with_overrides
from kbcrane_cli.summary import sway_figures
from kbcrane_control.control_step import (
    beyond,
    control_step,
    control_step_beyond,
    eq34_of,
    feed_forward,
    feed_forward_lead,
)
from kbcrane_control.controller import ControllerConfig, default_config
from kbcrane_control.sway_feedback import SLEW, sway_feedback_step
from kbcrane_control.tuning.closed_loop import SWAY_EVERY, plan_acceleration
from kbcrane_path.planner import Plan, PlannerConfig, pendulum_period, plan_waypoints
from kbcrane_sim.plant import CraneSim, SimParams


def random_lists(cfg: PlannerConfig, lists: int, waypoints: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(start, waypoints (M, 3)) drawn uniformly inside the position box (5 % margin)."""
    rng = np.random.default_rng(seed)
    lo = np.asarray(cfg.limits.position_min, dtype=float)
    hi = np.asarray(cfg.limits.position_max, dtype=float)
    span = hi - lo
    lo, hi = lo + 0.05 * span, hi - 0.05 * span
    return [(rng.uniform(lo, hi), rng.uniform(lo, hi, (waypoints, lo.size))) for _ in range(lists)]


class ShapedPlan:
    """A plan with each segment convolved with an input shaper: impulses ``amplitudes`` (summing
    to 1) at ``times`` [s] (0 first). x(t) = sum_j A_j p(t - t_j) within the segment (p held at
    its ends), so every segment lasts T~ + t_last and stays standstill to standstill."""

    def __init__(self, base: Plan, times: list[float], amplitudes: list[float]) -> None:
        self.base = base
        self.times = times
        self.amplitudes = amplitudes
        self.segment_times = base.segment_times + times[-1]
        self.starts = np.concatenate([[0.0], np.cumsum(self.segment_times)])
        self.duration = float(self.starts[-1])

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b = self.base
        t = np.clip(ts, 0.0, self.duration)
        k = np.clip(np.searchsorted(self.starts[:-1], t, side="right") - 1, 0, b.segment_count - 1)
        tau = t - self.starts[k]
        t0 = b.segment_start_times[k]
        tk = b.segment_times[k]
        pos = 0.0
        vel = 0.0
        for tj, aj in zip(self.times, self.amplitudes):
            p, v = b.sample_many(t0 + np.clip(tau - tj, 0.0, tk))
            # At a clipped end the base's velocity there is 0 (standstill at every waypoint).
            v = np.where(((tau - tj >= 0.0) & (tau - tj <= tk))[:, None], v, 0.0)
            pos = pos + aj * p
            vel = vel + aj * v
        return pos, vel


def moving_average(base: Plan, window: float, taps: int = 24) -> ShapedPlan:
    """A moving average of ``window`` [s] (``taps`` equal impulses): jerk-limited ramps; a
    window of one period zeroes the residual of any ramp time."""
    return ShapedPlan(base, [window * (j + 0.5) / taps for j in range(taps)], [1.0 / taps] * taps)


def closed_loop(sim: CraneSim, plan, start: np.ndarray, settle: float, period: float,
                trace: dict | None = None, ctrl: ControllerConfig | None = None) -> dict:
    """One run: the plan's reference through eq 29/34 into the sim; the sway figures. ``ctrl``:
    the controller's configuration (default the crane file's: Table 4, eq 29 + eq 34); with
    options beyond the paper (issue 17) the step kbcrane_control's loops use for them.
    With the controller's sway feedback on, the rope's tangential angle is taken every
    SWAY_EVERY steps and the slew's velocity reference gets :func:`sway_feedback_step` of it, as in
    kbcrane_control.tuning.closed_loop."""
    ctrl = ctrl if ctrl is not None else default_config()
    coeffs = eq34_of(ctrl)
    gains = np.asarray(ctrl.k_p, dtype=float).reshape(1, -1)
    sim.reset(start)
    dt = sim.dt
    steps = math.ceil((plan.duration + settle) / dt) + 1
    ts = np.arange(steps) * dt
    pos, vel = plan.sample_many(ts)
    pos = np.ascontiguousarray(pos)
    opts = beyond(ctrl, dt) if ctrl.beyond_paper else None
    if opts is None:
        ff = np.ascontiguousarray(feed_forward(vel, ctrl))
    else:
        ff = np.ascontiguousarray(feed_forward_lead(vel, plan_acceleration(plan, ts, dt), ctrl))
    adapted = np.zeros((1, pos.shape[1], 2))  # control_step_beyond's adapted deadband offsets
    filtered = np.full(adapted.shape[:2], np.nan)
    last_u = np.zeros(adapted.shape[:2])  # control_step_beyond's last valve commands
    holds = np.zeros(adapted.shape[:2])  # and its valve holds
    n = pos.shape[1]
    xm, vm, fm = np.empty((1, n)), np.empty((1, n)), np.empty((1, n))
    em, ur, u = np.empty((1, n)), np.empty((1, n)), np.empty((1, n))
    x_true = np.empty((steps, n))
    angle = np.empty((steps, 2))
    rate = np.empty((steps, 2))
    slew = list(ctrl.names).index(SLEW) if ctrl.sway_feedback else 0
    acc = plan_acceleration(plan, ts, dt) if opts is not None and ctrl.sway_feedback else None
    dv = np.zeros(n)
    stopped = False
    for j in range(steps):
        sim.measure_into(xm, vm, fm)
        x_true[j] = sim.position[0]
        a, r = sim.sway()
        angle[j], rate[j] = a[0], r[0]
        ff_j = ff[j]
        if ctrl.sway_feedback:
            if j % SWAY_EVERY == 0:
                dv[slew], stopped = sway_feedback_step(float(a[0, 1]), ctrl.sway_feedback_gain,
                                                       ctrl.sway_feedback_limit, ctrl.sway_feedback_max_angle, stopped)
            v = vel[j] + dv
            ff_j = feed_forward(v, ctrl) if acc is None else feed_forward_lead(v, acc[j], ctrl)
        if opts is None:
            control_step(pos[j], ff_j, xm, gains, coeffs, em, ur, u)
        else:
            control_step_beyond(pos[j], vel[j], ff_j, xm, gains, coeffs, opts, adapted, filtered, last_u, holds, em, ur, u)
        sim.step(u)
    if trace is not None:
        trace.update(t=ts, angle=angle, moving=np.abs(vel).max(axis=1) > 0)
    at_waypoints, after_goal = sway_figures(ts, angle, rate, np.cumsum(plan.segment_times), plan.duration, period)
    return {
        "duration": float(plan.duration),
        "sway_at_waypoints": at_waypoints,
        "sway_after_goal": after_goal,
        "sway_peak": float(np.abs(angle).max()),
        "max_abs_e": np.abs(pos - x_true).max(axis=0).tolist(),
    }


def plot_demo(sim: CraneSim, paper: PlannerConfig, suppressed: PlannerConfig, name: str, period: float,
              settle: float, path: str, ctrl: ControllerConfig | None = None,
              ref_ctrl: ControllerConfig | None = None) -> None:
    """The demo path through the closed loop with the paper's segments (and ``ref_ctrl``) and
    with ``suppressed`` (and ``ctrl``): the rope's radial and tangential angle over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from kbcrane_path.waypoints_file import load_demo_path

    demo = load_demo_path()
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(9, 5.5))
    runs = (("paper (eqs 18-28)", paper, ref_ctrl, "tab:red"), (f"sway_suppression ({name})", suppressed, ctrl, "tab:blue"))
    for label, cfg, controller, color in runs:
        plan = plan_waypoints(demo.start, demo.waypoints, cfg)
        tr: dict = {}
        r = closed_loop(sim, plan, np.asarray(demo.start, dtype=float), settle, period, tr, ctrl=controller)
        after = tr["t"] >= plan.duration
        print(f"demo path, {label}: plan {plan.duration:.1f} s, sway at the waypoints {np.degrees(r['sway_at_waypoints']):.2f} deg, "
              f"after the goal {np.degrees(r['sway_after_goal']):.2f} deg (radial {np.degrees(np.abs(tr['angle'][after, 0]).max()):.2f}, "
              f"tangential {np.degrees(np.abs(tr['angle'][after, 1]).max()):.2f})")
        for j, ax in enumerate(axes):
            ax.plot(tr["t"], np.degrees(tr["angle"][:, j]), color=color, lw=0.8,
                    label=f"{label}: {plan.duration:.0f} s, at waypoints <= {np.degrees(r['sway_at_waypoints']):.2f} deg")
            ends = np.cumsum(plan.segment_times)
            ax.plot(ends, np.zeros_like(ends), "|", color=color, ms=10)
    for j, ax in enumerate(axes):
        ax.set_ylabel(f"sway {('radial', 'tangential')[j]} [deg]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s] (ticks: waypoints reached)")
    fig.suptitle(f"Demo path, {sim.params.payload_mass:g} kg on a {sim.params.rope_length:g} m rope, closed loop (sim core)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    print(f"wrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lists", type=int, default=6)
    ap.add_argument("--waypoints", type=int, default=3)
    ap.add_argument("--rope", type=float, default=3.0, help="rope length [m]")
    ap.add_argument("--mass", type=float, default=200.0, help="payload [kg]")
    ap.add_argument("--seed", type=int, default=18)
    ap.add_argument("--settle", type=float, default=8.0, help="time after the plan's end [s]")
    ap.add_argument("--methods", default="paper,zvd,zv,ramps,ramps+zv",
                    help="comma-separated, the first the reference: paper, zvd, zv, ramps, ramps+zv, spacing, spacing+zv (the path "
                    "generator's sway_method), scurve (moving average of one period), ramps+ma (ramps and a "
                    "moving average of half a period)")
    ap.add_argument("--override", action="append", default=[], metavar="FILE",
                    help="controller settings from this override file over the crane file's (repeatable; a name "
                    "beside the crane file, e.g. beyond_paper.yaml, or a path, e.g. bench/sway_ff_lead.yaml); "
                    "the paper's segments (the reference) keep the crane file's controller unless --override-paper")
    ap.add_argument("--override-paper", action="store_true", help="run the paper's segments with the override too")
    ap.add_argument("--sway-gain", type=float, metavar="K",
                    help="the controller's sway_feedback_gain [1/s] for the suppressed methods (over the override's)")
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--plot", help="also run the demo path (paper and the first method after it) and plot its sway here (PNG)")
    args = ap.parse_args()

    sim_params = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    sim = CraneSim(sim_params.replace(rope_length=args.rope, payload_mass=args.mass), k=1, seed=0)
    paper = PlannerConfig.from_params(load_node_params("kbcrane_path_node"))
    period = pendulum_period(args.rope)
    ctrl = ControllerConfig.from_params(load_with_overrides("kbcrane_control_node", None, args.override))
    ref_ctrl = ctrl if args.override_paper else default_config()
    if args.sway_gain is not None:
        ctrl = ctrl.replace(sway_feedback_gain=args.sway_gain)
        reason = ctrl.validate()
        if reason:
            raise SystemExit(f"--sway-gain: {reason}")

    def shipped(method: str) -> PlannerConfig:
        return dataclasses.replace(paper, rope_length=args.rope, sway_suppression=True, sway_method=method)

    t0 = time.perf_counter()
    methods = args.methods.split(",")
    rows: dict[str, list[dict]] = {name: [] for name in methods}
    for start, wps in random_lists(paper, args.lists, args.waypoints, args.seed):
        base = plan_waypoints(start, wps, paper)
        for name in methods:
            # The path generator's methods (kbcrane_path.planner.SWAY_METHODS) as it plans them;
            # two shapers it does not offer, for comparison, built here.
            if name == "paper":
                plan = base
            elif name == "scurve":
                plan = moving_average(base, period)
            elif name == "ramps+ma":
                plan = moving_average(plan_waypoints(start, wps, shipped("ramps")), 0.5 * period)
            else:
                plan = plan_waypoints(start, wps, shipped(name))
            r = closed_loop(sim, plan, start, args.settle, period, ctrl=ref_ctrl if name == "paper" else ctrl)
            r["plan_time_ratio"] = r["duration"] / base.duration
            rows[name].append(r)
    out: dict[str, dict] = {}
    for name, rs in rows.items():
        out[name] = {
            "sway_at_waypoints_rad": max(r["sway_at_waypoints"] for r in rs),
            "sway_after_goal_rad": max(r["sway_after_goal"] for r in rs),
            "sway_peak_rad": max(r["sway_peak"] for r in rs),
            "plan_time_ratio_max": max(r["plan_time_ratio"] for r in rs),
            "plan_time_ratio_mean": float(np.mean([r["plan_time_ratio"] for r in rs])),
            "max_abs_e": np.max([r["max_abs_e"] for r in rs], axis=0).tolist(),
            "per_list_sway_at_waypoints_rad": [round(r["sway_at_waypoints"], 5) for r in rs],
            "per_list_sway_after_goal_rad": [round(r["sway_after_goal"], 5) for r in rs],
        }
    for name in methods[1:]:
        out[name]["ratio_to_paper_at_waypoints"] = out[name]["sway_at_waypoints_rad"] / out["paper"]["sway_at_waypoints_rad"]
        out[name]["ratio_to_paper_after_goal"] = out[name]["sway_after_goal_rad"] / out["paper"]["sway_after_goal_rad"]
    meta = {"rope_length_m": args.rope, "payload_kg": args.mass, "period_s": period, "lists": args.lists,
            "waypoints": args.waypoints, "seed": args.seed, "override": args.override,
            "override_paper": args.override_paper, "sway_feedback_gain": ctrl.sway_feedback_gain, "wall_s": round(time.perf_counter() - t0, 1)}
    print(json.dumps({"meta": meta, **out}, indent=1))
    if args.plot:
        plot_demo(sim, paper, shipped(methods[1]) if methods[1] not in ("scurve", "ramps+ma") else paper,
                  methods[1], period, args.settle, args.plot, ctrl=ctrl, ref_ctrl=ref_ctrl)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"meta": meta, **out}, f, indent=1)


if __name__ == "__main__":
    main()

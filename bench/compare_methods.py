"""The paper's controller against the options beyond it (issue 17), on the sim's batch API.

Methods: the paper's (eq 29 + eq 34, Table 4 gains), each option of
:class:`kbcrane_control.controller.ControllerConfig` alone (smooth deadband band, deadband
adaptation, acceleration feed-forward, error filter) and the preset ``beyond_paper.yaml`` (kbcrane_bringup's
config/, beside the crane file). Paths: the demo path and seeded random waypoint lists in the
position box. Cranes: the crane file with payload 0 / 250 / 500 kg, the valves' deadbands off
from the controller's (Table 5) by seeded draws up to +-0.03, friction (static, Coulomb, viscous)
x 0.7 / 1.0 / 1.3; and the issue's mismatched crane (deadbands off by up to 0.03, 300 kg,
friction x 1.3) on random waypoint lists.

Per run, one compiled loop (:mod:`kbcrane_sim.batch`, the tuner's way) of plan + goal_time:
the controller's step (:func:`kbcrane_control.control_step.control_step_beyond`, which is
:func:`~kbcrane_control.control_step.control_step` with the options off) on the sensors' view,
and the path node's goal supervision on the same view (ABORTED when |x_ref - x| exceeds
path_tolerance; DONE when every |last waypoint - x| is below goal_tolerance within goal_time
after the plan's end). Figures per actuator: max |e| and RMS e (true position), valve chatter
(entries of a valve into open, |u| >= 0.1, after being closed, |u| < 0.05, counted per segment,
the settle time counting to the last), RMS du/dt of the valve input u [1/s], plan time, DONE.

Usage: ``.venv/bin/python bench/compare_methods.py [--quick] [--json FILE] [--plots DIR]``
(full: about 2 min on 2 cores; --quick: about a minute; --smoke: a few seconds, the test's).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kbcrane_base.jit import jit
from kbcrane_base.params_file import load_node_params
from kbcrane_base.share import config_file
from kbcrane_control.control_step import Beyond, Eq34, beyond, control_step_beyond, eq34_of, feed_forward_lead
from kbcrane_control.controller import NODE_NAME, ControllerConfig
from kbcrane_control.tuning.closed_loop import plan_acceleration
from kbcrane_path.planner import PlannerConfig, plan_waypoints
from kbcrane_path.waypoints_file import load_demo_path
from kbcrane_sim import batch
from kbcrane_sim.plant import CraneSim, SimParams

PRESET = "beyond_paper.yaml"


def _drop_stale_cache() -> None:
    """Delete this file's numba cache when the sources it inlines changed: numba's cache of
    :func:`_run` does not notice a change in the sim kernel or the controller step it inlines
    from other files (scripts/setup.sh drops the packages' caches for the same reason)."""
    import hashlib

    import kbcrane_control
    import kbcrane_sim

    h = hashlib.sha256()
    for pkg in (kbcrane_sim, kbcrane_control):
        for f in sorted(Path(pkg.__file__).parent.rglob("*.py")):
            h.update(f.read_bytes())
    cache = Path(__file__).resolve().parent / "__pycache__"
    stamp = cache / "compare_methods.sources"
    if stamp.exists() and stamp.read_text() == h.hexdigest():
        return
    for f in cache.glob("compare_methods._run-*"):
        f.unlink()
    cache.mkdir(exist_ok=True)
    stamp.write_text(h.hexdigest())


_drop_stale_cache()
#: Valve chatter thresholds of issue 17: closed below, open at or above.
CLOSED, OPEN = 0.05, 0.1


# ------------------------------------------------------------------ configurations
def controllers() -> dict[str, ControllerConfig]:
    """The methods: the paper's, each option alone (the preset's value), and the preset."""
    paper = ControllerConfig.from_params(load_node_params(NODE_NAME))
    raw = load_node_params(NODE_NAME)
    raw.update(load_node_params(NODE_NAME, config_file(PRESET), include_shared=False))
    preset = ControllerConfig.from_params(raw)
    zero = (0.0,) * paper.n
    out = {"paper": paper}
    out["smooth band"] = paper.replace(deadband_band=preset.deadband_band)
    out["adaptation"] = paper.replace(deadband_adapt_rate=preset.deadband_adapt_rate,
                                      deadband_adapt_max=preset.deadband_adapt_max)
    out["accel FF"] = paper.replace(ff_lead=preset.ff_lead)
    out["error filter"] = paper.replace(error_filter=preset.error_filter)
    out["at rest"] = paper.replace(rebound_in=preset.rebound_in, rebound_out=preset.rebound_out,
                                   rest_window=preset.rest_window)
    out["motion hold"] = paper.replace(motion_hold=preset.motion_hold, valve_rate_limit=preset.valve_rate_limit)
    out["preset"] = preset
    assert not paper.beyond_paper and paper.replace(ff_lead=zero) == paper
    return out


def crane(base: SimParams, payload: float, friction: float, d_out: np.ndarray, d_in: np.ndarray) -> SimParams:
    """The crane file's sim with a payload [kg], friction x ``friction`` and the valves'
    deadbands moved by ``d_out`` / ``d_in`` (N,) from the controller's (Table 5)."""
    return base.replace(
        payload_mass=float(payload),
        friction_static=tuple(np.multiply(base.friction_static, friction)),
        friction_coulomb=tuple(np.multiply(base.friction_coulomb, friction)),
        friction_viscous=tuple(np.multiply(base.friction_viscous, friction)),
        valve_deadband_out=tuple(np.add(base.valve_deadband_out, d_out)),
        valve_deadband_in=tuple(np.add(base.valve_deadband_in, d_in)),
    )


def mismatch_draws(rng: np.random.Generator, count: int, n: int, size: float = 0.03) -> list[tuple[np.ndarray, np.ndarray]]:
    """Deadband mismatches: the two extremes (every valve wider / narrower by ``size``), then
    uniform draws in [-size, size] per valve and direction. Wider: opens later."""
    out = [(np.full(n, size), np.full(n, -size)), (np.full(n, -size), np.full(n, size))]
    while len(out) < count:
        out.append((rng.uniform(-size, size, n), rng.uniform(-size, size, n)))
    return out[:count]


def random_paths(rng: np.random.Generator, planner: PlannerConfig, count: int,
                 waypoints: tuple[int, int] = (3, 5)) -> list[tuple[np.ndarray, np.ndarray]]:
    """Seeded waypoint lists in the position box (10 % margin): start (N,), waypoints (M, N).
    Each waypoint moves a random subset of the actuators (at least one)."""
    lo = np.asarray(planner.limits.position_min, dtype=float)
    hi = np.asarray(planner.limits.position_max, dtype=float)
    lo, hi = lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo)
    out = []
    for _ in range(count):
        x = rng.uniform(lo, hi)
        start = x.copy()
        wps = []
        for _ in range(int(rng.integers(waypoints[0], waypoints[1] + 1))):
            move = rng.random(len(lo)) < 0.6
            move[rng.integers(len(lo))] = True
            x = np.where(move, rng.uniform(lo, hi), x)
            wps.append(x.copy())
        out.append((start, np.array(wps)))
    return out


# ------------------------------------------------------------------ the compiled run
@jit
def _run(x_ref: np.ndarray, v_ref: np.ndarray, ff: np.ndarray, seg: np.ndarray, n_seg: int, gains: np.ndarray, c: Eq34,
         o: Beyond, sim: batch.BatchState, end: np.ndarray, t_plan: int, path_tol: np.ndarray,
         goal_tol: np.ndarray, stride: int, rec_u: np.ndarray, rec_e: np.ndarray) -> np.ndarray:
    """One closed-loop run for the copies of ``sim``; returns the figures (K, N, 5 + n_seg):
    max |e|, sum e^2, sum du^2, aborted step (-1: none), done step (-1: none), then the
    valve entries into open per segment. Records u and e every ``stride`` steps (0: none)."""
    n_t = x_ref.shape[0]
    k, n = gains.shape
    em = np.empty((k, n))
    ur = np.empty((k, n))
    u = np.zeros((k, n))
    last = np.zeros((k, n))
    d = np.zeros((k, n, 2))
    ef = np.full((k, n), np.nan)
    up = np.zeros((k, n))
    hs = np.zeros((k, n))
    closed = np.ones((k, n), dtype=np.bool_)
    fig = np.zeros((k, n, 5 + n_seg))
    for j in range(k):
        for i in range(n):
            fig[j, i, 3] = -1.0
            fig[j, i, 4] = -1.0
    head = sim.head
    for t in range(n_t):
        x_true = batch.true_positions(sim)
        x_meas = batch.measured_positions(sim)
        control_step_beyond(x_ref[t], v_ref[t], ff[t], x_meas, gains, c, o, d, ef, up, hs, em, ur, u)
        s = seg[t]
        for j in range(k):
            all_in = True
            for i in range(n):
                e = x_ref[t, i] - x_true[j, i]
                fig[j, i, 0] = max(fig[j, i, 0], abs(e))
                fig[j, i, 1] += e * e
                if t > 0:
                    du = u[j, i] - last[j, i]
                    fig[j, i, 2] += du * du
                last[j, i] = u[j, i]
                a = abs(u[j, i])
                if closed[j, i] and a >= 0.1:
                    fig[j, i, 5 + s] += 1.0
                    closed[j, i] = False
                elif not closed[j, i] and a < 0.05:
                    closed[j, i] = True
                if path_tol[i] > 0.0 and abs(em[j, i]) > path_tol[i] and fig[j, 0, 3] < 0.0 and fig[j, 0, 4] < 0.0:
                    fig[j, 0, 3] = t
                if goal_tol[i] > 0.0 and abs(end[i] - x_meas[j, i]) >= goal_tol[i]:
                    all_in = False
                if stride > 0 and t % stride == 0:
                    rec_u[t // stride, j, i] = u[j, i]
                    rec_e[t // stride, j, i] = e
            if t >= t_plan and all_in and fig[j, 0, 4] < 0.0 and fig[j, 0, 3] < 0.0:
                fig[j, 0, 4] = t
        head = batch.advance(u, sim, head)
    return fig


@dataclass
class Run:
    """Figures of one run (one copy), per actuator (N,)."""

    max_e: np.ndarray
    rms_e: np.ndarray
    rms_dudt: np.ndarray
    entries_max: np.ndarray  #: most entries into open in one segment
    plan_time: float
    done: bool
    u: np.ndarray | None = None  #: recorded u (S, N)
    e: np.ndarray | None = None  #: recorded e (S, N)


def run(cfg: ControllerConfig, sim_params: SimParams, planner: PlannerConfig, path_params: dict,
        start: np.ndarray, waypoints: np.ndarray, seed: int = 0, stride: int = 0) -> Run:
    """The closed loop of ``cfg`` on the crane ``sim_params`` over one waypoint list."""
    plan = plan_waypoints(start, waypoints, planner)
    dt = float(sim_params.dt)
    goal_time = float(path_params.get("goal_time", 3.0))
    t_plan = math.ceil(plan.duration / dt)
    steps = t_plan + math.ceil(goal_time / dt) + 1
    ts = np.arange(steps) * dt
    pos, vel = plan.sample_many(ts)
    ff = feed_forward_lead(vel, plan_acceleration(plan, ts), cfg)
    seg = np.minimum(np.searchsorted(plan.segment_start_times, ts, side="right") - 1, plan.segment_count - 1)
    sim = CraneSim(sim_params, k=1, seed=seed, threads=1)
    sim.reset(x0=start)
    state = batch.batch_state(sim)
    n = cfg.n
    n_rec = (steps + stride - 1) // stride if stride else 0
    rec_u, rec_e = np.zeros((n_rec, 1, n)), np.zeros((n_rec, 1, n))
    fig = _run(np.ascontiguousarray(pos), np.ascontiguousarray(vel), np.ascontiguousarray(ff), seg.astype(np.int64), plan.segment_count,
               np.ascontiguousarray(np.atleast_2d(cfg.k_p), dtype=float), eq34_of(cfg), beyond(cfg, dt), state,
               np.asarray(plan.end, dtype=float), t_plan, np.asarray(path_params["path_tolerance"], dtype=float),
               np.asarray(path_params["goal_tolerance"], dtype=float), stride, rec_u, rec_e)[0]
    done = fig[0, 3] < 0 and fig[0, 4] >= 0 and fig[0, 4] <= steps - 1
    return Run(fig[:, 0], np.sqrt(fig[:, 1] / steps), np.sqrt(fig[:, 2] / (steps - 1)) / dt,
               fig[:, 5:].max(axis=1), float(plan.duration), bool(done),
               rec_u[:, 0] if stride else None, rec_e[:, 0] if stride else None)


# ------------------------------------------------------------------ the comparison
def aggregate(runs: list[Run]) -> dict:
    """Worst max |e|, mean RMS e, worst chatter per segment, mean RMS du/dt, DONE rate."""
    return {
        "max_abs_e": np.max([r.max_e for r in runs], axis=0).tolist(),
        "rms_e": np.mean([r.rms_e for r in runs], axis=0).tolist(),
        "entries_per_segment_max": np.max([r.entries_max for r in runs], axis=0).astype(int).tolist(),
        "rms_dudt": np.mean([r.rms_dudt for r in runs], axis=0).tolist(),
        "plan_time_s": float(np.sum([r.plan_time for r in runs])),
        "done_rate": float(np.mean([r.done for r in runs])),
        "runs": len(runs),
    }


def compare(quick: bool, seed: int = 17, smoke: bool = False) -> dict:
    rng = np.random.default_rng(seed)
    ctrls = controllers()
    n = ctrls["paper"].n
    base = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    path_params = load_node_params("kbcrane_path_node")
    planner = PlannerConfig.from_params(path_params)
    demo = load_demo_path()
    demo_path = (np.asarray(demo.start, dtype=float), np.asarray(demo.waypoints, dtype=float))
    out: dict = {"seed": seed, "quick": quick, "smoke": smoke}

    # 1. The mismatched crane on random waypoint lists (the "Must show" case).
    n_paths = 1 if smoke else 3 if quick else 12
    paths = random_paths(rng, planner, n_paths, (2, 2) if smoke else (3, 5))
    mism = mismatch_draws(rng, n_paths, n)
    cases = [(crane(base, 300.0, 1.3, *mism[i]), paths[i]) for i in range(n_paths)]
    out["mismatched_random"] = {}
    for name, cfg in ctrls.items():
        runs = [run(cfg, sp, planner, path_params, *p, seed=i) for i, (sp, p) in enumerate(cases)]
        out["mismatched_random"][name] = aggregate(runs)
        print(f"  mismatched crane, random paths, {name}: done {out['mismatched_random'][name]['done_rate']:.2f}", flush=True)
    out["names"] = list(ctrls["paper"].names)
    if smoke:  # the test's run: the must-show section only
        return out

    # 2. The grid: payload x friction x deadband mismatch, on the demo path and random lists.
    payloads = (0.0, 250.0, 500.0)
    frictions = (1.0,) if quick else (0.7, 1.0, 1.3)
    draws = mismatch_draws(rng, 1 if quick else 3, n)
    grid_paths = [demo_path] if quick else [demo_path, *random_paths(rng, planner, 2)]
    grid = [(p, f, d) for p in payloads for f in frictions for d in [(np.zeros(n), np.zeros(n)), *draws]]
    out["grid"] = {}
    for name, cfg in ctrls.items():
        runs = []
        for i, (p, f, d) in enumerate(grid):
            sp = crane(base, p, f, *d)
            runs += [run(cfg, sp, planner, path_params, *wp, seed=i) for wp in grid_paths]
        out["grid"][name] = aggregate(runs)
        print(f"  grid ({len(runs)} runs), {name}: done {out['grid'][name]['done_rate']:.2f}", flush=True)

    # 3. The demo path on the nominal crane (Fig 14 / Fig 15) and on the mismatched one.
    out["demo_nominal"] = {name: aggregate([run(cfg, base, planner, path_params, *demo_path)]) for name, cfg in ctrls.items()}
    mis = crane(base, 300.0, 1.3, *mismatch_draws(rng, 1, n)[0])
    out["demo_mismatched"] = {name: aggregate([run(cfg, mis, planner, path_params, *demo_path)]) for name, cfg in ctrls.items()}
    return out


def table(section: dict, names: list[str]) -> str:
    """A Markdown table of one section: a row per method."""
    head = ("| method | max abs e [rad, m, m] | RMS e [mrad, mm, mm] | valve entries / segment (max) "
            "| RMS du/dt [1/s] | plan time [s] | DONE |")
    rows = [head, "| --- | --- | --- | --- | --- | --- | --- |"]
    for name, a in section.items():
        rows.append(
            f"| {name} | {' / '.join(f'{v:.4f}' for v in a['max_abs_e'])} | "
            f"{' / '.join(f'{v * 1e3:.2f}' for v in a['rms_e'])} | "
            f"{' / '.join(str(v) for v in a['entries_per_segment_max'])} | "
            f"{' / '.join(f'{v:.2f}' for v in a['rms_dudt'])} | {a['plan_time_s']:.1f} | "
            f"{a['done_rate'] * a['runs']:.0f} of {a['runs']} |")
    return "\n".join(rows)


def checks(res: dict) -> dict:
    """The issue's "Must show" figures on the mismatched crane, random waypoint lists."""
    m = res["mismatched_random"]
    p, b = m["paper"], m["preset"]
    return {
        "preset_max_e_within_0.02rad_5mm_5mm": all(v <= t for v, t in zip(b["max_abs_e"], (0.02, 0.005, 0.005))),
        "preset_entries_per_segment_at_most_2": max(b["entries_per_segment_max"]) <= 2,
        "preset_rms_dudt_at_most_half_paper": all(x <= 0.5 * y for x, y in zip(b["rms_dudt"], p["rms_dudt"])),
        "preset_plan_time_within_1.05": b["plan_time_s"] <= 1.05 * p["plan_time_s"],
        "preset_all_done": b["done_rate"] == 1.0,
        "paper_max_e_within_0.04rad_0.01m": all(v <= t for v, t in zip(p["max_abs_e"], (0.04, 0.01, 0.01))),
    }


def plots(res: dict, directory: Path) -> None:
    """Bar charts of the sections, and the demo path's valve inputs (Fig 14) on the mismatched
    crane, paper against preset."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory.mkdir(parents=True, exist_ok=True)
    names = res["names"]
    for key in ("mismatched_random", "grid"):
        sec = res[key]
        fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
        methods = list(sec)
        x = np.arange(len(names))
        w = 0.8 / len(methods)
        for ax, (fkey, label) in zip(axes, (("max_abs_e", "max |e| [rad, m, m] (log)"),
                                            ("entries_per_segment_max", "valve entries into open / segment"),
                                            ("rms_dudt", "RMS du/dt [1/s] (log)"))):
            for m_i, m in enumerate(methods):
                ax.bar(x + m_i * w, sec[m][fkey], w, label=m)
            ax.set_xticks(x + 0.4 - w / 2, names)
            ax.set_title(label, fontsize=9)
            if fkey != "entries_per_segment_max":
                ax.set_yscale("log")
        axes[0].legend(fontsize=7)
        fig.suptitle(f"compare_methods: {key.replace('_', ' ')}", fontsize=10)
        fig.tight_layout()
        fig.savefig(directory / f"compare_{key}.png", dpi=110)
        plt.close(fig)
    ctrls = controllers()
    base = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    path_params = load_node_params("kbcrane_path_node")
    planner = PlannerConfig.from_params(path_params)
    demo = load_demo_path()
    n = len(names)
    mis = crane(base, 300.0, 1.3, np.full(n, -0.03), np.full(n, 0.03))
    for crane_name, sp in (("nominal", base), ("mismatched", mis)):
        fig, axes = plt.subplots(2, n, figsize=(14, 5.5), sharex=True)
        for m in ("paper", "preset"):
            r = run(ctrls[m], sp, planner, path_params, np.asarray(demo.start, float), np.asarray(demo.waypoints, float), stride=10)
            t = np.arange(r.u.shape[0]) * 0.01
            for i in range(n):
                axes[0, i].plot(t, r.u[:, i], lw=0.6, label=m)
                axes[1, i].plot(t, r.e[:, i], lw=0.6, label=m)
        for i, nm in enumerate(names):
            axes[0, i].set_title(f"{nm}: valve input u (Fig 14)", fontsize=9)
            axes[1, i].set_title(f"{nm}: error e (Fig 15)", fontsize=9)
            axes[1, i].set_xlabel("t [s]")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(f"demo path, {crane_name} crane" + (" (deadbands 0.03 narrower, 300 kg, friction x 1.3)"
                                                         if crane_name == "mismatched" else ""), fontsize=10)
        fig.tight_layout()
        fig.savefig(directory / f"compare_demo_{crane_name}.png", dpi=110)
        plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="few cases (about a minute)")
    ap.add_argument("--smoke", action="store_true", help="one short path on the mismatched crane (the test)")
    ap.add_argument("--seed", type=int, default=17)
    ap.add_argument("--json", help="write the figures to this JSON file")
    ap.add_argument("--plots", help="write PNG plots into this directory")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = compare(args.quick, args.seed, args.smoke)
    res["checks"] = checks(res)
    res["wall_s"] = round(time.perf_counter() - t0, 1)
    for key, title in (("mismatched_random", "mismatched crane (deadbands off by up to 0.03, 300 kg, friction x 1.3), random waypoint lists"),
                       ("grid", "payload 0/250/500 kg x friction x deadband mismatch, demo path and random lists"),
                       ("demo_nominal", "demo path, the crane file's crane"),
                       ("demo_mismatched", "demo path, mismatched crane (300 kg, friction x 1.3)")):
        if key not in res:
            continue
        print(f"\n### {title}\n\n{table(res[key], res['names'])}")
    print("\nchecks (issue 17, mismatched crane, random lists): " + json.dumps(res["checks"]))
    print(f"wall {res['wall_s']} s")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1) + "\n")
    if args.plots:
        plots(res, Path(args.plots))
    return 0


if __name__ == "__main__":
    sys.exit(main())

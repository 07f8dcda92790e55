"""Benchmark: the preset beyond the paper (issue 17) on many seeded draws of its test's case.

    .venv/bin/python bench/bench_preset_draws.py [--seeds 30] [--json PATH]

The draw of ``test/test_closed_loop_sim.py`` (:func:`draw`, which the test imports): per seed, a
crane whose valve deadbands are off from Table 5 by uniform draws up to +-0.03, with 300 kg and
friction x 1.3, and a start and two waypoints uniform in the inner 80 % of the position box.
Each draw runs ROS-free (:func:`kbcrane_control.tuning.closed_loop.run_closed_loop`: path,
controller and sim cores at 1 kHz, plan + goal_time) with the paper's controller and with
``beyond_paper.yaml`` (``--set NAME=VALUE``: a controller parameter over the preset's, to try a
variant). Per seed: max |e| per actuator, valve entries into open per segment
(|u| >= 0.1 after |u| < 0.05, the settle time counting to the last segment), RMS du/dt, and
whether the issue's limits hold (preset: 0.02 rad / 5 mm / 5 mm, at most 2 entries, RMS du/dt
at most half the paper's; the paper's method: 0.04 rad / 0.01 m). Prints a table; ``--json``.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from kbcrane_base.params_file import load_node_params, load_with_overrides
from kbcrane_cli.summary import valve_entries_per_segment
from kbcrane_control.controller import ControllerConfig
from kbcrane_control.tuning.closed_loop import default_planner_config, run_closed_loop
from kbcrane_path.planner import plan_waypoints
from kbcrane_sim.plant import SimParams


@dataclass(frozen=True)
class Draw:
    """One seeded case: the crane and the waypoint list (positions [rad, m, m])."""

    sim: SimParams
    start: np.ndarray
    waypoints: list[np.ndarray]


def draw(seed: int) -> Draw:
    """The issue's mismatched crane and a two-waypoint list, from ``seed``."""
    rng = np.random.default_rng(seed)
    p = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    sim = p.replace(
        payload_mass=300.0,
        valve_deadband_out=tuple(np.add(p.valve_deadband_out, rng.uniform(-0.03, 0.03, 3))),
        valve_deadband_in=tuple(np.add(p.valve_deadband_in, rng.uniform(-0.03, 0.03, 3))),
        **{k: tuple(np.multiply(getattr(p, k), 1.3)) for k in ("friction_static", "friction_coulomb", "friction_viscous")},
    )
    planner = default_planner_config()
    lo, hi = np.array(planner.limits.position_min), np.array(planner.limits.position_max)
    lo, hi = lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo)
    start = rng.uniform(lo, hi)
    return Draw(sim, start, [rng.uniform(lo, hi) for _ in range(2)])


def run_draw(seed: int, changes: dict[str, Any] | None = None) -> dict[str, Any]:
    """The paper's controller and the preset on draw ``seed``: their figures (see the module).

    :param changes: controller parameters set over the preset's (a variant to try).
    """
    case = draw(seed)
    planner = default_planner_config()
    path = load_node_params("kbcrane_path_node")
    controllers = {
        "paper": ControllerConfig.from_params(load_node_params("kbcrane_control_node")),
        "preset": ControllerConfig.from_params(
            {**load_with_overrides("kbcrane_control_node", None, ("beyond_paper.yaml",)), **(changes or {})}),
    }
    edges = plan_waypoints(case.start, case.waypoints, planner).segment_start_times
    out: dict[str, Any] = {"seed": seed}
    for name, cfg in controllers.items():
        r = run_closed_loop(controller=cfg, sim_params=case.sim, start=case.start, waypoints=case.waypoints,
                            planner=planner, settle=float(path["goal_time"]), record_every=1, seed=seed)
        after = r.trace.t >= r.plan_duration
        inside = np.all(np.abs(r.trace.x[after, 0] - case.waypoints[-1]) < np.asarray(path["goal_tolerance"]), axis=1)
        out[name] = {
            "max_abs_e": r.max_abs_e[0].tolist(),
            "entries": valve_entries_per_segment(r.trace.t, r.trace.u[:, 0], edges).max(axis=0).tolist(),
            "rms_du_dt": r.rms_du_dt[0].tolist(),
            "at_goal": bool(inside.any()),
        }
    p, b = out["paper"], out["preset"]
    out["misses"] = [what for what, bad in (
        ("slew > 0.02 rad", b["max_abs_e"][0] > 0.02),
        ("main > 5 mm", b["max_abs_e"][1] > 0.005),
        ("knuckle > 5 mm", b["max_abs_e"][2] > 0.005),
        ("entries > 2", max(b["entries"]) > 2),
        ("RMS du/dt > half the paper's", any(x > 0.5 * y for x, y in zip(b["rms_du_dt"], p["rms_du_dt"]))),
        ("not at the goal", not b["at_goal"]),
        ("paper's method over 0.04 rad / 0.01 m", p["max_abs_e"][0] > 0.04 or max(p["max_abs_e"][1:]) > 0.01),
    ) if bad]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=30, help="draws 0 .. N-1")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a controller parameter over the preset's, VALUE in YAML (e.g. k_p=[6,16,25]); repeatable")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    changes = {}
    for item in args.set:
        name, sep, value = item.partition("=")
        if not sep:
            ap.error(f"--set {item!r}: expected NAME=VALUE")
        changes[name] = yaml.safe_load(value)
    rows = [run_draw(seed, changes) for seed in range(args.seeds)]
    print("| seed | preset max abs e [mrad, mm, mm] | preset entries | paper max abs e | misses |")
    print("|---|---|---|---|---|")
    for r in rows:
        b, p = r["preset"], r["paper"]
        print(f"| {r['seed']} | {b['max_abs_e'][0] * 1e3:.2f} / {b['max_abs_e'][1] * 1e3:.2f} / {b['max_abs_e'][2] * 1e3:.2f} | "
              f"{' / '.join(map(str, b['entries']))} | {p['max_abs_e'][0] * 1e3:.1f} / {p['max_abs_e'][1] * 1e3:.1f} / "
              f"{p['max_abs_e'][2] * 1e3:.1f} | {', '.join(r['misses']) or '-'} |")
    worst = np.max([r["preset"]["max_abs_e"] for r in rows], axis=0)
    missed = [r["seed"] for r in rows if r["misses"]]
    print(f"\npreset worst max |e| {worst[0] * 1e3:.2f} mrad / {worst[1] * 1e3:.2f} mm / {worst[2] * 1e3:.2f} mm; "
          f"draws meeting every limit: {len(rows) - len(missed)} of {len(rows)} (missed: {missed})")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()

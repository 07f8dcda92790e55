"""kbcrane identify on a hidden-parameter crane: the real-time figure and whether the identified
file closes the gap (issue #15).

1. The three-axis experiment on the ROS-free sim core (kbcrane_commissioning.plant_io.SimPlantIO)
   playing hidden crane draw SEED: the plant time it takes is the real time it takes on the sim
   node or the crane (both 1 kHz, real time); accuracy against the hidden values.
2. The demo path on the ROS-free closed loop (kbcrane_control.tuning.closed_loop) with the hidden
   crane as the plant: the controller and planner with the crane file's values (Table 2, 5) and
   with the identified file over them. Prints the before/after table (max |e|, RMS e, RMS du/dt,
   final |e| against goal_tolerance).

    .venv/bin/python bench/bench_identify.py [--seed 1] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from kbcrane_base.params_file import load_node_params
from kbcrane_base.share import default_crane_file
from kbcrane_commissioning.experiment import Identifier, IdentifyConfig
from kbcrane_commissioning.output import write_parameters
from kbcrane_commissioning.plant_io import SimPlantIO
from kbcrane_commissioning.testing import hidden_sim_params
from kbcrane_control.controller import ControllerConfig
from kbcrane_control.tuning.closed_loop import run_closed_loop
from kbcrane_path.planner import PlannerConfig
from kbcrane_sim.mechanics import natural_frequencies

DEADBANDS = ("deadband_out", "deadband_in")


def merged(node: str, extra: Path | None, only: tuple[str, ...] | None = None) -> dict:
    p = load_node_params(node)
    if extra is not None:
        p.update({k: v for k, v in load_node_params(node, extra).items() if only is None or k in only})
    return p


def closed_loop(sp, extra: Path | None, seed: int, only: tuple[str, ...] | None = None) -> dict:
    ctrl = ControllerConfig.from_params(merged("kbcrane_control_node", extra, only))
    plan = PlannerConfig.from_params(merged("kbcrane_path_node", extra, only))
    tol = np.asarray(merged("kbcrane_path_node", extra)["goal_tolerance"])
    r = run_closed_loop(controller=ctrl, planner=plan, sim_params=sp, seed=seed, settle=3.0)
    s = r.summary()
    s["within_goal_tolerance"] = bool(np.all(r.final_abs_e[0] <= tol))
    return s


def _modal_at_lowest_ring(sp, ax) -> float | None:  # noqa: ANN001
    fitted = [r for r in ax.rings if r.fit.ok]
    if not fitted:
        return None
    low = min(fitted, key=lambda r: r.fit.omega_n)
    return float(natural_frequencies(sp, low.position)[ax.index])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    sp = hidden_sim_params(args.seed)
    cfg = IdentifyConfig.from_file()
    t0 = time.perf_counter()
    res = Identifier(SimPlantIO(sp, seed=args.seed), cfg).run()
    wall = time.perf_counter() - t0
    print(f"three axes: {res.plant_time:.1f} s plant time = real time on the 1 kHz sim node ({res.plant_time / 60:.1f} min); "
          f"{wall:.1f} s wall on the ROS-free core")
    out: dict = {"seed": args.seed, "plant_time_s": res.plant_time, "wall_s": wall, "axes": {}}
    for ax in res.axes.values():
        i = ax.index
        row = {
            "deadband_out": (ax.out.edge, sp.valve_deadband_out[i]), "deadband_in": (ax.inward.edge, sp.valve_deadband_in[i]),
            "v_max_out": (ax.out.top_speed, sp.limits.v_max_out[i]), "v_max_in": (ax.inward.top_speed, sp.limits.v_max_in[i]),
            # the sim's modal analysis for this actuator where the reported (lowest) ring rang
            "omega_n": (ax.omega_n, _modal_at_lowest_ring(sp, ax)),
        }
        out["axes"][ax.name] = row
        print(f"{ax.name}: " + ", ".join(f"{k} {v[0]:.4f}" + (f" ({'modal at the pose' if k == 'omega_n' else 'hidden'} "
                                                           f"{v[1]:.4f})" if v[1] is not None else "")
                                         for k, v in row.items()))
    with tempfile.TemporaryDirectory() as d:
        ident = Path(d) / "identified.yaml"
        write_parameters(res, ident, default_crane_file())
        before = closed_loop(sp, None, args.seed)
        after = closed_loop(sp, ident, args.seed, DEADBANDS)
        speeds = closed_loop(sp, ident, args.seed, (*DEADBANDS, "v_max_out", "v_max_in"))
        full = closed_loop(sp, ident, args.seed)
    out["before"], out["after"], out["speeds"], out["full"] = before, after, speeds, full
    print("| values | actuator | max abs e | RMS e | RMS du/dt [1/s] | final abs e | all within goal_tolerance |")
    print("|---|---|---|---|---|---|---|")
    for label, s in (("file (Table 5)", before), ("identified deadbands", after),
                     ("identified deadbands + top speeds (file omega_n)", speeds),
                     ("whole identified file (+ speeds, omega_n)", full)):
        for n in ("slew", "main", "knuckle"):
            print(f"| {label} | {n} | {s['max_abs_e'][n]:.4f} | {s['rms_e'][n]:.4f} | {s['rms_du_dt'][n]:.2f} | "
                  f"{s['final_abs_e'][n]:.5f} | {s['within_goal_tolerance']} |")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

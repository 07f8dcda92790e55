"""A tuned file of ``kbcrane tune --override beyond_paper.yaml`` (k_p and the options' gains as
genes, issue 17) beside the paper's method and the preset, on bench/compare_methods.py's cases.

eq 30 on the nominal demo path is what the GA minimizes; this shows what the tuned values do where
the preset was chosen: the issue's mismatched crane (deadbands off by up to 0.03, 300 kg, friction
x 1.3) on seeded random waypoint lists (the same draws as compare_methods.py's first section with
the same seed), and the demo path on the crane file's crane. Same loop, figures and table as
compare_methods.py (max |e|, RMS e, valve entries per segment, RMS du/dt, plan time, DONE).

Usage: ``.venv/bin/python bench/tuned_options.py RUN_DIR/kbcrane_control_gains.yaml [--paths 12]``
(about half a minute on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import compare_methods as cm  # noqa: E402

from kbcrane_base.params_file import load_node_params, load_with_overrides  # noqa: E402
from kbcrane_control.controller import NODE_NAME, ControllerConfig  # noqa: E402
from kbcrane_path.planner import PlannerConfig  # noqa: E402
from kbcrane_path.waypoints_file import load_demo_path  # noqa: E402
from kbcrane_sim.plant import SimParams  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("gains", help="the tuned file (kbcrane_control_gains.yaml of a kbcrane tune run)")
    ap.add_argument("--paths", type=int, default=12, help="random waypoint lists (compare_methods full: 12)")
    ap.add_argument("--seed", type=int, default=17, help="as compare_methods.py")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    ctrls = {k: v for k, v in cm.controllers().items() if k in ("paper", "preset")}
    ctrls["tuned"] = ControllerConfig.from_params(load_with_overrides(NODE_NAME, None, (args.gains,)))
    n = ctrls["paper"].n
    base = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    path_params = load_node_params("kbcrane_path_node")
    planner = PlannerConfig.from_params(path_params)
    rng = np.random.default_rng(args.seed)
    paths = cm.random_paths(rng, planner, args.paths, (3, 5))
    mism = cm.mismatch_draws(rng, args.paths, n)
    cases = [(cm.crane(base, 300.0, 1.3, *mism[i]), paths[i]) for i in range(args.paths)]
    res: dict = {"names": list(ctrls["paper"].names), "mismatched_random": {}, "demo_nominal": {}}
    for name, cfg in ctrls.items():
        runs = [cm.run(cfg, sp, planner, path_params, *p, seed=i) for i, (sp, p) in enumerate(cases)]
        res["mismatched_random"][name] = cm.aggregate(runs)
    demo = load_demo_path()
    demo_path = (np.asarray(demo.start, dtype=float), np.asarray(demo.waypoints, dtype=float))
    for name, cfg in ctrls.items():
        res["demo_nominal"][name] = cm.aggregate([cm.run(cfg, base, planner, path_params, *demo_path)])
    print(f"tuned file {args.gains}: k_p {list(ctrls['tuned'].k_p)}")
    print(f"\n### mismatched crane (deadbands off by up to 0.03, 300 kg, friction x 1.3), {args.paths} random "
          f"waypoint lists\n\n{cm.table(res['mismatched_random'], res['names'])}")
    print(f"\n### demo path, the crane file's crane\n\n{cm.table(res['demo_nominal'], res['names'])}")
    for who in ("preset", "tuned"):
        sub = {"mismatched_random": {"paper": res["mismatched_random"]["paper"], "preset": res["mismatched_random"][who]}}
        print(f"\nchecks of issue 17 for {who}: " + json.dumps(cm.checks(sub)))
    print(f"wall {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

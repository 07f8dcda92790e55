#!/usr/bin/env python3
"""Benchmark of ``kbcrane tune``: the GA of Section 5.1, population 50 x 30 generations on the
demo path (target under 60 s on the 2-core machine), and where the time goes.

Figures (all measured here, printed; ``--json PATH`` writes them):

- ``tune_wall_s``: wall time of the GA, 50 x 30 on the full demo path (target < 60 s);
  ``tune_cpu_s`` its CPU time (both threads), ``evaluations``, ``crane_steps``;
- ``tuned_k_p``, ``objective_tuned``, ``objective_table4``, ``reduction_percent``: the result,
  eq 30 of the tuned gains against Table 4's on the demo path (same noise);
- ``cpu_us_per_crane_step``: CPU per simulated crane and 1 ms step, the whole loop;
  ``sim_kernel_cpu_us_per_crane_step``: the sim's compiled step alone (held commands), i.e.
  the share the controller + objective add is the difference;
- ``generation_wall_s_threads1`` / ``_threads2``: one generation (50 individuals) on one and
  on two threads; ``numpy_loop_us_per_step_k50``: the numpy closed loop of
  kbcrane_control.tuning.closed_loop for the same batch, per 1 ms step (why the compiled loop);
- ``load_average_start``: the 1-minute load when the bench started (a busy machine inflates
  the wall times; the CPU figures are less sensitive).

The latest figures are in ``bench/results.md`` (``bench/run_all.sh``).

Usage: ``.venv/bin/python bench/bench_tune.py [--quick] [--json PATH] [--out RUN_DIR]``.
``--quick``: population 10 x 3 generations (a smoke run).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from kbcrane_control.tuning.closed_loop import run_closed_loop
from kbcrane_control.tuning.ga import GaConfig
from kbcrane_control.tuning.tuner import default_bounds, evaluate_population, make_problem, tune, write_run

TARGET_S = 60.0


def sim_kernel_cpu_per_crane_step(problem, k: int = 50, steps: int = 20000) -> float:
    """CPU [us] per crane-step of the sim's compiled step alone, commands held."""
    from kbcrane_sim.plant import CraneSim

    sim = CraneSim(problem.sim_params, k=k, seed=0)
    sim.reset(x0=problem.start)
    u = np.tile([0.5, 0.4, -0.4], (k, 1))
    sim.step(u, 10)
    c0 = time.process_time()
    sim.step(u, steps)
    return (time.process_time() - c0) / (k * steps) * 1e6


def numpy_loop_us_per_step(k: int = 50) -> float:
    """Wall [us] per 1 ms step of run_closed_loop with K copies (first demo segment, 2 s)."""
    r = run_closed_loop(np.tile([4.68, 4.72, 19.71], (k, 1)), waypoints=[[0.05, 1.505, 1.395]], settle=0.0)
    return r.wall_time / r.steps * 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="population 10 x 3 generations")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "out" / "tune_run",
                    help="run folder for the gains file and the report (default bench/out/tune_run)")
    args = ap.parse_args(argv)
    population, generations = (10, 3) if args.quick else (50, 30)
    load = os.getloadavg()[0]

    problem = make_problem()
    lower, upper = default_bounds(problem)
    cfg = GaConfig(lower=lower, upper=upper, population=population).checked()
    # Compile (or load the cached) kernel outside the timed run.
    evaluate_population(make_problem(waypoints=[[0.05, 1.505, 1.395]], settle=0.0), [[4.68, 4.72, 19.71]])

    def log(line, total):  # one line per generation, like kbcrane tune
        print(f"generation {line.generation + 1}/{total}: best {line.best:.6g} mean {line.mean:.6g} "
              f"k_p [{', '.join(f'{v:.4g}' for v in line.best_gains)}] ({line.elapsed:.1f} s)",
              file=sys.stderr, flush=True)

    c0 = time.process_time()
    result = tune(problem, cfg, generations, seed=0, on_generation=log)
    cpu = time.process_time() - c0
    summary = write_run(args.out, problem, result)
    crane_steps = result.ga.evaluations * problem.steps

    gen = np.random.default_rng(1).uniform(lower, upper, (population, 3))
    t1 = evaluate_population(problem, gen, threads=1).wall_time
    t2 = evaluate_population(problem, gen, threads=2).wall_time
    figures = {
        "population": population,
        "generations": generations,
        "path_seconds": problem.duration,
        "tune_wall_s": result.wall_time,
        "tune_wall_s_target": TARGET_S,
        "tune_cpu_s": cpu,
        "evaluations": result.ga.evaluations,
        "crane_steps": crane_steps,
        "cpu_us_per_crane_step": cpu / crane_steps * 1e6,
        "sim_kernel_cpu_us_per_crane_step": sim_kernel_cpu_per_crane_step(problem),
        "generation_wall_s_threads1": t1,
        "generation_wall_s_threads2": t2,
        "numpy_loop_us_per_step_k50": numpy_loop_us_per_step(),
        "tuned_k_p": [round(v, 4) for v in summary["tuned_k_p"]],
        "objective_tuned": summary["objective_tuned"],
        "objective_table4": summary["objective_table4"],
        "reduction_percent": 100.0 * summary["reduction"],
        "load_average_start": load,
        "cpus": os.cpu_count(),
        "report": summary["report"],
    }
    width = max(len(k) for k in figures)
    for key, value in figures.items():
        print(f"{key:<{width}}  {value:.4g}" if isinstance(value, float) else f"{key:<{width}}  {value}")
    verdict = "met" if result.wall_time < TARGET_S else f"missed by {result.wall_time - TARGET_S:.1f} s"
    quick = " (quick run)" if args.quick else ""
    print(f"target: 50 x 30 on the demo path under {TARGET_S:.0f} s: {verdict}{quick}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

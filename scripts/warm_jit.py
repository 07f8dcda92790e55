"""Compile kbcrane's numba kernels once, into their on-disk caches (run by scripts/setup.sh).

A cold compile of the sim kernel takes ~30 s (its helpers are inlined); without this the first
node start after a checkout would spend that inside a test's or a user's start-up wait. With
the cache warm a process loads the kernels in well under a second.
"""

from __future__ import annotations

import time

import numpy as np


def main() -> int:
    start = time.monotonic()
    from kbcrane_base.params_file import load_node_params
    from kbcrane_sim.plant import CraneSim, SimParams

    params = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    one = CraneSim(params, k=1)
    one.step(np.zeros(params.n))
    one.measure()
    batch = CraneSim(params, k=2)
    batch.step(np.zeros((2, params.n)), 10)
    batch.measure()

    from kbcrane_control.tuning.closed_loop import run_closed_loop

    run_closed_loop(k=1, waypoints=[[0.01, 1.501, 1.401]], settle=0.01)

    from kbcrane_control.tuning.tuner import evaluate_population, make_problem, table4_gains

    problem = make_problem(waypoints=[[0.01, 1.501, 1.401]], settle=0.01)
    evaluate_population(problem, np.array([table4_gains(), table4_gains()]), threads=1)
    print(f"[setup] numba kernels compiled and cached in {time.monotonic() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

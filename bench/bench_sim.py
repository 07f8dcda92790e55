#!/usr/bin/env python3
"""Benchmark of kbcrane_sim: how much faster than real time the plant runs, and why numba.

Figures (all measured here, printed; ``--json PATH`` writes them):

- ``rtf_single_per_step``: one crane, ``step(u)`` called once per 1 ms step with a fresh
  command and ``measure()`` each step, as a closed-loop test or the tuner drives it
  (target >= 100x real time);
- ``rtf_single_block``: one crane, ``step(u, 1000)`` (open-loop runs);
- ``batch64_crane_s_per_s``: 64 cranes, per-step calls with (64, 3) commands: simulated
  crane-seconds per wall second (target >= 5000, what the tuner needs);
- ``batch64_block_crane_s_per_s``: 64 cranes in 1000-step blocks (split over the CPUs'
  threads; the tuner's case, which runs whole populations per call);
- ``cpu_*``: crane-seconds per second of CPU time of one thread (the kernel's cost,
  independent of the machine's load, which ``load_average_1min`` records);
- ``numpy_floor_*``: a NumPy-vectorized step holding only part of the model (spool, deadband,
  flows, pressures, decoupled mechanics; no counterbalance, stiction or coupling), a lower
  bound on what a NumPy plant would cost, for the same K;
- ``pure_python_rtf``: the same kernel without numba (KBCRANE_SIM_NO_JIT=1, a subprocess);
- ``accuracy_*``: the 1 ms single-substep integrator against 20 substeps on a scripted
  manoeuvre (all valves, both directions, a stop): largest position / pressure difference.

Measured on the 2-core box (EPYC, load ~1-2 from other sessions), before -> after the
kernel work of issues 5/8 (helpers inlined at numba-IR level, error_model numpy, no scratch
array, per-step fast path in CraneSim): rtf_single_per_step 77 -> 145x; batch64 per-step
1165 -> 2153, blocks 1826 -> 6335 crane-s/s; cpu_batch64 1809 -> 3786 crane-s per CPU-second
(0.55 -> 0.26 us per crane-step); trajectories bit-identical (test_reference_trajectory.py).
First call after a source change compiles ~25 s (cached afterwards: ~0.3 s, kernel_load_s).

``--rope L --payload M``: the same with the payload M [kg] on a rope of L [m] (issue #18, the
rope pendulum's extra states and its coupling into the slew and booms).

Usage: ``.venv/bin/python bench/bench_sim.py [--quick] [--json PATH] [--rope 3 --payload 200]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from kbcrane_base.params_file import load_node_params
from kbcrane_sim.plant import CraneSim, SimParams


def _params() -> SimParams:
    return SimParams.from_params(load_node_params("kbcrane_sim_node"))


def _commands(k: int, n_steps: int, seed: int = 0) -> np.ndarray:
    """Valve commands that change every step (a controller's output), (n_steps, k, 3)."""
    rng = np.random.default_rng(seed)
    base = rng.uniform(-0.8, 0.8, (1, k, 3))
    wobble = 0.05 * np.sin(np.arange(n_steps) * 0.01)[:, None, None]
    return np.clip(base + wobble, -1, 1)


def bench_per_step(params: SimParams, k: int, seconds: float) -> float:
    """Simulated crane-seconds per wall second with one step() + measure() per 1 ms."""
    sim = CraneSim(params, k=k)
    n = int(seconds / params.dt)
    u = _commands(k, n)
    sim.step(u[0])  # warm
    sim.reset()
    t0 = time.perf_counter()
    for i in range(n):
        sim.step(u[i])
        sim.measure()
    wall = time.perf_counter() - t0
    return k * seconds / wall


def bench_block(params: SimParams, k: int, seconds: float) -> float:
    sim = CraneSim(params, k=k)
    u = _commands(k, 1)[0]
    sim.step(u)
    sim.reset()
    blocks = max(1, int(seconds))
    t0 = time.perf_counter()
    for _ in range(blocks):
        sim.step(u, int(1.0 / params.dt))
    wall = time.perf_counter() - t0
    return k * blocks / wall


def cpu_block(params: SimParams, k: int, seconds: float) -> float:
    """Like bench_block on one thread, but per second of this thread's CPU time: the kernel's
    cost whatever else loads the machine (wall figures on a shared 2-core box vary ~3x)."""
    sim = CraneSim(params, k=k, threads=1)
    u = _commands(k, 1)[0]
    sim.step(u)
    blocks = max(1, int(seconds))
    t0 = time.thread_time()
    for _ in range(blocks):
        sim.step(u, int(1.0 / params.dt))
    return k * blocks / (time.thread_time() - t0)


def numpy_floor(params: SimParams, k: int, seconds: float) -> float:
    """Crane-seconds per wall second of a partial NumPy-vectorized step (a lower bound)."""
    n = 3
    dt = params.dt
    aa = np.broadcast_to(np.array(params.area_out), (k, n)).copy()
    ab = np.broadcast_to(np.array(params.area_in), (k, n)).copy()
    up = np.broadcast_to(np.array(params.valve_deadband_out), (k, n)).copy()
    un = np.broadcast_to(np.array(params.valve_deadband_in), (k, n)).copy()
    qo = np.broadcast_to(np.array(params.q_max_out), (k, n)).copy()
    qi = np.broadcast_to(np.array(params.q_max_in), (k, n)).copy()
    alpha = 1 - np.exp(-dt / np.array(params.spool_time_constant))
    beta = params.bulk_modulus
    kr = qo / np.sqrt(params.meter_out_pressure_drop)
    mass = np.array([1.4e4, 1.1e5, 4.7e4])
    x = np.tile(np.array(params.initial_position), (k, 1))
    v = np.zeros((k, n))
    pa = np.full((k, n), 50e5)
    pb = np.full((k, n), 20e5)
    s = np.zeros((k, n))
    u = _commands(k, 1)[0]
    steps = int(seconds / dt)
    t0 = time.perf_counter()
    for _ in range(steps):
        s += (u - s) * alpha
        e = np.where(s > up, (s - up) / (1 - up), np.where(s < un, (s - un) / (1 + un), 0.0))
        f = pa * aa - pb * ab - 1e4 * v
        v += dt * f / mass
        x += dt * v
        va = 1e-3 + aa * (x - 1.0)
        vb = 1e-3 + ab * (2.0 - x)
        qin_a = np.where(e > 0, qo * e, 0.0)
        qin_b = np.where(e < 0, -qi * e, 0.0)
        r_a = np.sqrt(np.sqrt(pa * pa + 2.5e9))
        r_b = np.sqrt(np.sqrt(pb * pb + 2.5e9))
        qa = np.where(e < 0, -kr * e, 0.0) * pa / r_a
        qb = np.where(e > 0, kr * e, 0.0) * pb / r_b
        pa += dt * beta / va * (qin_a - qa - aa * v)
        pb += dt * beta / vb * (qin_b - qb + ab * v)
        np.maximum(pa, 0.0, out=pa)
        np.maximum(pb, 0.0, out=pb)
    wall = time.perf_counter() - t0
    return k * seconds / wall


def pure_python_rtf(seconds: float, rope: float = 0.0, payload: float = 0.0) -> float:
    """Real-time factor of the kernel without numba, one crane (subprocess)."""
    code = (
        "import time; from kbcrane_base.params_file import load_node_params;"
        "from kbcrane_sim.plant import CraneSim, SimParams;"
        "p = SimParams.from_params(load_node_params('kbcrane_sim_node'));"
        + (f"p = p.replace(rope_length={rope}, payload_mass={payload});" if rope > 0 else "")
        + "s = CraneSim(p);"
        f"n = int({seconds} / p.dt); t = time.perf_counter(); s.step([0.5, -0.5, 0.5], n);"
        f"print({seconds} / (time.perf_counter() - t))"
    )
    env = {**os.environ, "KBCRANE_SIM_NO_JIT": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def accuracy(params: SimParams) -> dict[str, float]:
    """Largest difference between 1 and 20 substeps per 1 ms step over a scripted manoeuvre."""
    fine = params.replace(substeps=20)
    script = [
        ([0.8, 0.0, 0.0], 1500), ([0.0, 0.8, 0.0], 1500), ([0.0, 0.0, 0.8], 1500), ([0.0, 0.0, 0.0], 1000),
        ([-0.8, -0.8, -0.8], 1500), ([0.0, 0.0, 0.0], 1000), ([0.3, 0.3, 0.3], 2000), ([0.0, 0.0, 0.0], 1000),
    ]
    sims = [CraneSim(params), CraneSim(fine)]
    dx = 0.0
    dp = 0.0
    for u, n in script:
        for _ in range(n // 50):
            for sim in sims:
                sim.step(u, 50)
            dx = max(dx, float(np.max(np.abs(sims[0].position - sims[1].position))))
            pa0, pb0 = sims[0].pressures
            pa1, pb1 = sims[1].pressures
            dp = max(dp, float(np.max(np.abs(pa0 - pa1))), float(np.max(np.abs(pb0 - pb1))))
    return {"accuracy_max_position_diff_m": dx, "accuracy_max_pressure_diff_bar": dp / 1e5}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs (CI smoke)")
    ap.add_argument("--json", type=Path, help="write the figures to this file")
    ap.add_argument("--rope", type=float, default=0.0, help="rope length [m]: the payload hangs on a rope (issue #18)")
    ap.add_argument("--payload", type=float, default=None, help="payload mass [kg] (default: the crane file's)")
    args = ap.parse_args()
    params = _params()
    if args.rope > 0.0 or args.payload is not None:
        params = params.replace(rope_length=args.rope,
                                payload_mass=params.payload_mass if args.payload is None else args.payload)
        print(f"payload {params.payload_mass:g} kg on a rope of {params.rope_length:g} m")
    t0 = time.perf_counter()
    CraneSim(params).step([0.0, 0.0, 0.0])
    load = time.perf_counter() - t0
    span = 2.0 if args.quick else 10.0
    figures: dict[str, float] = {"kernel_load_s": load}
    figures["rtf_single_per_step"] = bench_per_step(params, 1, span)
    figures["rtf_single_block"] = bench_block(params, 1, 5 * span)
    figures["batch64_crane_s_per_s"] = bench_per_step(params, 64, span / 2)
    figures["batch64_block_crane_s_per_s"] = bench_block(params, 64, span / 2)
    figures["cpu_single_crane_s_per_cpu_s"] = cpu_block(params, 1, 2 * span)
    figures["cpu_batch64_crane_s_per_cpu_s"] = cpu_block(params, 64, span / 5)
    figures["load_average_1min"] = os.getloadavg()[0]
    figures["numpy_floor_single_rtf"] = numpy_floor(params, 1, span / 5)
    figures["numpy_floor_batch64_crane_s_per_s"] = numpy_floor(params, 64, span / 5)
    figures["pure_python_rtf"] = pure_python_rtf(0.2 if args.quick else 0.5, params.rope_length, params.payload_mass)
    figures.update(accuracy(params))
    width = max(len(k) for k in figures)
    for key, value in figures.items():
        print(f"{key:<{width}}  {value:12.4g}")
    single = figures["rtf_single_per_step"]
    b_step = figures["batch64_crane_s_per_s"]
    b_block = figures["batch64_block_crane_s_per_s"]
    print(
        f"targets: single per-step >= 100x real time: {'met' if single >= 100 else 'NOT met'} ({single:.0f}x); "
        f"batch of 64 >= 5000 crane-s/s: blocks {'met' if b_block >= 5000 else 'NOT met'} ({b_block:.0f}), "
        f"per-step calls {'met' if b_step >= 5000 else 'NOT met'} ({b_step:.0f}; one thread, bound by the "
        f"kernel's {1e6 / figures['cpu_batch64_crane_s_per_cpu_s'] / 1e3:.2f} us per crane-step)"
    )
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

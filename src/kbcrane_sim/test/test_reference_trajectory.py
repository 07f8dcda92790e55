"""Pins the simulation's output: a fixed 2 s command script against a stored reference run.

The reference (``data/reference_trajectory.npz``) was recorded with the kernel as it was
before the performance work of issue 5 / 8 (bench_sim targets); any later change to the
kernel or to ``CraneSim.step`` / ``measure`` must reproduce it to rounding (max difference
< 1e-9 in SI units, pressures compared in bar). The script drives every branch the plant has:
both directions on every valve, neutral, NaN, commands beyond +-1, the deadband, an end stop
(copy 2 starts 2 mm from the main cylinder's lower stop), payload variation, per-step calls
with a fresh command each step (a closed loop) and held blocks, and the sensor model (noise,
quantization, delay, the filtered velocity).

Regenerate only on a deliberate physics change:
``.venv/bin/python src/kbcrane_sim/test/test_reference_trajectory.py --write``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from kbcrane_base.params_file import load_node_params
from kbcrane_sim.plant import CraneSim, SimParams

DATA = Path(__file__).resolve().parent / "data" / "reference_trajectory.npz"
TOL = 1e-9


def _script(n_steps: int) -> np.ndarray:
    """The command of every step (n_steps, 3, 3): per copy a different phase of the script."""
    t = np.arange(n_steps) * 1e-3
    base = np.array([
        [0.8, 0.6, -0.7],
        [-0.9, -0.5, 0.9],
        [0.0, 0.0, 0.0],
        [np.nan, 1.5, -1.5],
        [0.05, -0.05, 0.1],  # inside the deadband
        [-0.4, -0.9, 0.3],
        [0.0, 0.0, 0.0],
        [0.6, 0.3, -0.3],
    ])
    seg = np.minimum((t / 0.25).astype(int), len(base) - 1)
    u = np.empty((n_steps, 3, 3))
    for k in range(3):
        row = base[(seg + 3 * k) % len(base)]
        wobble = 0.1 * np.sin(2 * np.pi * (1.5 + k) * t)[:, None]
        u[:, k] = row + wobble
    return u


def _run() -> dict[str, np.ndarray]:
    params = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    out: dict[str, list[np.ndarray]] = {key: [] for key in ("x", "v", "pa", "pb", "spool", "cba", "cbb", "mx", "mv", "me")}

    def record(sim: CraneSim) -> None:
        m = sim.measure()
        pa, pb = sim.pressures
        cba, cbb = sim.cb_opening
        for key, val in (("x", sim.position), ("v", sim.velocity), ("pa", pa / 1e5), ("pb", pb / 1e5),
                         ("spool", sim.spool), ("cba", cba), ("cbb", cbb),
                         ("mx", m.position), ("mv", m.velocity), ("me", m.effort / 1e5)):
            out[key].append(val.copy())

    # A batch of 3 (payload varied, copy 2 next to a stop), per-step calls with fresh commands.
    batch = CraneSim(params, k=3, seed=7, variations={"payload_mass": np.array([0.0, 150.0, 400.0])}, threads=1)
    x0 = np.array([[0.0, 1.5, 1.4], [0.3, 1.45, 1.45], [-0.2, 1.302, 1.25]])
    batch.reset(x0)
    u = _script(2000)
    for i in range(2000):
        batch.step(u[i])
        if i % 10 == 9:
            record(batch)
    # One crane driven step by step with (3,) commands, as the sim node and a closed loop do.
    single = CraneSim(params, k=1, seed=3)
    for i in range(2000):
        single.step(u[i, 1])
        if i % 10 == 9:
            record(single)
    # Held blocks (open-loop runs), and the threaded path of a big batch.
    big = CraneSim(params, k=8, seed=1, threads=2)
    for j in range(8):
        big.step(u[250 * j + 10, j % 3], 500)
        record(big)
    return {key: np.concatenate([a.reshape(-1) for a in vals]) for key, vals in out.items()}


def test_trajectory_equals_the_stored_reference() -> None:
    ref = np.load(DATA)
    got = _run()
    for key, val in got.items():
        assert val.shape == ref[key].shape, key
        diff = float(np.max(np.abs(val - ref[key])))
        assert diff < TOL, f"{key}: max difference {diff:.3g} from the reference"


if __name__ == "__main__":
    if "--write" in sys.argv:
        DATA.parent.mkdir(exist_ok=True)
        np.savez_compressed(DATA, **_run())
        print(f"wrote {DATA}")


@pytest.mark.slow  # compiles the kernel for the batch entry point's array layout: about 30 s
def test_kernel_state_entry_point_equals_step() -> None:
    """advance(u, 1, *sim.kernel_state().part(...)) per slice is the same as sim.step(u)."""
    from kbcrane_sim.integrator import advance

    params = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    a = CraneSim(params, k=4, seed=5, threads=1)
    b = CraneSim(params, k=4, seed=5, threads=1)
    u = _script(300)[:, np.r_[0, 1, 2, 0]]
    for i in range(300):
        a.step(u[i])
        ks = b.kernel_state()
        for lo, hi in ((0, 1), (1, 4)):
            advance(np.ascontiguousarray(u[i, lo:hi]), 1, *ks.part(lo, hi))
        b.steps_done(1)
    assert b.time == a.time
    np.testing.assert_array_equal(b.position, a.position)
    np.testing.assert_array_equal(b.measure().position, a.measure().position)
    np.testing.assert_array_equal(b.measure().effort, a.measure().effort)

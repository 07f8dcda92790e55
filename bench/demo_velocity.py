"""RMS(v - v_ref) of each actuator in the constant-velocity phases of a recorded goal (issue 16).

    .venv/bin/python bench/demo_velocity.py RUN.mcap [RUN2.mcap ...]

v: the velocity from the measured positions over 50 ms (centred difference), as issue 16 defines
it, not the node's filtered velocity; v_ref: the setpoint's velocity (eq 28) at the same instant;
constant-velocity phases: the setpoint moving, its acceleration zero and its velocity not. A
crane that follows its feed-forward without oscillating shows a few tenths of mm/s here; the sim
before issue 16 showed about 10 mm/s on the cylinders (docs/sim-fidelity.md).
"""

from __future__ import annotations

import argparse

import numpy as np

from kbcrane_base.params_file import load_node_params
from kbcrane_cli.recording import load_run

HALF_WINDOW_S = 0.025


def rms_velocity_error(path: str) -> dict[str, tuple[float, float]]:
    """Per actuator: (RMS(v - v_ref) [rad/s or m/s], seconds of constant-velocity phase)."""
    r = load_run(path)
    t, x = r.state_t, r.state_x
    tc = t[(t > t[0] + HALF_WINDOW_S) & (t < t[-1] - HALF_WINDOW_S)]
    n = x.shape[1]
    v = np.stack([(np.interp(tc + HALF_WINDOW_S, t, x[:, i]) - np.interp(tc - HALF_WINDOW_S, t, x[:, i]))
                  / (2 * HALF_WINDOW_S) for i in range(n)], axis=1)
    v_ref = np.stack([np.interp(tc, r.sp_t, r.sp_v[:, i]) for i in range(n)], axis=1)
    a_ref = np.gradient(v_ref, tc, axis=0)
    moving = r.sp_t[r.sp_moving.astype(bool)]
    window = (tc > moving[0]) & (tc < moving[-1])
    out = {}
    for i, name in enumerate(r.names):
        const = window & (np.abs(a_ref[:, i]) < 1e-6) & (np.abs(v_ref[:, i]) > 1e-4)
        seconds = float(np.sum(np.diff(tc)[const[1:]]))
        out[name] = (float(np.sqrt(np.mean((v[const, i] - v_ref[const, i]) ** 2))), seconds)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("recordings", nargs="+", help="MCAP files of kbcrane record (e.g. runs/<date>-demo/demo.mcap)")
    args = ap.parse_args()
    shared = load_node_params("kbcrane_path_node")
    units = dict(zip(shared["actuator_names"], shared["actuator_units"]))  # the crane file's
    for path in args.recordings:
        figures = rms_velocity_error(path)
        words = [f"{name} {1e3 * rms:.2f} m{units.get(name, '?')}/s over {s:.0f} s"
                 for name, (rms, s) in figures.items()]
        print(f"{path}: RMS(v - v_ref) in constant-velocity phases: " + "; ".join(words))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

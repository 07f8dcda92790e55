"""Sim fidelity (issue 16): does the simulated crane move steadily with its valves held open?

Runs on the ROS-free sim core (no nodes, no DDS) and writes the figures of
docs/sim-fidelity.md:

- the issue's grid: 9 poses x every pair and the triple of actuators x both directions x
  10 / 30 / 55 / 80 % of top speed (6336 cases), valves held open (kbcrane_sim.steady_motion):
  the 50 ms-smoothed velocity's std against 5 % of its mean + 0.5 mm/s, for the crane as it was
  before issue 16 ("before"), the crane file ("default") and the variant file ("variant");
- one-at-a-time sweeps of the counterbalance (CB) valve and the other candidates (pilot ratio,
  poppet lag, crack pressure, Delta p, damping, bulk modulus, chamber volumes, spool lag)
  on the main/knuckle cases, around "before" and around "default";
- a linearization of the 1 ms step map about steady motions (Newton on the map's fixed point
  with the positions frozen, Jacobian by central differences, all perturbations in one batch):
  the least-damped oscillatory pole over poses and motions, and against the pilot ratio;
- time traces of the issue's case, and the ROS-free closed loop on the demo path
  (kbcrane_control's run_closed_loop, k_p = 0 and Table 4): RMS(v - v_ref) in the
  constant-velocity phases and the velocities (the paper's Fig 17).

Usage: ``.venv/bin/python bench/fidelity_sweep.py [--quick] [--skip-linear] [--json FILE]
[--plots DIR]`` (about 6 min on 2 cores; --quick about 1 min).
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

from kbcrane_base.params_file import load_node_params
from kbcrane_base.share import config_file
from kbcrane_sim import layout as L
from kbcrane_sim.plant import CraneSim, SimParams
from kbcrane_sim.steady_motion import command_for_fraction, held_opening_runs

REPO = Path(__file__).resolve().parents[1]
VARIANT = "hmf2020k4_cbv_unstable.yaml"
#: The crane file's values before issue 16 (the rest of the crane is the same).
BEFORE = {"cb_pilot_ratio": (3.0, 3.0, 3.0), "cb_time_constant": 0.02, "friction_viscous": (1.0e4, 3.0e5, 4.0e5)}
POSES = [np.array([0.0, xm, xk]) for xm in (1.40, 1.50, 1.60) for xk in (1.30, 1.40, 1.50)]
ISSUE_CASE = np.array([0.0, -0.11, 0.28])


def crane(name: str) -> SimParams:
    """"default" (the crane file), "variant" (crane file + variant file) or "before"."""
    raw = load_node_params("kbcrane_sim_node")
    if name == "variant":
        raw.update(load_node_params("kbcrane_sim_node", config_file(VARIANT), include_shared=False))
    p = SimParams.from_params(raw)
    return p.replace(**BEFORE) if name == "before" else p


# ---------------------------------------------------------------- open loop, valves held open
def grid_cases(speeds: tuple[float, ...], sets=((0, 1), (0, 2), (1, 2), (0, 1, 2))) -> tuple[np.ndarray, np.ndarray]:
    poses, fracs = [], []
    for pose in POSES:
        for act in sets:
            for dirs in itertools.product((-1.0, 1.0), repeat=len(act)):
                for sp in itertools.product(speeds, repeat=len(act)):
                    f = np.zeros(3)
                    f[list(act)] = np.asarray(dirs) * np.asarray(sp)
                    poses.append(pose)
                    fracs.append(f)
    return np.array(poses), np.array(fracs)


def grid_figures(p: SimParams, speeds: tuple[float, ...]) -> dict:
    poses, fracs = grid_cases(speeds)
    t0 = time.perf_counter()
    run = held_opening_runs(p, poses, fracs)
    wall = time.perf_counter() - t0
    r = run.ratio()
    j = int(np.argmax(r))
    mk = fracs[:, 0] == 0
    return {
        "cases": int(len(r)), "failing": int(np.sum(r > 1)), "worst_ratio": float(r[j]),
        "median_ratio": float(np.median(r)), "worst_pose": run.pose[j].round(3).tolist(),
        "worst_fraction": fracs[j].tolist(), "worst_mean": run.mean[j].tolist(), "worst_std": run.std[j].tolist(),
        "main_knuckle_failing": int(np.sum(r[mk] > 1)), "main_knuckle_cases": int(np.sum(mk)),
        "wall_s": round(wall, 1), "_ratio": r,
    }


def screen(p: SimParams, speeds=(0.1, 0.3, 0.55, 0.8)) -> float:
    """Worst std / bound over the main/knuckle pairs (the cases that oscillate)."""
    poses, fracs = grid_cases(speeds, sets=((1, 2),))
    return float(held_opening_runs(p, poses, fracs).ratio().max())


SWEEPS = {
    "cb_pilot_ratio": ("pilot ratio rho [-]", [1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0], lambda v: {"cb_pilot_ratio": (v,) * 3}),
    "cb_time_constant": ("CB poppet lag [s]", [0.005, 0.01, 0.02, 0.05, 0.1, 0.2], lambda v: {"cb_time_constant": v}),
    "cb_crack_pressure": ("crack pressure main/knuckle [bar]", [230.0, 280.0, 350.0],
                          lambda v: {"cb_crack_pressure_a": (100e5, v * 1e5, v * 1e5), "cb_crack_pressure_b": (100e5, v * 1e5, v * 1e5)}),
    "cb_delta_p": ("Delta p closed-open [bar]", [5.0, 10.0, 20.0, 40.0], lambda v: {"cb_delta_p": v * 1e5}),
    "friction_viscous": ("viscous damping main/knuckle x crane file", [0.33, 0.6, 1.0, 2.0, 4.0], None),
    "bulk_modulus": ("bulk modulus [GPa]", [0.3, 0.7, 1.4], lambda v: {"bulk_modulus": v * 1e9}),
    "dead_volume": ("dead volumes x crane file", [0.5, 1.0, 2.0], None),
    "spool_time_constant": ("spool lag [s]", [0.01, 0.05, 0.1], lambda v: {"spool_time_constant": (v,) * 3}),
}


def sweep_changes(p: SimParams, key: str, v: float) -> dict:
    if key == "friction_viscous":
        f = p.friction_viscous
        return {"friction_viscous": (f[0], f[1] * v, f[2] * v)}
    if key == "dead_volume":
        return {"dead_volume_a": tuple(x * v for x in p.dead_volume_a), "dead_volume_b": tuple(x * v for x in p.dead_volume_b)}
    return SWEEPS[key][2](v)


def sweeps(bases: dict[str, SimParams], quick: bool) -> dict:
    out: dict = {}
    speeds = (0.1, 0.3, 0.8) if quick else (0.1, 0.3, 0.55, 0.8)
    for key, (_, values, _) in SWEEPS.items():
        out[key] = {name: [screen(p.replace(**sweep_changes(p, key, v)), speeds) for v in values] for name, p in bases.items()}
        print(f"  sweep {key}: " + "; ".join(f"{n} " + " ".join(f"{x:.2g}" for x in r) for n, r in out[key].items()), flush=True)
    return out


# ---------------------------------------------------------------- linearization
_IDX = [L.S_V, L.S_PA, L.S_PB, L.S_SPOOL, L.S_CBA, L.S_CBB]
_SCALE = np.array([1e-2, 1e6, 1e6, 1.0, 1.0, 1.0])
#: Largest fixed-point residual (scaled units) of an operating point that counts as converged.
CONVERGED = 1e-7


class StepMap:
    """The 1 ms step map of one crane with its positions frozen at ``x``, evaluated for many
    states at once (one batch step): z (M, 18) scaled states -> z' (M, 18)."""

    def __init__(self, p: SimParams, x: np.ndarray, u: np.ndarray, m: int) -> None:
        self.sim = CraneSim(p, k=m, threads=1)
        self.sim.reset(x)
        self.x = self.sim.position[0].copy()
        self.u = np.asarray(u, dtype=float).reshape(3)
        self.state = self.sim.kernel_state().state  # view, written in place

    def __call__(self, z: np.ndarray) -> np.ndarray:
        st = self.state
        st[:, :, L.S_X] = self.x
        st[:, :, _IDX] = z.reshape(-1, 3, len(_IDX)) * _SCALE
        self.sim.step(self.u, 1)
        return (st[:, :, _IDX] / _SCALE).reshape(len(z), -1)


def operating_point(p: SimParams, pose: np.ndarray, frac: np.ndarray, eps: float = 1e-6, iters: int = 80):
    """Steady motion at ``pose``: (z, Jacobian, residual). Warm start from a copy with the same
    equilibrium but slow dynamics (long CB lag, soft oil), which settles where the real one may not."""
    u = command_for_fraction(p, frac)
    warm = StepMap(p.replace(cb_time_constant=1.0, bulk_modulus=0.1e9), pose, u, 1)
    z = (warm.state[0][:, _IDX] / _SCALE).reshape(1, -1)
    for _ in range(80):
        for _ in range(100):
            z = warm(z)
    z = z[0]
    n = len(z)
    f = StepMap(p, pose, u, 2 * n + 1)
    pert = np.vstack([np.eye(n) * eps, -np.eye(n) * eps, np.zeros((1, n))])
    for _ in range(iters):
        g = f(z + pert)
        jac = (g[:n] - g[n:2 * n]).T / (2 * eps)
        r = g[-1] - z
        dz = np.linalg.lstsq(jac - np.eye(n), -r, rcond=1e-12)[0]
        big = np.max(np.abs(dz))
        z = z + (dz * 0.05 / big if big > 0.05 else dz)
        if big < 1e-11:
            break
    g = f(z + pert)
    jac = (g[:n] - g[n:2 * n]).T / (2 * eps)
    return z, jac, float(np.max(np.abs(g[-1] - z)))


def least_damped(jac: np.ndarray, dt: float, w_min: float = 2.0) -> tuple[float, float]:
    """(damping ratio, frequency [rad/s]) of the oscillatory pole with the largest real part."""
    lam = np.linalg.eigvals(jac).astype(complex)
    s = np.log(lam[np.abs(lam) > 1e-9]) / dt
    osc = s[s.imag > w_min]
    if len(osc) == 0:
        return float("nan"), float("nan")
    j = int(np.argmax(osc.real))
    return float(-osc[j].real / abs(osc[j])), float(osc[j].imag)


def linear_map(p: SimParams, quick: bool) -> list[dict]:
    out = []
    n = 3 if quick else 5
    for xm in np.linspace(1.34, 1.66, n):
        for xk in np.linspace(1.24, 1.56, n):
            for sm, sk in itertools.product((-1, 1), (-1, 1)):
                for fm, fk in ((0.3, 0.3), (0.8, 0.3), (0.3, 0.8)):
                    frac = np.array([0.0, sm * fm, sk * fk])
                    _, jac, res = operating_point(p, np.array([0.0, xm, xk]), frac)
                    zeta, w = least_damped(jac, p.dt)
                    out.append({"pose": [float(xm), float(xk)], "fraction": frac.tolist(), "zeta": zeta, "omega": w, "residual": res})
    return out


# ---------------------------------------------------------------- closed loop on the demo path
def closed_loop(p: SimParams) -> dict:
    try:
        from kbcrane_control.tuning.closed_loop import run_closed_loop
    except ImportError:  # before the tuning package
        from kbcrane_control.closed_loop import run_closed_loop
    out = {}
    for label, kp in (("kp0", [0.0, 0.0, 0.0]), ("table4", None)):
        r = run_closed_loop(kp, sim_params=p, record_every=1)
        tr = r.trace
        x = tr.x[:, 0, :] if tr.x.ndim == 3 else tr.x
        v = smoothed_velocity(x, tr.t[1] - tr.t[0])
        out[label] = {"rms_v_err": cv_rms(v, tr.v_ref, tr.t[1] - tr.t[0]).tolist(), "max_abs_e": r.max_abs_e[0].tolist(),
                      "rms_e": r.rms_e[0].tolist(), "_t": tr.t, "_v": v, "_v_ref": tr.v_ref}
    return out


def smoothed_velocity(x: np.ndarray, dt: float, smooth: float = 0.05) -> np.ndarray:
    """Centered difference over ``smooth`` seconds (NaN at the ends)."""
    h = int(round(smooth / dt / 2))
    v = np.full_like(x, np.nan)
    v[h:-h] = (x[2 * h:] - x[:-2 * h]) / (2 * h * dt)
    return v


def cv_rms(v: np.ndarray, v_ref: np.ndarray, dt: float, smooth: float = 0.05) -> np.ndarray:
    """RMS(v - v_ref) over the constant-velocity phases (v_ref constant and not 0), leaving out
    the smoothing's half-width at each end of a phase."""
    a = np.abs(np.gradient(v_ref, dt, axis=0))
    const = (a < 1e-9) & (np.abs(v_ref) > 1e-9)
    h = int(round(smooth / dt / 2))
    inner = const.copy()
    for s in range(1, h + 1):
        inner[s:] &= const[:-s]
        inner[:-s] &= const[s:]
    d = np.where(inner, v - v_ref, np.nan)
    return np.sqrt(np.nanmean(d**2, axis=0))


def issue_trace(p: SimParams, seconds: float = 6.0) -> dict:
    sim = CraneSim(p, k=1)
    sim.reset([0.0, 1.5, 1.4])
    ramp = 6.0 / p.limits.omega_n[1]
    rows = []
    for s in range(int(seconds / p.dt)):
        sim.step(command_for_fraction(p, ISSUE_CASE * min(1.0, s * p.dt / ramp)))
        pa, pb = sim.pressures
        ca, cb = sim.cb_opening
        rows.append(np.r_[sim.position[0], pa[0] / 1e5, pb[0] / 1e5, ca[0], cb[0]])
    r = np.array(rows)
    return {"t": np.arange(len(r)) * p.dt, "x": r[:, :3], "pa": r[:, 3:6], "pb": r[:, 6:9], "ca": r[:, 9:12], "cb": r[:, 12:15]}


# ---------------------------------------------------------------- plots
def plots(res: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    # 1. the grid: std / bound per case
    fig, ax = plt.subplots(figsize=(8, 4))
    for name, c in (("before", "C3"), ("variant", "C1"), ("default", "C0")):
        r = np.sort(res["grid"][name]["_ratio"])
        ax.semilogy(np.arange(len(r)) / len(r) * 100, np.maximum(r, 1e-3), color=c, label=name)
    ax.axhline(1.0, color="k", ls="--", lw=0.8)
    ax.set_xlabel("cases, sorted [%]")
    ax.set_ylabel("std / (5 % |mean| + 0.5 mm/s)")
    ax.set_title("Valves held open: 6336 cases (9 poses, pairs and triple, both directions, 10-80 %)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "grid_ratio.png", dpi=90)
    plt.close(fig)
    # 2. sweeps
    keys = list(SWEEPS)
    fig, axes = plt.subplots(2, 4, figsize=(14, 6.5))
    for ax, key in zip(axes.flat, keys):
        label, values, _ = SWEEPS[key]
        for name, c in (("before", "C3"), ("default", "C0")):
            ax.semilogy(values, np.maximum(res["sweeps"][key][name], 1e-3), "o-", color=c, label=f"around {name}")
        ax.axhline(1.0, color="k", ls="--", lw=0.8)
        ax.set_xlabel(label)
        if key in ("cb_pilot_ratio", "cb_time_constant"):
            ax.set_xscale("log")
    axes[0, 0].set_ylabel("worst std / bound")
    axes[1, 0].set_ylabel("worst std / bound")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("One value at a time, main/knuckle pairs (9 poses x 4 directions x 16 speed pairs)")
    fig.tight_layout()
    fig.savefig(out / "sweeps.png", dpi=90)
    plt.close(fig)
    # 3. linearization
    if "linear" in res:
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
        for name, c in (("before", "C3"), ("default", "C0")):
            pts = [d for d in res["linear"]["map"][name] if d["residual"] < CONVERGED]
            axes[0].scatter([d["omega"] for d in pts], [d["zeta"] for d in pts], s=12, color=c, label=name)
        axes[0].axhline(0, color="k", lw=0.8)
        axes[0].set_xlabel("frequency of the least-damped pole [rad/s]")
        axes[0].set_ylabel("its damping ratio")
        axes[0].set_title("Steady motions over the workspace (main/knuckle moving)")
        axes[0].legend()
        rl = res["linear"]["rho"]
        for case, c in zip(rl, ("C0", "C1", "C2")):
            axes[1].plot(rl[case]["rho"], rl[case]["zeta"], "o-", color=c, label=case)
        axes[1].axhline(0, color="k", lw=0.8)
        axes[1].set_xlabel("pilot ratio rho (main and knuckle), other values of 'before'")
        axes[1].set_ylabel("damping ratio of the least-damped pole")
        axes[1].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "linearization.png", dpi=90)
        plt.close(fig)
    # 4. the issue's case, before and after
    fig, axes = plt.subplots(3, 2, figsize=(13, 8), sharex=True)
    for col, name in enumerate(("before", "default")):
        tr = res["traces"][name]
        v = smoothed_velocity(tr["x"], 0.001)
        axes[0, col].plot(tr["t"], v[:, 1] * 1e3, label="main")
        axes[0, col].plot(tr["t"], v[:, 2] * 1e3, label="knuckle")
        axes[0, col].set_ylabel("velocity (50 ms) [mm/s]")
        axes[0, col].set_title(f"{name}: main in 11 %, knuckle out 28 %, from mid-stroke")
        axes[0, col].legend(fontsize=8)
        axes[1, col].plot(tr["t"], tr["pa"][:, 1], label="main p_a")
        axes[1, col].plot(tr["t"], tr["pb"][:, 1], label="main p_b (pilot)")
        axes[1, col].plot(tr["t"], tr["pa"][:, 2], label="knuckle p_a (pilot)")
        axes[1, col].plot(tr["t"], tr["pb"][:, 2], label="knuckle p_b")
        axes[1, col].set_ylabel("[bar]")
        axes[1, col].legend(fontsize=7, ncol=2)
        axes[2, col].plot(tr["t"], tr["ca"][:, 1], label="main CB a")
        axes[2, col].plot(tr["t"], tr["cb"][:, 2], label="knuckle CB b")
        axes[2, col].set_ylabel("CB opening")
        axes[2, col].set_xlabel("t [s]")
        axes[2, col].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "issue_case.png", dpi=90)
    plt.close(fig)
    # 5. closed loop, Fig 17-like
    fig, axes = plt.subplots(3, 2, figsize=(13, 8), sharex=True)
    units = ("mrad/s", "mm/s", "mm/s")
    for col, name in enumerate(("before", "default")):
        cl = res["closed_loop"][name]["table4"]
        for i, act in enumerate(("slew", "main", "knuckle")):
            axes[i, col].plot(cl["_t"], cl["_v"][:, i] * 1e3, lw=0.6, label="v (50 ms)")
            axes[i, col].plot(cl["_t"], cl["_v_ref"][:, i] * 1e3, "k--", lw=0.8, label="v_ref")
            axes[i, col].set_ylabel(f"{act} [{units[i]}]")
        axes[0, col].set_title(f"{name}: demo path, Table 4 gains (ROS-free closed loop)")
        axes[2, col].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "closed_loop_velocity.png", dpi=90)
    plt.close(fig)


def _public(obj):
    """The JSON-able figures: no traces, no arrays, no keys starting with '_'."""
    if isinstance(obj, dict):
        return {k: _public(v) for k, v in obj.items()
                if not str(k).startswith("_") and k != "traces" and not isinstance(v, np.ndarray)}
    if isinstance(obj, list):
        return [_public(v) for v in obj]
    return obj


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer speeds and linearization points")
    ap.add_argument("--skip-linear", action="store_true")
    ap.add_argument("--json", type=Path, default=None, help="write the figures as JSON")
    ap.add_argument("--plots", type=Path, default=REPO / "docs" / "sim-fidelity")
    a = ap.parse_args(argv)
    cranes = {name: crane(name) for name in ("before", "variant", "default")}
    res: dict = {"grid": {}, "traces": {}, "closed_loop": {}}
    speeds = (0.1, 0.8) if a.quick else (0.1, 0.3, 0.55, 0.8)
    for name, p in cranes.items():
        g = grid_figures(p, speeds)
        res["grid"][name] = g
        print(f"grid {name}: {g['failing']} of {g['cases']} cases over the bound; worst std/bound {g['worst_ratio']:.2f} "
              f"at pose {g['worst_pose']}, fractions {g['worst_fraction']}, std {np.round(np.array(g['worst_std']) * 1e3, 2)} "
              f"mm/s; median {g['median_ratio']:.2f} ({g['wall_s']} s)", flush=True)
    res["sweeps"] = sweeps({"before": cranes["before"], "default": cranes["default"]}, a.quick)
    if not a.skip_linear:
        t0 = time.perf_counter()
        lin: dict = {"map": {}, "rho": {}}
        for name in ("before", "default"):
            pts = linear_map(cranes[name], a.quick)
            ok = [d for d in pts if d["residual"] < CONVERGED]
            lin["map"][name] = pts
            worst = min(ok, key=lambda d: d["zeta"])
            print(f"linear {name}: {len(ok)} of {len(pts)} operating points converged; {sum(d['zeta'] < 0 for d in ok)} unstable; "
                  f"least damping ratio {worst['zeta']:.3f} at {worst['omega']:.0f} rad/s, pose {worst['pose']}, "
                  f"fractions {worst['fraction']}", flush=True)
        rhos = [1.0, 1.5, 2.0, 2.5, 3.0, 4.0]
        for label, pose, frac in (("mid, main in 11 % + knuckle out 28 %", [0.0, 1.5, 1.4], ISSUE_CASE),
                                  ("upper, main in 30 % + knuckle in 30 %", [0.0, 1.62, 1.5], np.array([0.0, -0.3, -0.3])),
                                  ("mid, knuckle out 28 % alone", [0.0, 1.5, 1.4], np.array([0.0, 0.0, 0.28]))):
            zs = []
            for rho in rhos:
                _, jac, res_ = operating_point(cranes["before"].replace(cb_pilot_ratio=(3.0, rho, rho)), np.array(pose), frac)
                zs.append(least_damped(jac, 0.001)[0] if res_ < CONVERGED else float("nan"))
            lin["rho"][label] = {"rho": rhos, "zeta": zs}
            print(f"linear vs rho ({label}): " + " ".join(f"{r}:{z:.3f}" for r, z in zip(rhos, zs)), flush=True)
        lin["wall_s"] = round(time.perf_counter() - t0, 1)
        res["linear"] = lin
    for name in ("before", "default"):
        res["traces"][name] = issue_trace(cranes[name])
        res["closed_loop"][name] = cl = closed_loop(cranes[name])
        for label in ("kp0", "table4"):
            c = cl[label]
            print(f"closed loop {name} {label}: RMS(v - v_ref) in constant-velocity phases "
                  f"{np.round(np.array(c['rms_v_err']) * 1e3, 2)} [mrad/s, mm/s, mm/s]; max |e| {np.round(c['max_abs_e'], 4)}",
                  flush=True)
    plots(res, a.plots)
    print(f"plots in {a.plots}")
    if a.json is not None:
        a.json.write_text(json.dumps(_public(res), indent=1, default=float))
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

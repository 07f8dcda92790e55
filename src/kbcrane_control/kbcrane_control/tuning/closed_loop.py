"""A ROS-free closed loop at 1 kHz: path core + controller core + sim core, K copies at once.

For the closed-loop tests, the GA tuner (eq 30 over a population of K gain sets) and the
benchmarks. Per step i (t_i = i * dt):

1. the reference x_ref(t_i), v_ref(t_i) from the planner's plan (eqs 26-28), sampled exactly
   (no transport delay, so no extrapolation is needed);
2. the measurement x(t_i) from the sim's sensor model (``measure().position``);
3. u_raw = eq 29 with each copy's gains, clamped; u = eq 34 (the same functions as
   :meth:`kbcrane_control.controller.Controller.step` in RUN);
4. the sim advances one step with u held (zero-order hold, as the valve driver does).

The run covers the plan plus ``settle`` seconds of holding the last waypoint. Only running
figures are kept per copy (max |e|, RMS, saturation, eq 30 via
:class:`kbcrane_control.objective.ObjectiveAccumulator`), so a 113 s run of 50 copies needs no
(113 000, 50, 3) arrays; ``record_every`` > 0 also keeps decimated traces.

Imports neither rclpy nor messages.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .control_law import as_gain_matrix
from .controller import ControllerConfig, default_config
from .objective import C1, C2, ObjectiveAccumulator

#: |u_raw| at or above this counts as saturated.
SATURATION = 0.999


def _control_step_numpy(
    x_ref: NDArray[np.float64], ff: NDArray[np.float64], x: NDArray[np.float64], k_p: NDArray[np.float64],
    a_p: NDArray[np.float64], b_p: NDArray[np.float64], a_m: NDArray[np.float64], b_m: NDArray[np.float64],
    u_t: NDArray[np.float64], e_out: NDArray[np.float64], u_raw_out: NDArray[np.float64], u_out: NDArray[np.float64],
) -> None:
    """One step of eq 29 + eq 34 for K copies, into the ``*_out`` arrays (K, N).

    ``ff`` is eq 29's feed-forward v_ref * v_FF (N,); eq 34 as a + b * u_raw per region with
    (a_p, b_p) = (u+, 1 - u+), (a_m, b_m) = (u-, 1 + u-), 0 for |u_raw| <= u~.
    """
    np.subtract(x_ref, x, out=e_out)
    np.multiply(e_out, k_p, out=u_raw_out)
    u_raw_out += ff
    np.minimum(np.maximum(u_raw_out, -1.0, out=u_raw_out), 1.0, out=u_raw_out)
    ur = u_raw_out
    u_out[...] = np.where(ur > u_t, a_p + b_p * ur, np.where(ur < -u_t, a_m + b_m * ur, 0.0))


def _control_step_loops(x_ref, ff, x, k_p, a_p, b_p, a_m, b_m, u_t, e_out, u_raw_out, u_out):  # type: ignore[no-untyped-def]
    """:func:`_control_step_numpy` as scalar loops, for numba (same arithmetic, same results)."""
    k, n = x.shape
    for c in range(k):
        for i in range(n):
            e = x_ref[i] - x[c, i]
            e_out[c, i] = e
            u = e * k_p[c, i] + ff[i]
            if u > 1.0:
                u = 1.0
            elif u < -1.0:
                u = -1.0
            u_raw_out[c, i] = u
            if u > u_t[i]:
                u_out[c, i] = a_p[i] + b_p[i] * u
            elif u < -u_t[i]:
                u_out[c, i] = a_m[i] + b_m[i] * u
            else:
                u_out[c, i] = 0.0


try:  # numba is a pinned dependency (the sim core uses it); numpy is the fallback.
    from numba import njit

    _control_step = njit(cache=True)(_control_step_loops)
    JIT = True
except ImportError:  # pragma: no cover - only without numba
    _control_step = _control_step_numpy
    JIT = False


class Measurement(Protocol):
    position: NDArray[np.float64]


class Plant(Protocol):
    """What the closed loop needs of a sim: the kbcrane_sim CraneSim batch API."""

    def reset(self, x0: Any = None) -> Any: ...
    def step(self, u: NDArray[np.float64]) -> Any: ...
    def measure(self) -> Measurement: ...
    @property
    def position(self) -> NDArray[np.float64]: ...


@dataclass
class Trace:
    """Decimated time series (every ``record_every``-th step). Shapes: t (S,), x_ref (S, N),
    the rest (S, K, N). Positions [rad, m]; e = x_ref - true position."""

    t: NDArray[np.float64]
    x_ref: NDArray[np.float64]
    v_ref: NDArray[np.float64]
    x: NDArray[np.float64]
    e: NDArray[np.float64]
    u_raw: NDArray[np.float64]
    u: NDArray[np.float64]


@dataclass
class ClosedLoopResult:
    """Figures of one batch run, per copy and actuator (K, N) unless noted.

    e is x_ref - x with the sim's *true* position (the paper's Fig 15); the eq 30 objective
    uses the error the controller is fed (measured position), as the tuner does.
    """

    names: tuple[str, ...]
    dt: float  #: step [s]
    steps: int
    duration: float  #: simulated time [s] (plan + settle)
    plan_duration: float  #: [s]
    k_p: NDArray[np.float64]  #: gains of each copy (K, N)
    max_abs_e: NDArray[np.float64]  #: [rad, m]
    rms_e: NDArray[np.float64]  #: [rad, m]
    final_abs_e: NDArray[np.float64]  #: |e| at the end of the settle time [rad, m]
    max_abs_u_raw: NDArray[np.float64]
    max_abs_u: NDArray[np.float64]
    rms_du_raw_dt: NDArray[np.float64]  #: RMS of d(u_raw)/dt [1/s] (eq 30's term)
    rms_du_dt: NDArray[np.float64]  #: RMS of d(u)/dt after eq 34 [1/s] (deadband crossings dominate)
    saturated_time: NDArray[np.float64]  #: total time with |u_raw| >= 0.999 [s]
    longest_saturation: NDArray[np.float64]  #: longest unbroken saturation [s]
    objective: NDArray[np.float64]  #: eq 30 per copy (K,)
    wall_time: float  #: [s]
    trace: Trace | None = None

    @property
    def k(self) -> int:
        return int(self.k_p.shape[0])

    @property
    def real_time_factor(self) -> float:
        """Simulated crane-seconds per wall second, all copies together."""
        return self.duration * self.k / self.wall_time if self.wall_time > 0 else math.inf

    def summary(self, copy: int = 0) -> dict[str, Any]:
        """Plain-data figures of one copy, keyed by actuator name."""
        def per(a: NDArray[np.float64]) -> dict[str, float]:
            return {n: float(v) for n, v in zip(self.names, a[copy])}

        return {
            "k_p": per(self.k_p),
            "max_abs_e": per(self.max_abs_e),
            "rms_e": per(self.rms_e),
            "final_abs_e": per(self.final_abs_e),
            "max_abs_u_raw": per(self.max_abs_u_raw),
            "max_abs_u": per(self.max_abs_u),
            "rms_du_raw_dt": per(self.rms_du_raw_dt),
            "rms_du_dt": per(self.rms_du_dt),
            "saturated_time_s": per(self.saturated_time),
            "longest_saturation_s": per(self.longest_saturation),
            "objective_eq30": float(self.objective[copy]),
            "duration_s": self.duration,
            "plan_duration_s": self.plan_duration,
        }


def default_plant(k: int, seed: int = 0, params: Any = None) -> Plant:
    """The kbcrane_sim core with the default crane parameters (K copies)."""
    from kbcrane_sim.plant import CraneSim, SimParams

    if params is None:
        from_params = getattr(SimParams, "from_params", None)
        if from_params is not None:
            from kbcrane_base.params_file import load_node_params

            params = from_params(load_node_params("kbcrane_sim_node"))
        else:
            params = SimParams()
    return CraneSim(params, k=k, seed=seed)


def default_planner_config() -> Any:
    """The path generator's configuration of the default crane file."""
    from kbcrane_base.params_file import load_node_params
    from kbcrane_path.planner import PlannerConfig

    return PlannerConfig.from_params(load_node_params("kbcrane_path_node"))


@dataclass
class _Running:
    """Running figures over blocks."""

    k: int
    n: int
    dt: float
    max_e: NDArray[np.float64] = field(init=False)
    se: NDArray[np.float64] = field(init=False)
    max_ur: NDArray[np.float64] = field(init=False)
    max_u: NDArray[np.float64] = field(init=False)
    sdu: NDArray[np.float64] = field(init=False)
    sat: NDArray[np.float64] = field(init=False)
    run: NDArray[np.float64] = field(init=False)
    longest: NDArray[np.float64] = field(init=False)
    last_u: NDArray[np.float64] | None = None
    samples: int = 0

    def __post_init__(self) -> None:
        z = np.zeros((self.k, self.n))
        self.max_e, self.se, self.max_ur, self.max_u = z.copy(), z.copy(), z.copy(), z.copy()
        self.sdu, self.sat, self.run, self.longest = z.copy(), z.copy(), z.copy(), z.copy()

    def add(self, e: NDArray[np.float64], u_raw: NDArray[np.float64], u: NDArray[np.float64]) -> None:
        """Blocks (B, K, N): e with the true position, u_raw, u."""
        np.maximum(self.max_e, np.abs(e).max(axis=0), out=self.max_e)
        self.se += np.einsum("bkn,bkn->kn", e, e)
        np.maximum(self.max_ur, np.abs(u_raw).max(axis=0), out=self.max_ur)
        np.maximum(self.max_u, np.abs(u).max(axis=0), out=self.max_u)
        du = np.diff(u, axis=0)
        self.sdu += np.einsum("bkn,bkn->kn", du, du)
        if self.last_u is not None:
            d0 = u[0] - self.last_u
            self.sdu += d0 * d0
        self.last_u = u[-1].copy()
        sat = np.abs(u_raw) >= SATURATION
        self.sat += sat.sum(axis=0) * self.dt
        # Longest unbroken saturation, carried across blocks: the run at sample b is the
        # distance to the last unsaturated sample (or, when none in this block, plus the run
        # carried in from the previous block).
        nb = sat.shape[0]
        idx = np.arange(nb).reshape(nb, 1, 1)
        last_off = np.maximum.accumulate(np.where(sat, -1, idx), axis=0)
        # With no unsaturated sample yet in the block, idx - (-1) = b + 1 samples, plus the carry.
        run = np.where(sat, (idx - last_off) * self.dt + np.where(last_off < 0, self.run, 0.0), 0.0)
        np.maximum(self.longest, run.max(axis=0), out=self.longest)
        self.run = run[-1].copy()
        self.samples += e.shape[0]


def run_closed_loop(
    k_p: ArrayLike | None = None,
    *,
    k: int | None = None,
    start: ArrayLike | None = None,
    waypoints: ArrayLike | None = None,
    controller: ControllerConfig | None = None,
    planner: Any = None,
    plant: Plant | None = None,
    plant_factory: Callable[[int], Plant] | None = None,
    sim_params: Any = None,
    seed: int = 0,
    dt: float = 0.001,
    settle: float = 2.0,
    record_every: int = 0,
    block: int = 500,
    deadband_compensation: bool | Sequence[bool] | None = None,
) -> ClosedLoopResult:
    """Run the closed loop over a waypoint list for K copies at once.

    Parameters
    ----------
    k_p : gains (N,) for every copy or (K, N), one set per copy; default the controller's.
    k : number of copies; default from ``k_p`` (1 for (N,) gains).
    start, waypoints : start (N,) and waypoints (M, N) [rad, m]; default the demo path. The
        sim starts at ``start``.
    controller : v_FF, deadbands, u~ (and default gains); default config/hmf2020k4.yaml.
    planner : a kbcrane_path.planner.PlannerConfig; default from the crane file.
    plant : a ready sim with K copies (reset here to ``start``); else ``plant_factory(K)``,
        else the kbcrane_sim core with ``sim_params`` and ``seed``.
    dt : control period [s]; the sim must step with the same period.
    settle : time after the plan ends, holding the last waypoint [s].
    record_every : keep traces of every n-th step (0: none).
    block : steps sampled and evaluated together (memory vs speed).
    deadband_compensation : override the controller's per-actuator eq 34 switch.
    """
    from kbcrane_path.planner import plan_waypoints
    from kbcrane_path.waypoints_file import load_demo_path

    cfg = controller if controller is not None else default_config()
    n = cfg.n
    gains = np.asarray(cfg.k_p if k_p is None else k_p, dtype=float)
    if k is None:
        k = gains.shape[0] if gains.ndim == 2 else 1
    gains = as_gain_matrix(gains, k, n)
    demo = load_demo_path() if start is None or waypoints is None else None
    x_start = np.asarray(demo.start if start is None else start, dtype=float)
    wps = np.asarray(demo.waypoints if waypoints is None else waypoints, dtype=float)
    plan = plan_waypoints(x_start, wps, planner if planner is not None else default_planner_config())

    if plant is None:
        plant = plant_factory(k) if plant_factory is not None else default_plant(k, seed, sim_params)
    _reset(plant, x_start, k)

    vff_out = np.asarray(cfg.v_ff_out)
    vff_in = np.asarray(cfg.v_ff_in)
    up = np.asarray(cfg.deadband_out)
    um = np.asarray(cfg.deadband_in)
    comp = np.asarray(cfg.deadband_compensation if deadband_compensation is None else
                      np.broadcast_to(deadband_compensation, (n,)), dtype=bool)
    # Eq 34 as u_hat = where(u > u~, a_p + b_p u, where(u < -u~, a_m + b_m u, 0)); with the
    # compensation off for an actuator: a = 0, b = 1 and u~ = 0 (u passes through).
    a_p = np.where(comp, up, 0.0)
    b_p = np.where(comp, 1.0 - up, 1.0)
    a_m = np.where(comp, um, 0.0)
    b_m = np.where(comp, 1.0 + um, 1.0)
    u_t = np.where(comp, cfg.u_tilde, 0.0)

    steps = math.ceil((plan.duration + settle) / dt) + 1
    acc = ObjectiveAccumulator((k, n), dt, C1[:n] if len(C1) >= n else np.ones(n), C2[:n] if len(C2) >= n else np.ones(n))
    run = _Running(k, n, dt)
    rec: dict[str, list[NDArray[np.float64]]] = {name: [] for name in ("t", "x_ref", "v_ref", "x", "e", "u_raw", "u")}
    E = np.empty((block, k, n))
    Em = np.empty((block, k, n))
    UR = np.empty((block, k, n))
    U = np.empty((block, k, n))
    X = np.empty((block, k, n))
    x_meas = np.empty((k, n))
    v_meas = np.empty((k, n))
    f_meas = np.empty((k, n))
    measure_into = getattr(plant, "measure_into", None)
    step_law = _control_step
    t0 = time.perf_counter()
    for b0 in range(0, steps, block):
        nb = min(block, steps - b0)
        ts = (b0 + np.arange(nb)) * dt
        pos, vel = plan.sample_many(ts)
        pos = np.ascontiguousarray(pos, dtype=float)
        ff = np.ascontiguousarray(vel * np.where(vel >= 0.0, vff_out, vff_in))  # eq 29's feed-forward (nb, N)
        for j in range(nb):
            if measure_into is not None:
                measure_into(x_meas, v_meas, f_meas)
            else:
                x_meas[...] = plant.measure().position
            X[j] = plant.position
            step_law(pos[j], ff[j], x_meas, gains, a_p, b_p, a_m, b_m, u_t, Em[j], UR[j], U[j])
            plant.step(U[j])
        np.subtract(pos[:nb, None, :], X[:nb], out=E[:nb])
        acc.add(Em[:nb], UR[:nb])
        run.add(E[:nb], UR[:nb], U[:nb])
        if record_every > 0:
            sel = slice((-b0) % record_every, nb, record_every)
            rec["t"].append(ts[sel])
            rec["x_ref"].append(pos[sel])
            rec["v_ref"].append(vel[sel])
            rec["x"].append(X[sel].copy())
            rec["e"].append(E[sel].copy())
            rec["u_raw"].append(UR[sel].copy())
            rec["u"].append(U[sel].copy())
    wall = time.perf_counter() - t0

    terms = acc.terms()
    trace = None
    if record_every > 0:
        trace = Trace(**{name: np.concatenate(parts) for name, parts in rec.items()})
    samples = run.samples
    return ClosedLoopResult(
        names=tuple(cfg.names),
        dt=dt,
        steps=steps,
        duration=(steps - 1) * dt,
        plan_duration=float(plan.duration),
        k_p=gains,
        max_abs_e=run.max_e,
        rms_e=np.sqrt(run.se / samples),
        final_abs_e=np.abs(E[nb - 1]).copy(),
        max_abs_u_raw=run.max_ur,
        max_abs_u=run.max_u,
        rms_du_raw_dt=terms.rms_du,
        rms_du_dt=np.sqrt(run.sdu / max(samples - 1, 1)) / dt,
        saturated_time=run.sat,
        longest_saturation=run.longest,
        objective=terms.total,
        wall_time=wall,
        trace=trace,
    )


def _reset(plant: Plant, x_start: NDArray[np.float64], k: int) -> None:
    """Reset the sim to the start position; accept sims taking (N,) or (K, N)."""
    try:
        plant.reset(x0=x_start)
    except (ValueError, TypeError):
        plant.reset(x0=np.broadcast_to(x_start, (k, x_start.shape[0])).copy())

"""A ROS-free closed loop at 1 kHz: path core + controller core + sim core, K copies at once.

For the closed-loop tests, the benchmarks, and as the reference the tuner's compiled loop
(:mod:`kbcrane_control.tuning.tuner`) is checked against. Per step i (t_i = i * dt):

1. the reference x_ref(t_i), v_ref(t_i) from the planner's plan (eqs 26-28), sampled exactly
   (no transport delay, so no extrapolation is needed);
2. the measurement x(t_i) from the plant's sensor model (``measure().position``);
3. u_raw = eq 29 with each copy's gains, clamped; u = eq 34: the compiled step
   :func:`kbcrane_control.control_step.control_step`, the same arithmetic as
   :meth:`kbcrane_control.controller.Controller.step` in RUN;
4. the plant advances one step with u held (zero-order hold, as the valve driver does).

With the sway feedback on (``sway_feedback_gain`` > 0, issue 18) and a plant with ``sway()``,
the rope's tangential angle is taken every :data:`SWAY_EVERY` steps (payload_state's 100 Hz)
and held; the slew's feed-forward velocity gets
:func:`kbcrane_control.sway_feedback.sway_feedback_step` of it (bounded, stopped for good above
``sway_feedback_max_angle``), as the controller node adds it.

The run covers the plan plus ``settle`` seconds of holding the last waypoint. Only running
figures are kept per copy (max |e|, RMS, saturation, eq 30 via
:class:`kbcrane_control.tuning.objective.ObjectiveAccumulator`), so a 113 s run of 50 copies
needs no (113 000, 50, 3) arrays; ``record_every`` > 0 also keeps decimated traces.

The plant is any object with the :class:`Plant` methods (the kbcrane_sim core by default).
Imports neither rclpy nor messages.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kbcrane_path.planner import Plan, PlannerConfig

from ..control_law import as_gain_matrix
from ..control_step import beyond, control_step, control_step_beyond, eq34_of, feed_forward, feed_forward_lead
from ..controller import ControllerConfig, default_config
from ..sway_feedback import SLEW, sway_feedback_step
from .objective import C1, C2, ObjectiveAccumulator

if TYPE_CHECKING:
    from kbcrane_sim.sim_params import SimParams

#: |u_raw| at or above this counts as saturated.
SATURATION = 0.999

#: Steps between two rope angle samples of the sway feedback (100 Hz at 1 kHz: payload_state's rate).
SWAY_EVERY = 10


class Measurement(Protocol):
    """What the loop reads of a plant's sensors."""

    @property
    def position(self) -> NDArray[np.float64]:
        """Measured positions (K, N) [rad, m]."""
        ...


class Plant(Protocol):
    """What the closed loop needs of a plant with K copies (kbcrane_sim's CraneSim has it).

    A plant may also offer ``measure_into(position, velocity, effort)`` (caller-owned (K, N)
    arrays, no allocation per step); the loop then uses it instead of :meth:`measure`.
    """

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Every copy at rest at ``x0`` ((N,) or (K, N)) [rad, m]."""
        ...

    def step(self, u: NDArray[np.float64]) -> None:
        """Advance one control period with valve inputs ``u`` (K, N) held."""
        ...

    def measure(self) -> Measurement:
        """The sensors' view of the newest step."""
        ...

    @property
    def position(self) -> NDArray[np.float64]:
        """True positions (K, N) [rad, m]."""
        ...


#: Makes a plant with K copies.
PlantFactory = Callable[[int], Plant]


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


def default_plant(k: int, seed: int = 0, params: SimParams | None = None) -> Plant:
    """The kbcrane_sim core with K copies; ``params`` default: the crane file's sim section."""
    from kbcrane_sim.plant import CraneSim, SimParams

    if params is None:
        from kbcrane_base.params_file import load_node_params

        params = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    return CraneSim(params, k=k, seed=seed)


def default_planner_config() -> PlannerConfig:
    """The path generator's configuration of the default crane file."""
    from kbcrane_base.params_file import load_node_params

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
    planner: PlannerConfig | None = None,
    plant: Plant | None = None,
    plant_factory: PlantFactory | None = None,
    sim_params: SimParams | None = None,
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
    k_p : gains (N,) for every copy or (K, N), one set per copy [1/rad, 1/m]; default the
        controller's.
    k : number of copies; default from ``k_p`` (1 for (N,) gains).
    start, waypoints : start (N,) and waypoints (M, N) [rad, m]; default the demo path
        (``kbcrane_path.waypoints_file.load_demo_path``). The plant starts at ``start``.
    controller : v_FF, deadbands, u~ (and default gains); default the crane file's.
    planner : the path generator's configuration; default the crane file's.
    plant : a ready plant with K copies (reset here to ``start``); else ``plant_factory(K)``,
        else the kbcrane_sim core with ``sim_params`` and ``seed`` (:func:`default_plant`).
    dt : control period [s]; the plant must step with the same period.
    settle : time after the plan ends, holding the last waypoint [s].
    record_every : keep traces of every n-th step (0: none).
    block : steps sampled and evaluated together (memory vs speed).
    deadband_compensation : override the controller's per-actuator eq 34 switch.
    """
    cfg = controller if controller is not None else default_config()
    n = cfg.n
    gains = np.asarray(cfg.k_p if k_p is None else k_p, dtype=float)
    if k is None:
        k = gains.shape[0] if gains.ndim == 2 else 1
    gains = as_gain_matrix(gains, k, n)
    x_start, plan = _plan(start, waypoints, planner)
    if plant is None:
        plant = plant_factory(k) if plant_factory is not None else default_plant(k, seed, sim_params)
    _reset(plant, x_start, k)
    coeffs = eq34_of(cfg, deadband_compensation)
    # The options beyond the paper (issue 17) run in their own step; without them the paper's.
    opts = beyond(cfg, dt, deadband_compensation) if cfg.beyond_paper else None
    adapted = np.zeros((k, n, 2))  # the adapted deadband offsets (control_step_beyond's d)
    filtered = np.full((k, n), np.nan)  # the error filter's state (control_step_beyond's ef)
    last_u = np.zeros((k, n))  # the last valve commands (control_step_beyond's up)
    holds = np.zeros((k, n))  # the valve holds in the direction of motion (control_step_beyond's hs)

    steps = math.ceil((plan.duration + settle) / dt) + 1
    acc = ObjectiveAccumulator((k, n), dt, C1[:n] if len(C1) >= n else np.ones(n), C2[:n] if len(C2) >= n else np.ones(n))
    run = _Running(k, n, dt)
    rec = _Recorder(record_every)
    E = np.empty((block, k, n))  # e with the true position (Fig 15)
    Em = np.empty((block, k, n))  # e with the measured position (what eq 29 and eq 30 see)
    UR = np.empty((block, k, n))
    U = np.empty((block, k, n))
    X = np.empty((block, k, n))
    x_meas = np.empty((k, n))
    v_meas = np.empty((k, n))
    f_meas = np.empty((k, n))
    measure_into = getattr(plant, "measure_into", None)
    sway_of = getattr(plant, "sway", None) if cfg.sway_feedback else None
    slew = list(cfg.names).index(SLEW) if sway_of is not None else 0
    dv = np.zeros((k, n))  # the sway feedback's velocity addition, held between rope samples
    stopped = np.zeros(k, dtype=bool)  # the feedback stopped by a rope angle above its maximum
    t0 = time.perf_counter()
    nb = 0
    for b0 in range(0, steps, block):
        nb = min(block, steps - b0)
        ts = (b0 + np.arange(nb)) * dt
        pos, vel = plan.sample_many(ts)
        pos = np.ascontiguousarray(pos, dtype=float)
        acc_ref = plan_acceleration(plan, ts, dt) if opts is not None else None
        if opts is None:
            ff = feed_forward(vel, cfg)  # (nb, N)
        else:
            ff = feed_forward_lead(vel, acc_ref, cfg)
        for j in range(nb):
            if measure_into is not None:
                measure_into(x_meas, v_meas, f_meas)
            else:
                x_meas[...] = plant.measure().position
            X[j] = plant.position
            ff_j = ff[j]
            if sway_of is not None:
                if (b0 + j) % SWAY_EVERY == 0:
                    tangential = np.asarray(sway_of()[0])[:, 1]
                    for c in range(k):
                        dv[c, slew], stopped[c] = sway_feedback_step(
                            float(tangential[c]), cfg.sway_feedback_gain, cfg.sway_feedback_limit,
                            cfg.sway_feedback_max_angle, bool(stopped[c]))
                # eq 29's feed-forward of (v_ref + dv): its v_FF follows the sum's direction,
                # as in Controller.step
                v_sum = vel[j] + dv
                ffs = feed_forward(v_sum, cfg) if acc_ref is None else feed_forward_lead(v_sum, acc_ref[j], cfg)
                # one copy at a time: the compiled steps take one feed-forward row for all copies
                for c in range(k):
                    rows = slice(c, c + 1)
                    if opts is None:
                        control_step(pos[j], ffs[c], x_meas[rows], gains[rows], coeffs, Em[j, rows], UR[j, rows],
                                     U[j, rows])
                    else:
                        control_step_beyond(pos[j], vel[j], ffs[c], x_meas[rows], gains[rows], coeffs, opts, adapted[rows],
                                            filtered[rows], last_u[rows], holds[rows], Em[j, rows], UR[j, rows], U[j, rows])
                plant.step(U[j])
                continue
            if opts is None:
                control_step(pos[j], ff_j, x_meas, gains, coeffs, Em[j], UR[j], U[j])
            else:
                control_step_beyond(pos[j], vel[j], ff_j, x_meas, gains, coeffs, opts, adapted, filtered, last_u, holds, Em[j],
                                    UR[j], U[j])
            plant.step(U[j])
        np.subtract(pos[:nb, None, :], X[:nb], out=E[:nb])
        acc.add(Em[:nb], UR[:nb])
        run.add(E[:nb], UR[:nb], U[:nb])
        rec.add(b0, ts, pos, vel, X[:nb], E[:nb], UR[:nb], U[:nb])
    wall = time.perf_counter() - t0

    terms = acc.terms()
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
        trace=rec.trace(),
    )


def plan_acceleration(plan: Plan, ts: NDArray[np.float64], dt: float | None = None) -> NDArray[np.float64]:
    """a_ref at the times ``ts`` (S,) [rad/s^2, m/s^2], (S, N): the backward difference of
    v_ref over :data:`~kbcrane_control.controller.ACCEL_BASELINE`, as the controller node forms
    it from its setpoints (``dt`` is unused, kept for callers)."""
    from ..controller import ACCEL_BASELINE

    _, v0 = plan.sample_many(np.maximum(ts - ACCEL_BASELINE, 0.0))
    _, v1 = plan.sample_many(ts)
    return (v1 - v0) / ACCEL_BASELINE


def _plan(start: ArrayLike | None, waypoints: ArrayLike | None,
          planner: PlannerConfig | None) -> tuple[NDArray[np.float64], Plan]:
    """The start and the plan over the waypoints (the demo path for what is not given)."""
    from kbcrane_path.planner import plan_waypoints
    from kbcrane_path.waypoints_file import load_demo_path

    demo = load_demo_path() if start is None or waypoints is None else None
    x_start = np.asarray(demo.start if demo is not None and start is None else start, dtype=float)
    wps = np.asarray(demo.waypoints if demo is not None and waypoints is None else waypoints, dtype=float)
    return x_start, plan_waypoints(x_start, wps, planner if planner is not None else default_planner_config())


class _Recorder:
    """Decimated traces (every ``every``-th step; 0: none), kept block by block."""

    FIELDS = ("t", "x_ref", "v_ref", "x", "e", "u_raw", "u")

    def __init__(self, every: int) -> None:
        self.every = every
        self.parts: dict[str, list[NDArray[np.float64]]] = {name: [] for name in self.FIELDS}

    def add(self, b0: int, *blocks: NDArray[np.float64]) -> None:
        """One block starting at step ``b0``: arrays in :attr:`FIELDS` order, (B, ...) each."""
        if self.every <= 0:
            return
        sel = slice((-b0) % self.every, blocks[0].shape[0], self.every)
        for name, arr in zip(self.FIELDS, blocks):
            self.parts[name].append(arr[sel].copy())

    def trace(self) -> Trace | None:
        if self.every <= 0:
            return None
        return Trace(**{name: np.concatenate(parts) for name, parts in self.parts.items()})


def _reset(plant: Plant, x_start: NDArray[np.float64], k: int) -> None:
    """Reset the plant to the start position; accept plants taking (N,) or (K, N)."""
    try:
        plant.reset(x0=x_start)
    except (ValueError, TypeError):
        plant.reset(x0=np.broadcast_to(x_start, (k, x_start.shape[0])).copy())

"""Gain tuning by the paper's GA (Section 5.1): the closed loop for a whole population at once.

The objective of an individual (a gain set k_p = [k_p,1, k_p,2, k_p,3], eq 29) is eq 30 over
the closed loop of :mod:`kbcrane_control.tuning.closed_loop` -- path core + controller core
(eq 29, eq 34) + sim core at 1 kHz over a waypoint list (default the demo path of
``demo_path.yaml`` of kbcrane_bringup) plus a settle time -- with the same per-step semantics:

1. x_ref(t_i), v_ref(t_i) from the planner, sampled exactly (precomputed once per problem:
   the reference does not depend on the gains);
2. the measurement from the sim's sensor model (quantized, noisy, delayed);
3. u_raw = eq 29 with the copy's gains, clamped to [-1, 1]; u = eq 34
   (:func:`kbcrane_control.control_step.control_step`, as the closed loop);
4. the sim advances one step with u held.

eq 30 takes e = x_ref - (measured position) and u_raw (see
:mod:`kbcrane_control.tuning.objective`).

Why one compiled function: a generation is millions of crane-steps, and a Python loop per
1 ms step (``run_closed_loop``) is dominated by interpreter overhead, not physics. So the whole
loop -- controller, objective sums and the sim's step through its batch API
(:mod:`kbcrane_sim.batch`) -- is one numba-compiled function that releases the GIL, and the
population is split into one slice per CPU, each in its own thread. Costs per crane-step are
in ``bench/results.md`` (``bench/bench_tune.py``). The results equal ``run_closed_loop``'s to
rounding (``test_tuning.py``).

Common random numbers: every copy of a batch gets the *same* sensor-noise stream (the stream
of copy 0 of the sim's seed), so an individual's objective does not depend on where it sits
in the batch and the tuned and Table 4 gains are compared on identical noise.

Imports neither rclpy nor messages.
"""

from __future__ import annotations

import itertools
import math
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kbcrane_base.jit import HAVE_NUMBA, jit
from kbcrane_sim import batch
from kbcrane_sim.batch import BatchState
from kbcrane_sim.plant import CraneSim, SimParams

from ..control_law import TABLE4_K_P
from ..control_step import Beyond, Eq34, beyond, control_step_beyond, eq34_of, feed_forward_lead
from ..controller import NODE_NAME, ControllerConfig
from .ga import GaConfig, GaResult, initial_population, run_ga
from .objective import C1, C2, ObjectiveTerms
from .options import Genome, OptionValues, make_genome, option_bounds
from .report import Trace

#: Time after the plan ends, holding the last waypoint [s] (as closed_loop).
DEFAULT_SETTLE = 2.0


# -- the problem: crane, path, reference -----------------------------------------------------
@dataclass(frozen=True)
class TuningProblem:
    """Everything fixed while the GA runs: crane, controller constants, path, reference."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    controller: ControllerConfig  #: v_FF, deadbands, u~ (its k_p is the file's default)
    sim_params: SimParams
    start: NDArray[np.float64]  #: (N,) [rad, m]
    waypoints: NDArray[np.float64]  #: (M, N) [rad, m]
    plan_duration: float  #: [s]
    settle: float  #: [s]
    dt: float  #: control and sim step [s]
    x_ref: NDArray[np.float64]  #: (T, N) position reference at every step [rad, m]
    v_ref: NDArray[np.float64]  #: (T, N) velocity reference [rad/s, m/s]
    ff: NDArray[np.float64]  #: (T, N) eq 29 feed-forward term v_ref * v_FF(direction)
    seed: int = 0  #: sensor-noise seed of the sim
    path_label: str = "demo path"
    params_file: str | None = None
    #: override files read after ``params_file`` (``--override``; e.g. beyond_paper.yaml)
    overrides: tuple[str, ...] = ()
    #: (T, N) a_ref of the acceleration feed-forward [rad/s^2, m/s^2], for a per-copy ``ff_lead``
    #: (the option genes, :mod:`kbcrane_control.tuning.options`); ``ff`` already holds the file's.
    a_ref: NDArray[np.float64] | None = None

    @property
    def steps(self) -> int:
        """Closed-loop steps per individual."""
        return int(self.x_ref.shape[0])

    @property
    def duration(self) -> float:
        """Simulated time per individual [s]."""
        return (self.steps - 1) * self.dt

    @property
    def n(self) -> int:
        return len(self.names)


def make_problem(
    params_file: str | Path | None = None,
    waypoints: ArrayLike | None = None,
    start: ArrayLike | None = None,
    segments: int | None = None,
    settle: float = DEFAULT_SETTLE,
    path_label: str | None = None,
    speed_scale: float = 1.0,
    overrides: Sequence[str | Path] = (),
) -> TuningProblem:
    """Build the problem from a crane parameters file (default: the installed kbcrane_bringup config/hmf2020k4.yaml).

    :param waypoints: (M, N) [rad, m]; default the demo path (and its start).
    :param start: (N,); default the demo start for the demo path, else the sim's initial
        position (the middle of each range by default).
    :param segments: use only the first ``segments`` waypoints (a shortened path, quick runs).
    :param speed_scale: the planner's speed scale in (0, 1].
    :param overrides: parameters files read after ``params_file`` (later values win), e.g.
        ``beyond_paper.yaml``: the GA then tunes k_p with the options beyond the paper on.
    """
    from kbcrane_base.params_file import load_with_overrides
    from kbcrane_path.planner import PlannerConfig, plan_waypoints
    from kbcrane_path.waypoints_file import load_demo_path

    pf = None if params_file is None else str(params_file)
    ov = tuple(str(o) for o in overrides)
    controller = ControllerConfig.from_params(load_with_overrides(NODE_NAME, pf, ov))
    sim_params = SimParams.from_params(load_with_overrides("kbcrane_sim_node", pf, ov))
    planner = PlannerConfig.from_params(load_with_overrides("kbcrane_path_node", pf, ov))
    demo = waypoints is None
    demo_path = load_demo_path() if demo else None
    wps = np.asarray(demo_path.waypoints, dtype=float) if demo_path else np.atleast_2d(np.asarray(waypoints, dtype=float))
    if start is not None:
        x0 = np.asarray(start, dtype=float)
    else:
        x0 = np.asarray(demo_path.start, dtype=float) if demo_path else np.asarray(sim_params.initial_position, dtype=float)
    label = path_label or ("demo path" if demo else f"{len(wps)}-waypoint path")
    if segments is not None:
        if segments < 1:
            raise ValueError(f"segments must be >= 1, got {segments}")
        if segments < len(wps):
            label += f", first {segments} of {len(wps)} segments"
        wps = wps[:segments]
    plan = plan_waypoints(x0, wps, planner, speed_scale=speed_scale)
    dt = float(sim_params.dt)
    steps = math.ceil((plan.duration + settle) / dt) + 1
    ts = np.arange(steps) * dt
    pos, vel = plan.sample_many(ts)
    # a_ref for the acceleration feed-forward (off in the paper's method), as the closed loop
    # and the controller node form it.
    from .closed_loop import plan_acceleration

    acc = plan_acceleration(plan, ts)
    ff = feed_forward_lead(vel, acc, controller)
    limits = planner.limits
    return TuningProblem(
        names=tuple(controller.names), units=tuple(limits.units), controller=controller,
        sim_params=sim_params, start=x0, waypoints=wps, plan_duration=float(plan.duration),
        settle=float(settle), dt=dt, x_ref=np.ascontiguousarray(pos), v_ref=np.ascontiguousarray(vel),
        ff=np.ascontiguousarray(ff), seed=int(getattr(sim_params, "seed", 0)), path_label=label,
        params_file=pf, overrides=ov, a_ref=np.ascontiguousarray(acc),
    )


# -- the batch closed loop ---------------------------------------------------------------------
@dataclass
class PopulationResult:
    """Eq 30 and running figures of a batch, per copy (K,) or per copy and actuator (K, N)."""

    k_p: NDArray[np.float64]  #: (K, N)
    terms: ObjectiveTerms  #: rms_e (measured error), rms_du (of u_raw), (K, N)
    max_abs_e: NDArray[np.float64]  #: max |x_ref - true x| (K, N) [rad, m]
    max_abs_u_raw: NDArray[np.float64]  #: (K, N)
    wall_time: float  #: [s]
    t: NDArray[np.float64] | None = None  #: recorded times (S,) when ``stride`` > 0
    x: NDArray[np.float64] | None = None  #: recorded true positions (S, K, N)
    u_raw: NDArray[np.float64] | None = None  #: recorded u_raw (S, K, N)
    backend: str = "numba" if HAVE_NUMBA else "python"

    @property
    def objective(self) -> NDArray[np.float64]:
        """f of eq 30 per copy (K,)."""
        return self.terms.total


def _accumulate_impl(t: int, stride: int, x_ref_t: np.ndarray, x_true: np.ndarray, em: np.ndarray, ur: np.ndarray,
                     last: np.ndarray, se: np.ndarray, sdu: np.ndarray, max_e: np.ndarray, max_u: np.ndarray,
                     rec_x: np.ndarray, rec_u: np.ndarray) -> None:
    """One step's share of eq 30's sums (e^2, (du/dt)^2 as squared differences) and of the
    max |e| / max |u| per copy and actuator; every ``stride``-th step recorded (0: none)."""
    n_k, n = em.shape
    rec = stride > 0 and t % stride == 0
    for k in range(n_k):
        for i in range(n):
            se[k, i] += em[k, i] * em[k, i]
            if t > 0:
                d = ur[k, i] - last[k, i]
                sdu[k, i] += d * d
            last[k, i] = ur[k, i]
            max_u[k, i] = max(max_u[k, i], abs(ur[k, i]))
            max_e[k, i] = max(max_e[k, i], abs(x_ref_t[i] - x_true[k, i]))
            if rec:
                rec_x[t // stride, k, i] = x_true[k, i]
                rec_u[t // stride, k, i] = ur[k, i]


_accumulate = jit(_accumulate_impl, inline=True)  # a helper of the two kernels: inlined, as the sim kernel's are


def _kernel_impl(
    x_ref: np.ndarray, v_ref: np.ndarray, ff: np.ndarray, gains: np.ndarray, c: Eq34, o: Beyond, sim: BatchState,
    se: np.ndarray, sdu: np.ndarray, max_e: np.ndarray, max_u: np.ndarray,
    stride: int, rec_x: np.ndarray, rec_u: np.ndarray,
) -> int:
    """The closed loop over every step for the copies of ``sim`` (compiled in :data:`_kernel`).

    Accumulates into (K, N): ``se`` sum of e^2 with the measured position and ``sdu`` sum of
    (du_raw)^2 (eq 30's terms), ``max_e`` max |x_ref - true x|, ``max_u`` max |u_raw|.
    :returns: the sim's sensor-ring head after the last step.
    """
    n_t = x_ref.shape[0]
    n_k, n = gains.shape
    em = np.empty((n_k, n))
    ur = np.empty((n_k, n))
    u = np.zeros((n_k, n))
    last = np.zeros((n_k, n))
    adapted = np.zeros((n_k, n, 2))  # the adapted deadband offsets (options beyond the paper)
    filtered = np.full((n_k, n), np.nan)  # the error filter's state
    last_u = np.zeros((n_k, n))  # the last valve commands (the options at planned rest, the rate limit)
    holds = np.zeros((n_k, n))  # the valve holds in the direction of motion
    head = sim.head
    for t in range(n_t):
        x_true = batch.true_positions(sim)
        # With every option off (the paper's method) this is control_step bit for bit.
        control_step_beyond(x_ref[t], v_ref[t], ff[t], batch.measured_positions(sim), gains, c, o, adapted, filtered,
                            last_u, holds, em, ur, u)
        _accumulate(t, stride, x_ref[t], x_true, em, ur, last, se, sdu, max_e, max_u, rec_x, rec_u)
        head = batch.advance(u, sim, head)
    return head


#: Compiled (numba, cached, GIL released) when numba is installed; else plain Python, far
#: slower but the same results (KBCRANE_SIM_NO_JIT=1, for debugging; figures:
#: docs/measurements.md, 'numba and the sim kernel').
_kernel = jit(_kernel_impl)


def _kernel_options_impl(
    x_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray, v_ff_out: np.ndarray, v_ff_in: np.ndarray,
    gains: np.ndarray, band: np.ndarray, adapt: np.ndarray, lead: np.ndarray, c: Eq34, o: Beyond,
    sim: BatchState, se: np.ndarray, sdu: np.ndarray, max_e: np.ndarray, max_u: np.ndarray,
    stride: int, rec_x: np.ndarray, rec_u: np.ndarray,
) -> int:
    """:func:`_kernel_impl` with the options' gains per copy (K, N): the smooth band w, the
    adaptation rate gamma and the feed-forward lead tau (the option genes). The feed-forward is
    formed here per copy, v_FF (v_ref + tau a_ref) as :func:`feed_forward_lead` forms it for one
    configuration; each copy then runs :func:`control_step_beyond` with its own options.
    """
    n_t = x_ref.shape[0]
    n_k, n = gains.shape
    em = np.empty((n_k, n))
    ur = np.empty((n_k, n))
    u = np.zeros((n_k, n))
    last = np.zeros((n_k, n))
    adapted = np.zeros((n_k, n, 2))
    filtered = np.full((n_k, n), np.nan)
    last_u = np.zeros((n_k, n))
    holds = np.zeros((n_k, n))
    ff = np.empty(n)
    head = sim.head
    for t in range(n_t):
        x_true = batch.true_positions(sim)
        x_meas = batch.measured_positions(sim)
        for k in range(n_k):
            for i in range(n):
                v = v_ref[t, i] + lead[k, i] * a_ref[t, i]
                ff[i] = v * (v_ff_out[i] if v >= 0.0 else v_ff_in[i])
            ok = Beyond(band[k], adapt[k], o.adapt_max, o.dt, o.error_alpha, o.rebound_in, o.rebound_out, o.rest_window,
                        o.motion_hold, o.rate_step, o.retreat)
            control_step_beyond(x_ref[t], v_ref[t], ff, x_meas[k:k + 1], gains[k:k + 1], c, ok, adapted[k:k + 1],
                                filtered[k:k + 1], last_u[k:k + 1], holds[k:k + 1], em[k:k + 1], ur[k:k + 1], u[k:k + 1])
        _accumulate(t, stride, x_ref[t], x_true, em, ur, last, se, sdu, max_e, max_u, rec_x, rec_u)
        head = batch.advance(u, sim, head)
    return head


_kernel_options = jit(_kernel_options_impl)


def default_threads(k: int) -> int:
    """One thread per CPU this process may use, at most one per copy."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, k))


def evaluate_population(
    problem: TuningProblem,
    k_p: ArrayLike,
    threads: int | None = None,
    stride: int = 0,
    options: OptionValues | None = None,
) -> PopulationResult:
    """Run the closed loop for every gain set of ``k_p`` (K, N) at once; eq 30 per copy.

    :param threads: slices of the batch run in parallel (default one per CPU).
    :param stride: record the true position and u_raw every ``stride`` steps (0: none).
    :param options: per-copy values (K, N) of the options' gains (the option genes) instead of
        the controller's; None: the controller's for every copy (the paper's tuning).
    """
    gains = np.ascontiguousarray(np.atleast_2d(np.asarray(k_p, dtype=float)))
    k, n = gains.shape
    if n != problem.n:
        raise ValueError(f"gains have {n} values per copy, the crane has {problem.n} actuators")
    t0 = time.perf_counter()
    sim = CraneSim(problem.sim_params, k=k, seed=problem.seed)
    sim.reset(x0=problem.start)
    # The kernel runs on the sim's own arrays through its batch API (kbcrane_sim.batch);
    # test_batch_loop_equals_the_numpy_closed_loop checks the result against run_closed_loop,
    # which drives the sim through its step API.
    sim.common_noise()  # common random numbers (module docstring)
    state = batch.batch_state(sim)
    coeffs = eq34_of(problem.controller)
    opts = beyond(problem.controller, problem.dt)
    se = np.zeros((k, n))
    sdu = np.zeros((k, n))
    max_e = np.zeros((k, n))
    max_u = np.zeros((k, n))
    n_rec = (problem.steps + stride - 1) // stride if stride > 0 else 0
    rec_x = np.zeros((n_rec, k, n))
    rec_u = np.zeros((n_rec, k, n))
    n_threads = default_threads(k) if threads is None else max(1, min(int(threads), k))
    edges = np.linspace(0, k, n_threads + 1).round().astype(int)

    # Each slice records into its own arrays (rec[:, lo:hi] would not be contiguous).
    parts: list[tuple[slice, np.ndarray, np.ndarray]] = []

    if options is not None:
        if problem.a_ref is None:
            raise ValueError("the option genes need the problem's a_ref (make_problem)")
        per_copy = [np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=float), (k, n)))
                    for a in (options.band, options.adapt, options.lead)]
        # As beyond(): the deadband options are off where eq 34 is off.
        comp = np.asarray(problem.controller.deadband_compensation, dtype=bool)
        per_copy[0] = np.ascontiguousarray(np.where(comp, per_copy[0], 0.0))
        per_copy[1] = np.ascontiguousarray(np.where(comp, per_copy[1], 0.0))
        v_ff_out = np.asarray(problem.controller.v_ff_out, dtype=float)
        v_ff_in = np.asarray(problem.controller.v_ff_in, dtype=float)

    def run_part(lo: int, hi: int) -> None:
        s = slice(lo, hi)
        rx = np.zeros((n_rec, hi - lo, n))
        ru = np.zeros((n_rec, hi - lo, n))
        if options is None:
            _kernel(
                problem.x_ref, problem.v_ref, problem.ff, gains[s], coeffs, opts, state.part(lo, hi),
                se[s], sdu[s], max_e[s], max_u[s], stride, rx, ru,
            )
        else:
            _kernel_options(
                problem.x_ref, problem.v_ref, problem.a_ref, v_ff_out, v_ff_in, gains[s],
                *(np.ascontiguousarray(a[s]) for a in per_copy), coeffs, opts, state.part(lo, hi),
                se[s], sdu[s], max_e[s], max_u[s], stride, rx, ru,
            )
        parts.append((s, rx, ru))

    slices = [(int(lo), int(hi)) for lo, hi in itertools.pairwise(edges) if hi > lo]
    if len(slices) == 1:
        run_part(*slices[0])
    else:
        with ThreadPoolExecutor(max_workers=len(slices)) as pool:
            for fut in [pool.submit(run_part, lo, hi) for lo, hi in slices]:
                fut.result()
    for s, rx, ru in parts:
        rec_x[:, s] = rx
        rec_u[:, s] = ru
    wall = time.perf_counter() - t0
    steps = problem.steps
    terms = ObjectiveTerms(
        rms_e=np.sqrt(se / steps), rms_du=np.sqrt(sdu / (steps - 1)) / problem.dt,
        c1=np.asarray(C1[:n]), c2=np.asarray(C2[:n]),
    )
    t_rec = np.arange(n_rec, dtype=np.float64) * (stride * problem.dt) if stride > 0 else None
    return PopulationResult(
        k_p=gains, terms=terms, max_abs_e=max_e, max_abs_u_raw=max_u, wall_time=wall,
        t=t_rec, x=rec_x if stride > 0 else None, u_raw=rec_u if stride > 0 else None,
    )


# -- the GA over the closed loop -----------------------------------------------------------------
#: The paper's simulated tracking-error limits (Section 5.2, Fig 15): 0.04 rad slew, 0.01 m
#: cylinders. Used for the default lower bounds.
ERROR_LIMIT = {"rad": 0.04, "m": 0.01}


def default_bounds(problem: TuningProblem) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Default search bounds per gain, from the crane file [1/rad, 1/m].

    - lower = u~ / goal_tolerance: at standstill the valve stays closed while |u_raw| < u~
      (eq 34), i.e. while |e| < u~ / k_p. A smaller gain would let the crane stop, valve closed,
      outside the path generator's goal tolerance (kbcrane_path_node ``goal_tolerance``), so a
      goal could never be DONE. Eq 30 alone rewards low gains on a noisy sensor (its du/dt term
      is mostly noise times k_p), so with lower bounds from the paper's error limits instead the
      GA goes to them (u~ / 0.04 rad, u~ / 0.01 m: a standstill band of 40 mrad / 10 mm;
      docs/tuning.md, 'What eq 30 finds on this simulation'). Where a goal tolerance is 0
      (check off) the paper's error limits (0.04 rad, 0.01 m) stand in.
      HMF 2020K4 with goal_tolerance [0.01 rad, 3 mm, 3 mm]: 1 1/rad, 3.33 1/m, 3.33 1/m.
    - upper = omega_n / max(v_max_out, v_max_in) (Tables 1, 2): the P loop's crossover
      k_p v_max then stays below the lowest natural frequency the path generator assumes; above
      it a gain sweep saturates the valves (docs/tuning.md).
      HMF 2020K4: 10 1/rad, 87 1/m, 106 1/m.

    Table 4 (4.68, 4.72, 19.71) lies inside.
    """
    from kbcrane_base.limits import ActuatorLimits
    from kbcrane_base.params_file import load_with_overrides

    limits = ActuatorLimits.from_params(load_with_overrides(NODE_NAME, problem.params_file, problem.overrides))
    goal_tolerance = load_with_overrides("kbcrane_path_node", problem.params_file, problem.overrides).get("goal_tolerance")
    tolerances = [float(g) for g in goal_tolerance] if goal_tolerance else [0.0] * limits.n
    u_t = problem.controller.u_tilde
    lower = tuple(
        round(u_t / (tol if tol > 0 else ERROR_LIMIT.get(unit, 0.01)), 6)
        for tol, unit in zip(tolerances, limits.units)
    )
    upper = tuple(round(w / max(vo, vi), 3) for w, vo, vi in zip(limits.omega_n, limits.v_max_out, limits.v_max_in))
    return lower, upper


def default_genome(
    problem: TuningProblem, options: bool | None = None,
    k_p_bounds: tuple[Sequence[float], Sequence[float]] | None = None,
) -> Genome:
    """The genome of ``problem``: k_p (bounds ``k_p_bounds``, default :func:`default_bounds`)
    and, with ``options``, the options' gains with :func:`~kbcrane_control.tuning.options.option_bounds`.

    :param options: None: the option genes when the controller has an option on (e.g. the
        ``beyond_paper.yaml`` override), none for the paper's method.
    """
    from kbcrane_base.limits import ActuatorLimits
    from kbcrane_base.params_file import load_with_overrides

    lower, upper = default_bounds(problem) if k_p_bounds is None else k_p_bounds
    cfg = problem.controller
    on = cfg.beyond_paper if options is None else bool(options)
    bounds = None
    if on:
        limits = ActuatorLimits.from_params(load_with_overrides(NODE_NAME, problem.params_file, problem.overrides))
        goal = load_with_overrides("kbcrane_path_node", problem.params_file, problem.overrides).get("goal_tolerance")
        tol = [float(g) for g in goal] if goal else [0.0] * problem.n
        bounds = option_bounds(cfg, limits.omega_n, tol, problem.units)
    return make_genome(cfg, problem.units, lower, upper, options=on, bounds=bounds)


# -- an optional tracking constraint (beyond the paper) -------------------------------------------
#: Fitness of a gain set beyond a ``max_error`` limit, plus its violation. Eq 30 never gets near
#: it: u_raw is clamped to [-1, 1], so |du| <= 2 per 1 ms step and RMS(du/dt) <= 2000 1/s per
#: actuator; RMS(e) is at most the position range (a few rad or m); C1 = C2 = 1. So every gain
#: set within the limits ranks before every one beyond them, and among those the smaller
#: violation ranks first (Deb's feasibility rule, as one sortable number).
INFEASIBLE = 1.0e5


def error_violation(max_abs_e: ArrayLike, max_error: ArrayLike) -> NDArray[np.float64]:
    """How far each copy's max |x_ref - x| (K, N) goes beyond ``max_error`` (N,) [rad, m]:
    sum_i max(0, max|e_i| / limit_i - 1), 0 when within every limit (K,)."""
    ratio = np.asarray(max_abs_e, dtype=float) / np.asarray(max_error, dtype=float)
    return np.maximum(ratio - 1.0, 0.0).sum(axis=-1)


def constrained_objective(objective: ArrayLike, violation: ArrayLike) -> NDArray[np.float64]:
    """Eq 30 where the copy is within the limits, :data:`INFEASIBLE` + violation elsewhere."""
    f = np.asarray(objective, dtype=float)
    v = np.asarray(violation, dtype=float)
    return np.where(v > 0.0, INFEASIBLE + v, f)


def check_max_error(max_error: ArrayLike, n: int) -> tuple[float, ...]:
    """``max_error`` as n finite numbers > 0. :raises ValueError: naming the problem."""
    values = tuple(float(v) for v in np.atleast_1d(np.asarray(max_error, dtype=float)))
    if len(values) != n:
        raise ValueError(f"max_error has {len(values)} values, expected {n} (one per actuator)")
    if not all(math.isfinite(v) and v > 0.0 for v in values):
        raise ValueError(f"max_error must be finite and > 0, got {list(values)}")
    return values


@dataclass
class GenerationLog:
    """One line of the per-generation log."""

    generation: int
    best: float  #: eq 30 of the best set; >= INFEASIBLE when none is within ``max_error`` yet
    mean: float  #: mean eq 30 over the sets within ``max_error`` (all sets without one)
    best_gains: NDArray[np.float64]
    elapsed: float  #: since the start of the GA [s]
    feasible: int | None = None  #: sets within ``max_error`` (None: no constraint)


@dataclass
class TuneResult:
    """A finished tuning: the GA result and what it cost."""

    ga: GaResult
    config: GaConfig
    generations: int
    seed: int
    wall_time: float  #: [s]
    log: list[GenerationLog] = field(default_factory=list)
    #: The tracking constraint [rad, m] per actuator the GA ran with, () for eq 30 alone.
    max_error: tuple[float, ...] = ()
    #: The genome with the options' gains (None: k_p alone, the paper's).
    genome: Genome | None = None

    @property
    def best(self) -> NDArray[np.float64]:
        return self.ga.best


def tune(
    problem: TuningProblem,
    cfg: GaConfig,
    generations: int,
    seed: int = 0,
    threads: int | None = None,
    on_generation: Callable[[GenerationLog, int], None] | None = None,
    initial: ArrayLike | None = None,
    max_error: ArrayLike | None = None,
    genome: Genome | None = None,
) -> TuneResult:
    """Run the GA of Section 5.1 on the closed loop of ``problem``.

    :param seed: seeds the GA's ``numpy.random.Generator`` (the sim's noise seed is the crane
        file's); the same seed gives the same gains.
    :param on_generation: called with each generation's log line and the total count.
    :param max_error: optional limits on max |x_ref - x| per actuator [rad, m] (beyond the
        paper, whose eq 30 has no such constraint): the GA minimizes eq 30 over the gain sets
        within them (:func:`constrained_objective`). None: eq 30 alone, as the paper.
    :param genome: with the options' gains as genes (:func:`default_genome`), ``cfg``'s bounds
        are the genome's; generation 0 then holds the controller's own values (e.g. the
        preset's) as its first individual, so the GA starts from them. None (or a genome of
        k_p alone): the paper's tuning, unchanged.
    """
    cfg.checked()
    if genome is not None and not genome.options:
        genome = None
    n_genes = problem.n if genome is None else len(genome.genes)
    if len(cfg.lower) != n_genes:
        raise ValueError(f"{len(cfg.lower)} bounds for {n_genes} genes ({problem.n} actuators)")
    limits = () if max_error is None else check_max_error(max_error, problem.n)
    rng = np.random.default_rng(seed)
    log: list[GenerationLog] = []
    t0 = time.perf_counter()
    if genome is not None and initial is None:
        initial = initial_population(cfg, rng)
        initial[0] = genome.start(problem.controller)

    def evaluate(pop: NDArray[np.float64]) -> NDArray[np.float64]:
        if genome is None:
            res = evaluate_population(problem, pop, threads=threads)
        else:
            res = evaluate_population(problem, genome.k_p(pop), threads=threads, options=genome.option_values(pop))
        if not limits:
            return res.objective
        return constrained_objective(res.objective, error_violation(res.max_abs_e, limits))

    def record(g: int, pop: NDArray[np.float64], f: NDArray[np.float64]) -> None:
        ok = np.isfinite(f) & (f < INFEASIBLE)
        line = GenerationLog(g, float(f[0]), float(f[ok].mean()) if ok.any() else math.nan,
                             pop[0].copy(), time.perf_counter() - t0, int(ok.sum()) if limits else None)
        log.append(line)
        if on_generation is not None:
            on_generation(line, generations)

    res = run_ga(evaluate, cfg, generations, rng, on_generation=record, initial=initial)
    return TuneResult(ga=res, config=cfg, generations=generations, seed=seed,
                      wall_time=time.perf_counter() - t0, log=log, max_error=limits, genome=genome)


def compare_gains(
    problem: TuningProblem, gains: Sequence[ArrayLike], stride: int = 10, threads: int | None = None,
    genome: Genome | None = None,
) -> PopulationResult:
    """Run the given gain sets side by side on identical noise, recording every ``stride`` steps.

    With a ``genome`` of option genes each set is a whole individual (k_p and the options)."""
    pop = np.asarray(gains, dtype=float)
    if genome is None or not genome.options:
        return evaluate_population(problem, pop, threads=threads, stride=stride)
    return evaluate_population(problem, genome.k_p(pop), threads=threads, stride=stride,
                               options=genome.option_values(pop))


def table4_gains() -> NDArray[np.float64]:
    """The paper's Table 4 gains [1/rad, 1/m, 1/m]."""
    return np.asarray(TABLE4_K_P, dtype=float)


def _trace(label: str, res: PopulationResult, copy: int, problem: TuningProblem) -> Trace:
    assert res.t is not None and res.x is not None and res.u_raw is not None
    stride_idx = np.rint(res.t / problem.dt).astype(int)
    return Trace(
        label=label, k_p=res.k_p[copy].copy(), t=res.t, x_ref=problem.x_ref[stride_idx],
        x=res.x[:, copy].copy(), u_raw=res.u_raw[:, copy].copy(), objective=float(res.objective[copy]),
        rms_e=res.terms.rms_e[copy].copy(), rms_du=res.terms.rms_du[copy].copy(),
        max_abs_e=res.max_abs_e[copy].copy(), max_abs_u=res.max_abs_u_raw[copy].copy(),
    )


def write_run(
    run_dir: str | Path,
    problem: TuningProblem,
    result: TuneResult,
    settings: dict[str, Any] | None = None,
    stride: int = 10,
    threads: int | None = None,
) -> dict[str, Any]:
    """Write the gains fragment and the report into ``run_dir``; return the headline figures.

    The tuned gains and Table 4's are simulated again side by side on identical noise (the
    same run the GA scored), recorded every ``stride`` steps for the figures.
    """
    from .report import GAINS_FILE, ReportData, write_gains_fragment, write_report

    d = Path(run_dir)
    d.mkdir(parents=True, exist_ok=True)
    genome = result.genome if result.genome is not None and result.genome.options else None
    # With the options' gains as genes the tuned set is compared with the starting file's
    # (e.g. the preset's), both with their options; else with Table 4, as the paper.
    base = table4_gains() if genome is None else genome.start(problem.controller)
    base_label = "Table 4" if genome is None else "start"
    both = compare_gains(problem, [result.best, base], stride=stride, threads=threads, genome=genome)
    tuned_tr = _trace("tuned", both, 0, problem)
    base_tr = _trace(base_label, both, 1, problem)
    if genome is not None:
        tuned_tr.k_p = genome.k_p(result.best)[0]
        base_tr.k_p = genome.k_p(base)[0]
    cfg = result.config
    tuned_params = genome.params(result.best) if genome is not None else {"k_p": result.best.tolist()}
    header = [
        "kbcrane tune: controller gains from the GA of Jensen et al. 2020, Section 5.1 (eq 30).",
        f"path: {problem.path_label}; params: {problem.params_file or 'config/hmf2020k4.yaml'}",
        (f"population {cfg.population}, generations {result.generations}, seed {result.seed}, "
        f"k_m {cfg.mutation_factor}, bounds {list(zip(cfg.lower, cfg.upper))}"),
        (f"eq 30 objective: tuned {tuned_tr.objective:.6g}, {base_label} {base_tr.objective:.6g} "
        f"({100 * (1 - tuned_tr.objective / base_tr.objective):.1f} % lower)"),
        *([f"genes: k_p and the options beyond the paper ({', '.join(g.label(problem.names) for g in genome.genes[problem.n:])}); "
           f"start: {', '.join(problem.overrides) or 'the crane file'}"] if genome is not None else []),
        *([f"constrained: max |e| within {list(result.max_error)} [rad, m] (--max-error), "
           f"tuned max |e| {[float(f'{v:.4g}') for v in tuned_tr.max_abs_e]}"] if result.max_error else []),
        "Load after the crane file: --params-file config/hmf2020k4.yaml --params-file THIS_FILE",
    ]
    options = None
    if genome is not None:
        options = {key: tuned_params[key] for key in ("deadband_band", "deadband_adapt_rate", "ff_lead")}
        # Not genes, written so the file carries every option value it was tuned with.
        options["deadband_adapt_max"] = [float(v) for v in problem.controller.deadband_adapt_max]
        for key in ("error_filter", "rebound_in", "rebound_out", "rest_window", "motion_hold", "valve_rate_limit",
                    "motion_hold_retreat"):
            options[key] = [float(v) for v in getattr(problem.controller, key)]
    gains_path = write_gains_fragment(d / GAINS_FILE, tuned_params["k_p"], header, options=options)
    info = {
        "path": problem.path_label,
        "params file": problem.params_file or "config/hmf2020k4.yaml (default)",
        **({"override files": ", ".join(problem.overrides)} if problem.overrides else {}),
        "simulated time per individual": f"{problem.duration:.1f} s ({problem.steps} steps of {problem.dt * 1e3:g} ms)",
        "population": cfg.population,
        "generations": result.generations,
        "seed (GA)": result.seed,
        "seed (sensor noise, common to all copies)": problem.seed,
        "mutation factor k_m": cfg.mutation_factor,
        "elites / mutated per generation": f"{cfg.n_elite} / {cfg.n_mutate}",
        "eq 31 R": "per gene" if cfg.crossover_per_gene else "per pair",
        "eq 33": ("symmetric, y + r_m R - r_m/2" if cfg.symmetric_mutation else "as printed, y + r_m R + r_m/2")
        + (", R per gene" if cfg.mutation_per_gene else ", R per individual"),
    }
    if result.max_error:
        info["max error (constraint, beyond the paper)"] = ", ".join(
            f"{lim:g} {u}" for lim, u in zip(result.max_error, problem.units))
    info.update(settings or {})
    data = ReportData(
        names=problem.names, units=problem.units, tuned=tuned_tr, baseline=base_tr,
        # From the log, not the GA's raw history: with --max-error a generation whose best set is
        # beyond the limits has no eq 30 best (NaN), and the mean counts only the sets within.
        history_best=[line.best if line.best < INFEASIBLE else math.nan for line in result.log],
        history_mean=[line.mean for line in result.log],
        history_best_genes=[g.tolist() for g in result.ga.history_best_genes], settings=info,
        lower=tuple(cfg.lower), upper=tuple(cfg.upper), wall_time=result.wall_time,
        evaluations=result.ga.evaluations, u_tilde=problem.controller.u_tilde,
        error_limits=result.max_error or tuple(ERROR_LIMIT.get(unit, math.nan) for unit in problem.units),
        constrained=bool(result.max_error),
        option_genes=[] if genome is None else [
            {"gene": g.label(problem.names), "param": g.param, "actuator": problem.names[g.actuator], "unit": g.unit,
             "lower": g.lower, "upper": g.upper, "start": float(base[j]), "tuned": float(result.best[j])}
            for j, g in enumerate(genome.genes) if j >= problem.n],
    )
    if problem.path_label != "demo path":
        demo = make_problem(problem.params_file, settle=problem.settle, overrides=problem.overrides)
        check = compare_gains(demo, [result.best, base], stride=0, threads=threads, genome=genome).objective
        data.demo_check = {"tuned": float(check[0]), "table4": float(check[1])}
    report = write_report(d, data)
    return {
        "gains_file": str(gains_path),
        "report": str(report),
        "tuned_k_p": tuned_params["k_p"],
        "tuned_options": options,
        "table4_k_p": base_tr.k_p.tolist(),  # with option genes: the starting file's k_p
        "baseline": base_label,
        "objective_tuned": tuned_tr.objective,
        "objective_table4": base_tr.objective,
        "reduction": data.reduction,
        "max_error": list(result.max_error) or None,
        "within_max_error": bool(np.all(tuned_tr.max_abs_e <= np.asarray(result.max_error))) if result.max_error else None,
        "demo_check": data.demo_check,
        "wall_time": result.wall_time,
        "evaluations": result.ga.evaluations,
    }

"""Steady motion with the valves held open: the open-loop check of issue 16, for K cranes at once.

With pressure-compensated valves (paper eqs 7-8) a constant valve opening gives a constant
actuator velocity Q / A whatever the load, as the paper's Fig 17 shows on the lab crane. A
crane that oscillates by itself (a metering counterbalance valve of eqs 10-13 driving a mode)
shows it here as a velocity that scatters about its mean with the openings held.

Each case: every moving actuator's opening ramps from 0 to its fraction of top speed over the
eq 15 ramp time 6 / omega_n (Table 1), as the path generator's a_max of eq 17 would, and is
then held; the case's actuators reach speed so that the slew has ``settle_slew`` and the
cylinders ``settle_cyl`` seconds before the measuring window. The start is chosen so that
the middle of the window is at the case's pose, moved inside the position limits where the
travel needs it. Over the window the velocity is the true position's difference over
``smooth`` seconds (the 50 ms smoothing of the issue), its mean and standard deviation per
actuator are the figures.

Imports neither rclpy nor messages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kbcrane_sim.plant import CraneSim
from kbcrane_sim.sim_params import SimParams


def command_for_fraction(params: SimParams, fraction: ArrayLike) -> NDArray[np.float64]:
    """Valve command in [-1, 1] that opens each valve to a signed fraction of its top speed.

    The inverse of the valve's own deadband (eq 34 with the sim's Table 5 overlap), so
    ``fraction`` 0.3 gives 0.3 * v_max_out (negative: v_max_in) in steady state.
    """
    f = np.asarray(fraction, dtype=float)
    up = np.asarray(params.valve_deadband_out)
    um = np.asarray(params.valve_deadband_in)
    return np.where(f > 0, up + (1.0 - up) * f, np.where(f < 0, um + (1.0 + um) * f, 0.0))


def expected_velocity(params: SimParams, fraction: ArrayLike) -> NDArray[np.float64]:
    """Q / A of eq 8 with Table 2: fraction * v_max_out (or v_max_in when negative) [rad/s, m/s]."""
    f = np.asarray(fraction, dtype=float)
    return np.where(f > 0, f * np.asarray(params.limits.v_max_out), f * np.asarray(params.limits.v_max_in))


def steady_bound(mean: ArrayLike, rel: float = 0.05, floor: float = 5e-4) -> NDArray[np.float64]:
    """The issue's bound on the velocity's standard deviation: 5 % of |mean| + 0.5 mm/s (mrad/s)."""
    return rel * np.abs(np.asarray(mean, dtype=float)) + floor


@dataclass(frozen=True)
class SteadyRun:
    """Figures of K held-opening runs, (K, 3) each unless noted."""

    pose: NDArray[np.float64]  #: position at the middle of the window [rad, m, m]
    fraction: NDArray[np.float64]  #: signed fraction of top speed per actuator
    mean: NDArray[np.float64]  #: mean of the smoothed velocity over the window [rad/s, m/s]
    std: NDArray[np.float64]  #: its standard deviation [rad/s, m/s]
    t: NDArray[np.float64]  #: (T,) time of each smoothed sample [s]
    velocity: NDArray[np.float64]  #: (T, K, 3) the smoothed velocity over the window

    def ratio(self) -> NDArray[np.float64]:
        """std / steady_bound(mean) of each case's worst moving actuator (K,); <= 1 passes."""
        r = self.std / steady_bound(self.mean)
        return np.max(np.where(self.fraction != 0, r, 0.0), axis=1)


def held_opening_runs(
    params: SimParams,
    poses: ArrayLike,
    fractions: ArrayLike,
    settle_slew: float = 6.0,
    settle_cyl: float = 2.0,
    window: float = 1.5,
    smooth: float = 0.05,
    sample: float = 0.005,
    variations: dict | None = None,
) -> SteadyRun:
    """Run K cases (one crane each, in one batch) with the valves held at constant openings.

    :param poses: (K, 3) position at the middle of the window [rad, m, m].
    :param fractions: (K, 3) signed fraction of top speed per actuator (0: valve neutral).
    :param settle_slew: time the slew runs at speed before the window [s]; its ~4 rad/s mode
        while moving needs longer to ring out than the cylinders' modes.
    :param settle_cyl: the same for main and knuckle [s].
    :param window: measuring window [s]; smooth: difference interval [s]; sample: step of the
        recorded positions [s] (a multiple of dt).
    :param variations: per-copy SimParams values, as :class:`CraneSim` takes them.
    """
    poses = np.asarray(poses, dtype=float)
    frac = np.asarray(fractions, dtype=float)
    k = poses.shape[0]
    ramp = np.where(frac != 0, 6.0 / np.asarray(params.limits.omega_n), 0.0)
    settle = np.array([settle_slew, settle_cyl, settle_cyl])
    total = float((ramp + settle).max() + window)
    start = total - window - settle - ramp  # each actuator reaches speed `settle` before the window
    v = expected_velocity(params, frac)
    run_time = ramp / 2 + settle + window  # distance covered = v * run_time
    lo = np.asarray(params.limits.position_min)
    hi = np.asarray(params.limits.position_max)
    x0 = np.clip(poses - v * (ramp / 2 + settle + window / 2), lo, hi)
    x0 = np.where(x0 + v * run_time > hi, hi - v * run_time, x0)
    x0 = np.where(x0 + v * run_time < lo, lo - v * run_time, x0)
    sim = CraneSim(params, k=k, variations=variations)
    sim.reset(x0)
    n_sample = max(1, int(round(sample / params.dt)))
    n_total = int(round(total / params.dt))
    first = total - window - smooth
    xs = []
    for s in range(0, n_total, n_sample):
        t = s * params.dt
        r = np.clip((t - start) / np.maximum(ramp, 1e-9), 0.0, 1.0)
        sim.step(command_for_fraction(params, frac * r), n_sample)
        if t + n_sample * params.dt >= first - 1e-9:
            xs.append(sim.position)
    x = np.array(xs)
    m = int(round(smooth / (n_sample * params.dt)))
    vel = (x[m:] - x[:-m]) / (m * n_sample * params.dt)
    t_s = total - window + np.arange(vel.shape[0]) * n_sample * params.dt
    mid = x0 + v * (ramp / 2 + settle + window / 2)
    return SteadyRun(pose=mid, fraction=frac, mean=vel.mean(axis=0), std=vel.std(axis=0), t=t_s, velocity=vel)

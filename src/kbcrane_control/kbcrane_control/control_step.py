"""Eq 29 + eq 34 for K copies as one compiled step: the controller of the ROS-free closed loop
and of the gain tuner's kernel (:mod:`kbcrane_control.tuning`).

    u_raw = clamp(v_ref * v_FF + (x_ref - x) * k_p, -1, 1)                       (eq 29)
    u     = a+ + b+ * u_raw  if u_raw >  u~
            a- + b- * u_raw  if u_raw < -u~                                      (eq 34)
            0                otherwise

with (a+, b+) = (u+, 1 - u+), (a-, b-) = (u-, 1 + u-) where the compensation is on, and
(0, 1) with u~ = 0 where it is off, so u passes through (:class:`Eq34`).

The node runs the numpy implementation (:func:`kbcrane_control.control_law.control_law` and
:func:`kbcrane_control.deadband.compensate` inside ``Controller.step``). This is the same
arithmetic as scalar loops compiled by numba (:func:`kbcrane_base.jit.jit`; plain Python
without numba), for callers that step K copies every 1 ms: from Python (the closed loop), or
inlined into a compiled loop (the tuner), where per-step numpy calls would cost more than the
sim. ``test_control_step.py`` checks that both give the same numbers.

Imports numba when installed: the controller node does not import this module.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kbcrane_base.jit import jit

from .control_law import feed_forward_gain
from .controller import ControllerConfig
from .motion_hold import held_adapt_rate, held_input, hold_state, rate_limited
from .rest_target import rest_target

# kbcrane_control.rest_target's and kbcrane_control.motion_hold's functions (the node's too),
# compiled and inlined into the step.
_rest_target = jit(rest_target, inline=True)
_hold_state = jit(hold_state, inline=True)
_held_input = jit(held_input, inline=True)
_held_adapt_rate = jit(held_adapt_rate, inline=True)
_rate_limited = jit(rate_limited, inline=True)


class Eq34(NamedTuple):
    """Eq 34 as two lines and a band, per actuator (N,); see the module docstring."""

    a_p: NDArray[np.float64]  #: u+ (compensation on) or 0
    b_p: NDArray[np.float64]  #: 1 - u+ or 1
    a_m: NDArray[np.float64]  #: u- or 0
    b_m: NDArray[np.float64]  #: 1 + u- or 1
    u_t: NDArray[np.float64]  #: u~ or 0


def eq34(
    u_plus: ArrayLike, u_minus: ArrayLike, u_tilde: float | ArrayLike, enabled: bool | ArrayLike = True
) -> Eq34:
    """Eq 34's coefficients from the deadbands (Table 5) and the per-actuator switch."""
    up = np.asarray(u_plus, dtype=float)
    um = np.asarray(u_minus, dtype=float)
    on = np.broadcast_to(np.asarray(enabled, dtype=bool), up.shape)
    return Eq34(
        np.ascontiguousarray(np.where(on, up, 0.0)), np.ascontiguousarray(np.where(on, 1.0 - up, 1.0)),
        np.ascontiguousarray(np.where(on, um, 0.0)), np.ascontiguousarray(np.where(on, 1.0 + um, 1.0)),
        np.ascontiguousarray(np.where(on, u_tilde, 0.0)),
    )


def eq34_of(cfg: ControllerConfig, enabled: bool | Sequence[bool] | None = None) -> Eq34:
    """Eq 34's coefficients of a controller configuration (``enabled`` overrides its switch)."""
    on = cfg.deadband_compensation if enabled is None else np.broadcast_to(enabled, (cfg.n,))
    return eq34(cfg.deadband_out, cfg.deadband_in, cfg.u_tilde, on)


def feed_forward(v_ref: ArrayLike, cfg: ControllerConfig) -> NDArray[np.float64]:
    """Eq 29's feed-forward term v_ref * v_FF (direction of v_ref), any shape (..., N) [-]."""
    v = np.asarray(v_ref, dtype=float)
    return np.ascontiguousarray(v * feed_forward_gain(v, np.asarray(cfg.v_ff_out), np.asarray(cfg.v_ff_in)))


@jit(inline=True)
def control_step(
    x_ref: np.ndarray, ff: np.ndarray, x: np.ndarray, k_p: np.ndarray, c: Eq34,
    e_out: np.ndarray, u_raw_out: np.ndarray, u_out: np.ndarray,
) -> None:
    """One cycle of eq 29 + eq 34 for K copies, into the ``*_out`` arrays (K, N).

    :param x_ref: position reference (N,) [rad, m], common to the copies.
    :param ff: eq 29's feed-forward v_ref * v_FF (N,) (:func:`feed_forward`).
    :param x: measured positions (K, N) [rad, m].
    :param k_p: gains (K, N) [1/rad, 1/m], one set per copy.
    :param c: eq 34's coefficients (:func:`eq34`).
    :param e_out: x_ref - x (K, N) [rad, m]; ``u_raw_out``: eq 29, clamped; ``u_out``: eq 34.
    """
    k, n = x.shape
    for j in range(k):
        for i in range(n):
            e = x_ref[i] - x[j, i]
            e_out[j, i] = e
            u = e * k_p[j, i] + ff[i]
            if u > 1.0:
                u = 1.0
            elif u < -1.0:
                u = -1.0
            u_raw_out[j, i] = u
            if u > c.u_t[i]:
                u_out[j, i] = c.a_p[i] + c.b_p[i] * u
            elif u < -c.u_t[i]:
                u_out[j, i] = c.a_m[i] + c.b_m[i] * u
            else:
                u_out[j, i] = 0.0


# -- options beyond the paper (issue 17) -------------------------------------------------------
class Beyond(NamedTuple):
    """The options beyond the paper of :func:`control_step_beyond`, per actuator (N,).

    Every option is off at 0, and with all of them off the step is eq 29 + eq 34 exactly
    (:func:`control_step`): the paper's method is the default.
    """

    band: NDArray[np.float64]  #: smooth band w of the deadband inverse [-] (<= u~: eq 34's jump)
    adapt: NDArray[np.float64]  #: deadband adaptation rate gamma [1/(rad s), 1/(m s)] (0: off)
    adapt_max: NDArray[np.float64]  #: bound of the adapted offsets |d+|, |d-| [-]
    dt: float  #: control period [s], the adaptation's integration step
    #: weight of the newest error in the error filter, dt / (tau + dt) for ``error_filter`` tau
    #: [-] (1: off, eq 29 on the unfiltered error)
    error_alpha: NDArray[np.float64]
    #: counterbalance spring-back moving in / out, and the in-position window at planned rest
    #: [rad, m] (:mod:`kbcrane_control.rest_target`; 0: off)
    rebound_in: NDArray[np.float64]
    rebound_out: NDArray[np.float64]
    rest_window: NDArray[np.float64]
    #: the valve held open in the reference's direction while it moves and, once it stands, while
    #: the actuator is behind it for at most this long [s] (:mod:`kbcrane_control.motion_hold`; 0: off)
    motion_hold: NDArray[np.float64]
    #: largest change of the valve input per cycle, valve_rate_limit * dt [-] (< 0: off)
    rate_step: NDArray[np.float64]
    #: the held edge's adaptation this many times faster while the actuator is ahead [-]
    retreat: NDArray[np.float64]


def error_alpha(tau: ArrayLike, dt: float) -> NDArray[np.float64]:
    """The weight dt / (tau + dt) of a first-order low-pass with time constant ``tau`` [s]
    stepped every ``dt`` [s] (backward Euler; exact 1 at tau = 0: no filter)."""
    t = np.asarray(tau, dtype=float)
    return np.ascontiguousarray(dt / (t + dt))


def beyond(cfg: ControllerConfig, dt: float = 0.001, enabled: bool | Sequence[bool] | None = None) -> Beyond:
    """The options of a controller configuration; the adaptation is off where eq 34 is off."""
    on = np.broadcast_to(cfg.deadband_compensation if enabled is None else enabled, (cfg.n,))
    return Beyond(
        np.ascontiguousarray(np.where(on, cfg.deadband_band, 0.0), dtype=float),
        np.ascontiguousarray(np.where(on, cfg.deadband_adapt_rate, 0.0), dtype=float),
        np.ascontiguousarray(cfg.deadband_adapt_max, dtype=float),
        float(dt),
        error_alpha(cfg.error_filter, dt),
        np.ascontiguousarray(cfg.rebound_in, dtype=float),
        np.ascontiguousarray(cfg.rebound_out, dtype=float),
        np.ascontiguousarray(cfg.rest_window, dtype=float),
        np.ascontiguousarray(np.where(on, cfg.motion_hold, 0.0), dtype=float),
        rate_steps(cfg.valve_rate_limit, dt),
        np.ascontiguousarray(cfg.motion_hold_retreat, dtype=float),
    )


def rate_steps(rate: ArrayLike, dt: float) -> NDArray[np.float64]:
    """The valve input's largest change per cycle, ``rate`` [1/s] times ``dt`` [s]; -1 (no
    limit) where the rate is 0 (off)."""
    r = np.asarray(rate, dtype=float)
    return np.ascontiguousarray(np.where(r > 0.0, r * dt, -1.0))


def feed_forward_lead(v_ref: ArrayLike, a_ref: ArrayLike, cfg: ControllerConfig) -> NDArray[np.float64]:
    """Eq 29's feed-forward with the acceleration feed-forward beyond the paper: v_FF times
    (v_ref + tau a_ref), tau = ``cfg.ff_lead`` [s] per actuator (0: eq 29's v_ref * v_FF).

    The valve spool lags its command (first order) and the flow then builds the speed, so a
    command led by tau * a_ref makes the speed follow a ramp with less lag.
    """
    lead = np.asarray(cfg.ff_lead, dtype=float)
    v = np.asarray(v_ref, dtype=float)
    if not np.any(lead):
        return feed_forward(v, cfg)
    return feed_forward(v + lead * np.asarray(a_ref, dtype=float), cfg)


@jit(inline=True)
def control_step_beyond(
    x_ref: np.ndarray, v_ref: np.ndarray, ff: np.ndarray, x: np.ndarray, k_p: np.ndarray, c: Eq34, o: Beyond,
    d: np.ndarray, ef: np.ndarray, up: np.ndarray, hs: np.ndarray, e_out: np.ndarray, u_raw_out: np.ndarray,
    u_out: np.ndarray,
) -> None:
    """One cycle of eq 29 + the deadband inverse beyond the paper for K copies (K, N).

    As :func:`control_step`, and:

    - smooth band (``o.band`` w > u~): between u~ and w the valve input ramps linearly from 0
      to eq 34's line at w instead of jumping to the deadband edge u+ at u~, so a controller
      output that wanders about zero no longer throws the spool between closed and the edge;
    - deadband adaptation (``o.adapt`` gamma > 0): the edges used are u+ + d+ and u- + d-,
      with d+ (d-) integrating gamma * e * dt while eq 34's "out" ("in") line is in use and
      u_raw is not saturated (anti-windup), bounded by ``o.adapt_max``. A valve whose real
      edge lies beyond the assumed one leaves an error e = (edge mismatch) / (k_p (1 - u+))
      that a P controller keeps (eq 29); the adaptation moves the edge until it is gone;
    - error filter (``o.error_alpha`` < 1): eq 29's P term and the adaptation take a
      first-order low-pass of e instead of e. The position sensor's white noise, times k_p,
      moves u_raw every cycle, and inside the smooth band the slope (u+ + (1 - u+) w) / (w - u~)
      multiplies it several times over into valve activity; a filter of a few ms takes most of
      it out while its lag stays far below the loop's time constant 1 / (k_p v_max), near a
      second on the booms and the slew;
    - at planned rest (``ff`` 0), eq 29 aims past the counterbalance spring-back while a valve
      is open in its direction, and inside the in-position window it sees no error
      (``o.rebound_in``, ``o.rebound_out``, ``o.rest_window``;
      :func:`kbcrane_control.rest_target.rest_target`);
    - while the reference moves (and after it stops, while the actuator is behind it, at most
      ``o.motion_hold`` seconds), eq 34's line of its direction on the adapted edge, never below
      that edge, the adaptation on that edge, ``o.retreat`` times faster while ahead
      (:mod:`kbcrane_control.motion_hold`); then the valve input's rate limit ``o.rate_step``.

    :param v_ref: the reference's velocity (N,) [rad/s, m/s] (its sign: the held direction).
    :param d: adapted offsets (K, N, 2) [-]: [..., 0] on u+, [..., 1] on u-; updated in place.
    :param ef: the filtered errors (K, N) [rad, m], in place; NaN (at the start) takes the
        first error as it is. Unused where the filter is off.
    :param up: the valve commands of the previous cycle (K, N) [-], in place (0 at the start).
    :param hs: the holds (K, N) [s], in place (0 at the start; :func:`~kbcrane_control.motion_hold.hold_state`).
    :param e_out: the error eq 29 used: e, or its filtered value where the filter is on.
    """
    k, n = x.shape
    for j in range(k):
        for i in range(n):
            e = _rest_target(x_ref[i], ff[i], x[j, i], up[j, i], o.rebound_in[i], o.rebound_out[i],
                             o.rest_window[i]) - x[j, i]
            alpha = o.error_alpha[i]
            if alpha < 1.0:
                f = ef[j, i]
                e = e if f != f else f + alpha * (e - f)  # f != f: NaN, the first sample
                ef[j, i] = e
            e_out[j, i] = e
            u = e * k_p[j, i] + ff[i]
            sat = False
            if u >= 1.0:
                u = 1.0
                sat = True
            elif u <= -1.0:
                u = -1.0
                sat = True
            u_raw_out[j, i] = u
            ut = c.u_t[i]
            w = o.band[i]
            held = 0.0
            if o.motion_hold[i] > 0.0:
                held = _hold_state(hs[j, i], v_ref[i], e, o.motion_hold[i], o.dt)
                hs[j, i] = held
            if held != 0.0:
                side = 0 if held > 0.0 else 1
                if held > 0.0:
                    a = c.a_p[i] + d[j, i, 0]
                    b = c.b_p[i] - d[j, i, 0]
                else:
                    a = c.a_m[i] + d[j, i, 1]
                    b = c.b_m[i] + d[j, i, 1]
                u_out[j, i] = _held_input(u, held, e, ut, a, b)
                if o.adapt[i] > 0.0 and not sat:
                    z = d[j, i, side] + _held_adapt_rate(o.adapt[i], e, held, o.retreat[i]) * e * o.dt
                    m = o.adapt_max[i]
                    d[j, i, side] = m if z > m else (-m if z < -m else z)
            elif u > ut:
                a = c.a_p[i] + d[j, i, 0]
                b = c.b_p[i] - d[j, i, 0]
                if u < w:
                    u_out[j, i] = (a + b * w) * (u - ut) / (w - ut)
                else:
                    u_out[j, i] = a + b * u
                if o.adapt[i] > 0.0 and not sat:
                    z = d[j, i, 0] + o.adapt[i] * e * o.dt
                    m = o.adapt_max[i]
                    d[j, i, 0] = m if z > m else (-m if z < -m else z)
            elif u < -ut:
                a = c.a_m[i] + d[j, i, 1]
                b = c.b_m[i] + d[j, i, 1]
                if u > -w:
                    u_out[j, i] = (a + b * -w) * (u + ut) / (ut - w)
                else:
                    u_out[j, i] = a + b * u
                if o.adapt[i] > 0.0 and not sat:
                    z = d[j, i, 1] + o.adapt[i] * e * o.dt
                    m = o.adapt_max[i]
                    d[j, i, 1] = m if z > m else (-m if z < -m else z)
            else:
                u_out[j, i] = 0.0
            u_out[j, i] = _rate_limited(u_out[j, i], up[j, i], o.rate_step[i])
            up[j, i] = u_out[j, i]

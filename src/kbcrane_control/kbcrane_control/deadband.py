"""Valve deadband compensation of paper eq 34, per actuator and direction (Table 5).

    u_hat = u+ + (1 - u+) * u    if u >  u~
            u- + (1 + u-) * u    if u < -u~                                      (eq 34)
            0                    otherwise

u+ > 0 is where the spool starts to pass flow "out" (extending), u- < 0 where it starts "in".
The map is monotonic and sends [-1, 1] onto [-1, 1]; the small deadband u~ (0.01 in the paper)
keeps a valve exactly closed (spool neutral) when almost no motion is asked for.

Compensation can be switched off per actuator (``enabled`` False): valve drivers such as the
Danfoss PVE series may compensate their own deadband, and doing it twice would double the jump.
There u passes through unchanged (clamped to [-1, 1]).

Broadcasts like :mod:`kbcrane_control.control_law`: (N,) or (K, N). Imports neither rclpy nor
messages.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Table 5: deadband "out" u+ of the HMF 2020K4 valves [slew, main, knuckle].
TABLE5_U_PLUS: tuple[float, float, float] = (0.23, 0.24, 0.21)
#: Table 5: deadband "in" u- of the HMF 2020K4 valves [slew, main, knuckle].
TABLE5_U_MINUS: tuple[float, float, float] = (-0.26, -0.22, -0.31)
#: Eq 34: the desired small deadband u~.
U_TILDE: float = 0.01


def compensate(
    u: ArrayLike,
    u_plus: ArrayLike,
    u_minus: ArrayLike,
    u_tilde: float | ArrayLike = U_TILDE,
    enabled: bool | ArrayLike = True,
) -> NDArray[np.float64]:
    """Deadband-compensated valve input u_hat of eq 34.

    Parameters
    ----------
    u : controller output (eq 29) in [-1, 1], (N,) or (K, N); values outside are clamped.
    u_plus : deadband "out" u+ in [0, 1), per actuator.
    u_minus : deadband "in" u- in (-1, 0], per actuator.
    u_tilde : small deadband u~ >= 0; |u| <= u~ gives exactly 0.
    enabled : per actuator; where False, u passes through unchanged.

    Returns
    -------
    u_hat in [-1, 1], the broadcast shape of the inputs.
    """
    # np.minimum/np.maximum and np.where rather than np.clip / boolean indexing: cheaper per
    # call on (3,) arrays, which matters at 1 kHz (figures: docs/measurements.md, 'Deadband
    # compensation in NumPy').
    u = np.minimum(np.maximum(u, -1.0), 1.0)
    out = np.where(
        u > u_tilde,
        np.add(u_plus, np.multiply(np.subtract(1.0, u_plus), u)),
        np.where(u < np.negative(u_tilde), np.add(u_minus, np.multiply(np.add(1.0, u_minus), u)), 0.0),
    )
    if enabled is True:
        return out
    return np.where(enabled, out, u)


def validate_deadband(u_plus: ArrayLike, u_minus: ArrayLike, u_tilde: float) -> str | None:
    """Why these eq 34 parameters are unusable, or None when they are fine."""
    up = np.asarray(u_plus, dtype=float)
    um = np.asarray(u_minus, dtype=float)
    if not np.all(np.isfinite(up)) or not np.all((up >= 0.0) & (up < 1.0)):
        return f"deadband_out (u+) must be in [0, 1), got {up.tolist()}"
    if not np.all(np.isfinite(um)) or not np.all((um > -1.0) & (um <= 0.0)):
        return f"deadband_in (u-) must be in (-1, 0], got {um.tolist()}"
    if not (np.isfinite(u_tilde) and 0.0 <= u_tilde < 0.5):
        return f"u_tilde must be in [0, 0.5), got {u_tilde}"
    return None


def compensate_beyond(
    u: ArrayLike,
    u_plus: ArrayLike,
    u_minus: ArrayLike,
    u_tilde: float,
    band: ArrayLike,
    d: NDArray[np.float64],
    e: ArrayLike,
    adapt: ArrayLike,
    adapt_max: ArrayLike,
    dt: float,
    enabled: bool | ArrayLike = True,
) -> NDArray[np.float64]:
    """The deadband inverse beyond the paper (issue 17): eq 34 with a smooth band and adapted
    edges, for one crane (N,). The node's twin of
    :func:`kbcrane_control.control_step.control_step_beyond` (the same arithmetic in the same
    order; ``test_control_step.py`` checks they agree).

    - Smooth band: for u~ < |u| < w (``band``) the output ramps linearly from 0 to eq 34's line
      at w rather than jumping to the edge at u~; w <= u~ is eq 34.
    - Adapted edges: u+ + d+ and u- + d- (``d`` (N, 2)); while a side is in use and |u| < 1,
      its offset integrates ``adapt`` * e * dt, bounded by ``adapt_max``; ``d`` is updated in
      place. ``adapt`` 0 freezes it (the controller's HOLD).

    :param u: eq 29's output in [-1, 1]; ``e``: its position error x_ref - x [rad, m].
    """
    u = np.minimum(np.maximum(np.asarray(u, dtype=float), -1.0), 1.0)
    on = np.broadcast_to(np.asarray(enabled, dtype=bool), u.shape)
    up = np.where(on, u_plus, 0.0)
    um = np.where(on, u_minus, 0.0)
    bp = np.where(on, np.subtract(1.0, u_plus), 1.0)
    bm = np.where(on, np.add(1.0, u_minus), 1.0)
    ut = np.where(on, u_tilde, 0.0)
    w = np.where(on, band, 0.0)
    rate = np.where(on, adapt, 0.0)
    pos = u > ut
    neg = u < -ut
    a_p, b_p = up + d[:, 0], bp - d[:, 0]
    a_m, b_m = um + d[:, 1], bm + d[:, 1]
    # The band's branch is evaluated everywhere and kept only where u < w: where w - ut is tiny
    # its quotient may be inf, nan or overflow outside, and is discarded there.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        out_p = np.where(u < w, (a_p + b_p * w) * (u - ut) / (w - ut), a_p + b_p * u)
        out_m = np.where(u > -w, (a_m + b_m * -w) * (u + ut) / (ut - w), a_m + b_m * u)
    out = np.where(pos, out_p, np.where(neg, out_m, 0.0))
    learn = (rate > 0.0) & (np.abs(u) < 1.0)
    step = rate * np.asarray(e, dtype=float) * dt
    m = np.asarray(adapt_max, dtype=float)
    d[:, 0] = np.where(learn & pos, np.clip(d[:, 0] + step, -m, m), d[:, 0])
    d[:, 1] = np.where(learn & neg, np.clip(d[:, 1] + step, -m, m), d[:, 1])
    return out

"""The control law of paper eq 29: P on position plus velocity feed-forward, per actuator.

    u = v_ref * v_FF + (x_ref - x) * k_p                                        (eq 29)

``v_FF`` is the valve-opening-per-velocity ratio of the direction of ``v_ref``: 1 / v_max_out
when v_ref > 0 (extending), 1 / v_max_in when v_ref < 0 (Table 2, full valve opening), so a
reference at the derated top speed u_threshold * v_max (eq 9) asks for a valve opening of
u_threshold. The output is clamped to the valve range [-1, 1].

Every function broadcasts: one crane is (N,), a batch of K copies is (K, N), and each
argument may be (N,) or (K, N) (per-copy gains for the GA tuner, eq 30). Pure numpy; imports
neither rclpy nor messages.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kbcrane_base.limits import ActuatorLimits

#: Table 4: proportional gains of the HMF 2020K4 from the GA [1/rad, 1/m, 1/m].
TABLE4_K_P: tuple[float, float, float] = (4.68, 4.72, 19.71)


def feed_forward_gains(limits: ActuatorLimits) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return (v_ff_out, v_ff_in) = (1 / v_max_out, 1 / v_max_in) per actuator [s/rad or s/m].

    Table 2 top speeds at full valve opening, not the derated eq 9 speeds: the valve must open
    fully to reach v_max.
    """
    return 1.0 / np.asarray(limits.v_max_out, dtype=float), 1.0 / np.asarray(limits.v_max_in, dtype=float)


def feed_forward_gain(v_ref: ArrayLike, v_ff_out: ArrayLike, v_ff_in: ArrayLike) -> NDArray[np.float64]:
    """v_FF of eq 29 for the direction of ``v_ref``: ``v_ff_out`` where v_ref >= 0, else ``v_ff_in``.

    At v_ref == 0 the choice does not matter (the product is 0); "out" is taken.
    """
    return np.where(np.asarray(v_ref) >= 0.0, v_ff_out, v_ff_in)


def control_law(
    x_ref: ArrayLike,
    v_ref: ArrayLike,
    x: ArrayLike,
    k_p: ArrayLike,
    v_ff_out: ArrayLike,
    v_ff_in: ArrayLike,
    out: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Valve input of eq 29, clamped to [-1, 1].

    Parameters
    ----------
    x_ref, v_ref : position [rad, m] and velocity [rad/s, m/s] reference, (N,) or (K, N).
    x : measured position [rad, m], (N,) or (K, N).
    k_p : proportional gain [1/rad, 1/m], (N,) or (K, N) (one gain set per copy).
    v_ff_out, v_ff_in : feed-forward ratio per direction [s/rad, s/m], (N,) or (K, N).
    out : optional array of the broadcast shape to write the result into.

    Returns
    -------
    u_raw in [-1, 1], the broadcast shape of the inputs.
    """
    v_ref = np.asarray(v_ref, dtype=float)
    v_ff = np.where(v_ref >= 0.0, v_ff_out, v_ff_in)
    u = np.add(np.multiply(np.subtract(x_ref, x), k_p), np.multiply(v_ref, v_ff), out=out)
    # minimum/maximum rather than np.clip: several microseconds less on (3,) arrays.
    return np.minimum(np.maximum(u, -1.0, out=u), 1.0, out=u)


def hold_law(x_hold: ArrayLike, x: ArrayLike, k_p: ArrayLike) -> NDArray[np.float64]:
    """Eq 29 with v_ref = 0 (P only, no feed-forward), clamped to [-1, 1]: the hold command."""
    u = np.multiply(np.subtract(x_hold, x), k_p)
    return np.minimum(np.maximum(u, -1.0, out=u), 1.0, out=u)


def as_gain_matrix(k_p: ArrayLike | Sequence[float], k: int, n: int) -> NDArray[np.float64]:
    """Broadcast gains given as (N,) or (K, N) to a (K, N) array, checking the shape."""
    arr = np.asarray(k_p, dtype=float)
    if arr.shape == (n,):
        return np.broadcast_to(arr, (k, n)).copy()
    if arr.shape == (k, n):
        return arr.copy()
    raise ValueError(f"gains have shape {arr.shape}, expected ({n},) or ({k}, {n})")

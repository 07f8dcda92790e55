"""Pump-flow budget of a segment (beyond the paper; its "indirect flow sharing" made explicit).

The paper synchronizes the actuators of a segment (eq 24) so that "in most cases only one of
them will run at full speed", which lowers the peak pump flow only indirectly. Here the summed
flow ``Q(t) = sum_i A_i |v_i(t)|`` of a segment is bounded explicitly by stretching the common
time T~ of eq 24.

Peak of Q in a segment: every actuator's speed profile (eq 26) is a trapezoid on [0, T~] with
ramp time T^_r,i <= T~ / 2 (eq 23 gives T^_r,i <= T^_i / 2 <= T~ / 2), i.e. a concave function
symmetric about T~ / 2. Their weighted sum is concave and symmetric too, so its maximum is at
T~ / 2, where every actuator is on its plateau: ``Q_peak = sum_i A_i v^_i`` exactly.

Stretching: with eq 25, ``Q_peak(T) = sum_i c_i / (T - r_i)``, ``c_i = A_i dx_i``,
``r_i = T^_r,i`` (fixed by eq 23). It is convex and strictly decreasing for T > max r_i, so
Newton's method started left of the root climbs to it monotonically (never overshoots).
Imports neither rclpy nor messages.
"""

from __future__ import annotations

import numpy as np

#: Newton iterations are capped; convergence is quadratic near the root, and the start point
#: below is within a factor (max r - min r) of it, so 60 is far more than ever needed.
_MAX_ITER = 60


def peak_flow(v_hat: np.ndarray, area: np.ndarray) -> np.ndarray:
    """Peak summed flow per segment ``sum_i A_i v^_i`` [m^3/s].

    :param v_hat: plateau speeds v^ of eq 25 (M, N), >= 0.
    :param area: effective area per segment and actuator for its direction (M, N) [m^2 or
        m^3/rad].
    """
    return np.einsum("mn,mn->m", v_hat, area)


def stretch_for_budget(
    t_common: np.ndarray, dx: np.ndarray, ramp: np.ndarray, area: np.ndarray, budget: float
) -> np.ndarray:
    """Smallest segment times T >= T~ whose peak flow is <= ``budget``.

    :param t_common: T~ of eq 24 per segment (M,) [s].
    :param dx: distances of eq 19 (M, N).
    :param ramp: corrected ramp times T^_r of eq 23 (M, N) [s].
    :param area: effective area per direction (M, N).
    :param budget: pump flow available [m^3/s], > 0.
    :returns: stretched times (M,); segments within budget are returned unchanged.
    """
    c = area * dx  # (M, N); zero where the actuator does not move
    t = t_common.astype(float, copy=True)
    moving = dx > 0
    denom = np.where(moving, t[:, None] - ramp, 1.0)
    over = np.einsum("mn->m", np.where(moving, c / denom, 0.0)) > budget
    if not over.any():
        return t
    idx = np.nonzero(over)[0]
    cs, rs, mv = c[idx], ramp[idx], moving[idx]
    ds, ar = dx[idx], area[idx]
    total = cs.sum(axis=1)
    # Start point: Q_peak(T) >= C / (T - r_min) (r_min over moving actuators), so
    # T = r_min + C / budget is never right of the root; keep it >= T~ as well.
    r_min = np.where(mv, rs, np.inf).min(axis=1)
    x = np.maximum(t[idx], r_min + total / budget)
    for _ in range(_MAX_ITER):
        d = np.where(mv, x[:, None] - rs, 1.0)
        q = np.where(mv, cs / d, 0.0)
        f = q.sum(axis=1) - budget
        slope = np.where(mv, q / d, 0.0).sum(axis=1)  # = -dQ/dT > 0
        step = f / slope
        x = x + np.maximum(step, 0.0)
        if np.all(step <= 1e-15 * x):
            break
    # Newton stops a hair left of the root; step right until the budget holds exactly, with
    # the very operations the planner uses for v^ (eq 25) and the reported peak flow.
    for _ in range(_MAX_ITER):
        d = np.where(mv, x[:, None] - rs, 1.0)
        f = peak_flow(np.where(mv, ds / d, 0.0), ar) - budget
        if np.all(f <= 0.0):
            break
        x = np.where(f > 0.0, x * (1.0 + 4.0 * np.finfo(float).eps) + 1e-300, x)
    t[idx] = x
    return t

"""Estimators of the identification: sensor noise, steady velocity, deadband and gain, ring-down.

Pure functions of sampled positions (numpy only; no rclpy, no sim). Units: t [s], positions
[rad or m], velocities per second, valve inputs -1..1.

- Deadband and gain (paper eq 8 with Table 5's overlap, as eq 34 undoes it): above the
  deadband a pressure-compensated valve's flow, and so the velocity, is linear in the opening,
  ``v = g (u - u_db)``. The edge ``u_db`` is the line's zero crossing, fitted to steady
  velocities measured well above the edge (wpilib sysid's breakaway ``-c/b`` of its
  ``v = b u + c`` fit, per direction). Extrapolating from clean motion is what makes it robust:
  at the edge itself stiction, stick-slip through the counterbalance valves and the time the pump
  needs to raise the pilot pressure (seconds at 1 % opening) hide the first flow, and a
  "smallest input that moves" found there would be high by a stiction-dependent amount.
- Natural frequency: the free response after a valve stop, the solution of ``x'' + 2 zeta w x'
  + w^2 (x - c) = 0`` under- or overdamped (:func:`fit_ringdown`), fitted by variable projection
  (grid over w, zeta; amplitudes by least squares). Positions only: the hw node's CAN module
  reports no chamber pressures (the sim publishes ``effort``, the real crane's actuator_state
  need not), so nothing here relies on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


def noise_std(x: ArrayLike) -> float:
    """Sensor noise: standard deviation of a standstill record about its straight-line trend."""
    xa = np.asarray(x, dtype=float)
    if xa.size < 3:
        return 0.0
    t = np.arange(xa.size, dtype=float)
    coef = np.polyfit(t, xa, 1)
    return float(np.std(xa - np.polyval(coef, t)))


def slope(t: ArrayLike, x: ArrayLike) -> float:
    """Least-squares slope dx/dt of a record (steady velocity) [per s]."""
    ta = np.asarray(t, dtype=float)
    xa = np.asarray(x, dtype=float)
    if ta.size < 2 or ta[-1] <= ta[0]:
        return math.nan
    return float(np.polyfit(ta - ta[0], xa, 1)[0])


@dataclass(frozen=True)
class LineFit:
    """``v = gain * (u - edge)`` on one direction's (u, v) points."""

    edge: float  #: deadband edge u_db (> 0 out, < 0 in)
    gain: float  #: dv/du [rad/s or m/s per unit input] (> 0)
    residual: float  #: RMS of the velocity residual [per s]
    points: int


def fit_deadband(u: ArrayLike, v: ArrayLike) -> LineFit:
    """Fit ``v = g (u - u_db)`` to steady velocities above the deadband of one direction.

    :param u: valve inputs (all of one sign).
    :param v: their steady velocities.
    :raises ValueError: fewer than two points, or a line without the valve's sign.
    """
    ua = np.asarray(u, dtype=float)
    va = np.asarray(v, dtype=float)
    ok = np.isfinite(ua) & np.isfinite(va)
    ua, va = ua[ok], va[ok]
    if ua.size < 2 or np.ptp(ua) <= 0:
        raise ValueError(f"need steady velocities at two or more valve inputs, got {ua.size}")
    g, c = np.polyfit(ua, va, 1)
    if not g > 0:
        raise ValueError(f"velocity does not grow with the valve input (slope {g:.3g}): wrong sign or no flow")
    edge = -c / g
    res = va - (g * ua + c)
    return LineFit(edge=float(edge), gain=float(g), residual=float(np.sqrt(np.mean(res**2))), points=int(ua.size))


@dataclass(frozen=True)
class RingFit:
    """A fitted free response; ``ok`` False says why in ``reason`` (then omega_n is NaN)."""

    omega_n: float  #: undamped natural frequency [rad/s]
    zeta: float  #: damping ratio (>= 1: overdamped, two real poles)
    amplitude: float  #: largest excursion of the fitted response from its rest [rad or m]
    residual: float  #: RMS residual [rad or m]
    ok: bool
    reason: str = ""
    t0: float = 0.0  #: where the fit starts [s] (the model's t = 0)
    offset: float = 0.0
    a: float = 0.0  #: coefficient of the first free-response basis function (:func:`free_basis`)
    b: float = 0.0  #: of the second

    def model(self, t: ArrayLike) -> NDArray[np.float64]:
        """The fitted response at times ``t`` [s] (absolute, as the record's)."""
        tt = np.asarray(t, dtype=float) - self.t0
        if not math.isfinite(self.omega_n):
            return np.full_like(tt, self.offset)
        b1, b2 = free_basis(tt, np.array([self.omega_n]), np.array([self.zeta]))
        return self.offset + self.a * b1[0] + self.b * b2[0]


#: Natural-frequency search range [rad/s]: the paper's cranes are 1-5 rad/s (Table 1); stiff oil
#: columns of short cylinders reach tens.
OMEGA_RANGE = (0.3, 120.0)
#: Damping ratios searched: underdamped rings and, from 1 on, overdamped (two real poles) stops.
ZETA_MAX = 10.0
ZETA_GRID = np.concatenate([np.linspace(0.01, 0.3, 30), np.linspace(0.32, 0.96, 33),
                            np.geomspace(1.0, ZETA_MAX, 30)])


def free_basis(tt: NDArray[np.float64], w: NDArray[np.float64], z: NDArray[np.float64]
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The two solutions of ``x'' + 2 zeta w x' + w^2 x = 0`` for each (w, zeta), at ``tt`` >= 0.

    With ``s = zeta w`` and ``g = w sqrt(|1 - zeta^2|)``: ``exp(-s t) (cos g t, w sin(g t) / g)``
    for zeta < 1 and ``exp(-s t) (cosh g t, w sinh(g t) / g)`` for zeta > 1, i.e. the two real
    poles ``p1,2 = -s +- g`` with ``p1 p2 = w^2`` and ``p1 + p2 = -2 zeta w``; both pairs tend to
    ``exp(-w t) (1, w t)`` at zeta = 1, so the family is continuous across critical damping.
    :returns: (P, N) arrays for P pairs and N times.
    """
    s = (z * w)[:, None]
    g2 = w**2 * (1.0 - z**2)
    g = np.sqrt(np.abs(g2))[:, None]
    T = tt[None, :]
    gt = g * T
    small = gt < 1e-6
    gsafe = np.where(g > 0, g, 1.0)
    wcol = w[:, None]
    under = (g2 > 0)[:, None]
    env = np.exp(-s * T)
    # exp(-s t) cosh(g t) = (exp((g - s) t) + exp(-(g + s) t)) / 2, finite since g < s.
    go = np.where(under, 0.0, g)  # the underdamped rows do not use these (and g > s there)
    ep = np.exp((go - s) * T)
    em = np.exp(-(go + s) * T)
    b1 = np.where(under, env * np.cos(gt), 0.5 * (ep + em))
    b2 = np.where(under, env * np.sin(gt), 0.5 * (ep - em)) * wcol / gsafe
    b2 = np.where(small, env * wcol * T, b2)
    return b1, b2


def _vp_residuals(tt: NDArray[np.float64], x: NDArray[np.float64], w: NDArray[np.float64],
                  z: NDArray[np.float64], chunk: int = 256) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Residual sum of squares and coefficients (c, a, b) for every (w, zeta) pair (in chunks:
    the basis of every pair at once would be (pairs, samples, 3))."""
    if w.size > chunk:
        parts = [_vp_residuals(tt, x, w[i:i + chunk], z[i:i + chunk], chunk) for i in range(0, w.size, chunk)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    b1, b2 = free_basis(tt, w, z)
    basis = np.empty((w.size, tt.size, 3))
    basis[:, :, 0] = 1.0
    basis[:, :, 1] = b1
    basis[:, :, 2] = b2
    bt = basis.transpose(0, 2, 1)
    gram = bt @ basis + 1e-12 * np.eye(3)
    rhs = bt @ x
    coef = np.linalg.solve(gram, rhs[..., None])[..., 0]
    fit = basis @ coef[..., None]
    return np.sum((x[None, :] - fit[..., 0]) ** 2, axis=1), coef


def slowest_decay(omega_n: float, zeta: float) -> float:
    """Decay rate of the slowest part of the free response [1/s]: ``zeta w`` underdamped, the
    slow real pole ``w (zeta - sqrt(zeta^2 - 1))`` overdamped."""
    if zeta < 1:
        return zeta * omega_n
    return omega_n * (zeta - math.sqrt(zeta**2 - 1.0))


def fit_ringdown(t: ArrayLike, x: ArrayLike, noise: float, min_amplitude_ratio: float = 8.0) -> RingFit:
    """Fit the free response of a second-order mode after a valve stop, under- or overdamped.

    Valve closed, the actuator's mass on its oil column is ``x'' + 2 zeta w x' + w^2 (x - c) = 0``
    (eqs 3-6 linearised about the holding pressure: ``w^2 = k / m`` with the hydraulic stiffness
    ``k = beta (A_a^2 / V_a + A_b^2 / V_b)``). Its solution ``x = c + a b1(t) + b b2(t)``
    (:func:`free_basis`) covers the ring (zeta < 1) and the stop without a ring (zeta >= 1: two
    real poles, ``w = sqrt(p1 p2)``, ``zeta = (p1 + p2) / (2 w)``), so a heavily damped crane still
    gives a frequency: the slow pole ``k / c`` shows in the creep back to rest, the fast one
    ``c / m`` in how abruptly the motion ends. Fitted by variable projection: a grid over
    (w, zeta), refined; (c, a, b) by linear least squares at each point.

    :param t: times [s], starting where the response is free (the valve closed).
    :param x: positions [rad or m].
    :param noise: sensor noise std (:func:`noise_std`) [rad or m].
    :param min_amplitude_ratio: the response's excursion must exceed this many noise stds.
    :returns: the fit; ``ok`` False when the response is below the noise, first order (the fit
        runs to the edge of the search), decays before half an undamped period rises above the
        noise, or the model does not fit.
    """
    ta = np.asarray(t, dtype=float)
    xa = np.asarray(x, dtype=float)
    if ta.size < 20:
        return RingFit(math.nan, math.nan, 0.0, math.nan, False, "record too short")
    # 4 ms samples (13 per period at 120 rad/s) keep the grid affordable.
    step = max(1, int(round(0.004 / max(float(np.median(np.diff(ta))), 1e-6))))
    tt = ta[::step] - ta[0]
    xx = xa[::step]
    floor = max(noise, 1e-12)
    w_lo = max(OMEGA_RANGE[0], 2 * math.pi / (4 * max(tt[-1], 1e-3)))  # a quarter period inside
    w_grid = np.geomspace(w_lo, OMEGA_RANGE[1], 70)
    W, Z = np.meshgrid(w_grid, ZETA_GRID, indexing="ij")
    rss, _ = _vp_residuals(tt, xx, W.ravel(), Z.ravel())
    best = int(np.argmin(rss))
    w0, z0 = float(W.ravel()[best]), float(Z.ravel()[best])
    # Refine on a finer local grid (four times, halving the span; zeta in ratio, as the grid).
    span_w, span_z = 0.15, 0.2
    for _ in range(4):
        wf = np.clip(w0 * np.exp(np.linspace(-span_w, span_w, 15)), w_lo, OMEGA_RANGE[1])
        zf = np.clip(z0 * np.exp(np.linspace(-span_z, span_z, 15)), 0.002, ZETA_MAX)
        W2, Z2 = np.meshgrid(wf, zf, indexing="ij")
        rss2, coef2 = _vp_residuals(tt, xx, W2.ravel(), Z2.ravel())
        j = int(np.argmin(rss2))
        w0, z0 = float(W2.ravel()[j]), float(Z2.ravel()[j])
        c, a, b = (float(v) for v in coef2[j])
        res = math.sqrt(float(rss2[j]) / tt.size)
        span_w, span_z = span_w / 2, span_z / 2
    b1, b2 = free_basis(tt, np.array([w0]), np.array([z0]))
    amp = float(np.max(np.abs(a * b1[0] + b * b2[0])))
    out = dict(omega_n=w0, zeta=z0, amplitude=amp, residual=res, t0=float(ta[0]), offset=c, a=a, b=b)
    if amp < min_amplitude_ratio * floor:
        return RingFit(**{**out, "omega_n": math.nan}, ok=False,
                       reason=f"no response above the noise (amplitude {amp:.2g} < {min_amplitude_ratio:g} x noise {floor:.2g})")
    if z0 >= 0.999 * ZETA_MAX or w0 >= 0.999 * OMEGA_RANGE[1] or w0 <= 1.001 * w_lo:
        return RingFit(**{**out, "omega_n": math.nan}, ok=False,
                       reason=f"no second-order response (fit at the search edge: omega_n {w0:.3g}, zeta {z0:.2f})")
    # The response must stay above 3 x noise for half an undamped period (half a damped one
    # when it rings): else the mode's time scale is not in the record.
    visible = math.log(amp / (3 * floor)) / slowest_decay(w0, z0)
    half_period = math.pi / (w0 * math.sqrt(max(1 - z0**2, 0.51)))  # the damped one to zeta 0.7
    if visible < half_period:
        return RingFit(**{**out, "omega_n": math.nan}, ok=False,
                       reason=f"less than half a period above the noise ({visible:.2f} s < {half_period:.2f} s)")
    if res > 3 * floor + 0.15 * amp:
        return RingFit(**{**out, "omega_n": math.nan}, ok=False,
                       reason=f"not a second-order free response (residual {res:.2g} against amplitude {amp:.2g})")
    return RingFit(**out, ok=True)


def mode_share(t: ArrayLike, x_other: ArrayLike, fit: RingFit) -> float:
    """How much a coupled actuator moves in the fitted mode, relative to the fitted actuator:
    the excursion of the same free response (``fit``'s omega_n, zeta; own c, a, b by least
    squares) in ``x_other`` over ``fit.amplitude``. Above 1 the mode is mostly the other
    actuator's (the kinetic-energy share :func:`kbcrane_sim.mechanics.natural_frequencies` uses,
    with stroke as the proxy): main and knuckle share the arm's coupled modes (Table 1 gives one
    per actuator), and a stop of one rings the other's mode too."""
    if not fit.ok or fit.amplitude <= 0:
        return math.nan
    ta = np.asarray(t, dtype=float) - fit.t0
    xo = np.asarray(x_other, dtype=float)
    b1, b2 = free_basis(ta, np.array([fit.omega_n]), np.array([fit.zeta]))
    basis = np.stack([np.ones_like(ta), b1[0], b2[0]], axis=1)
    coef, *_ = np.linalg.lstsq(basis, xo, rcond=None)
    return float(np.max(np.abs(basis[:, 1:] @ coef[1:]))) / fit.amplitude


def free_response_start(t: ArrayLike, x: ArrayLike, t_stop: float, min_delay: float = 0.05,
                        max_delay: float = 1.5) -> int:
    """Index where the free response begins after the valve stop at ``t_stop``: the first
    turning point of the position (velocity zero crossing, on a 10 ms smoothed record) once the
    spool has had ``min_delay`` to close; the valve's own closing is not the plant's response."""
    ta = np.asarray(t, dtype=float)
    xa = np.asarray(x, dtype=float)
    i0 = int(np.searchsorted(ta, t_stop + min_delay))
    i1 = int(np.searchsorted(ta, t_stop + max_delay))
    if i1 - i0 < 5:
        return min(i0, max(ta.size - 1, 0))
    dt = float(np.median(np.diff(ta)))
    k = max(1, int(round(0.01 / max(dt, 1e-6))))
    xs = np.convolve(xa, np.ones(k) / k, mode="same")
    v = np.gradient(xs, ta)
    s0 = np.sign(v[i0])
    for i in range(i0 + 1, i1):
        if np.sign(v[i]) != s0 and s0 != 0:
            return i
    return i0

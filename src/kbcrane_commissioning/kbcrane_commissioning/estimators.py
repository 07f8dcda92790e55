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
- Natural frequency: the free response after a valve stop, ``x = c + exp(-zeta w t)(A cos wd t
  + B sin wd t)``, fitted by variable projection (grid over w, zeta; amplitudes by least squares).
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
    zeta: float  #: damping ratio
    amplitude: float  #: initial amplitude of the oscillation [rad or m]
    residual: float  #: RMS residual [rad or m]
    ok: bool
    reason: str = ""
    t0: float = 0.0  #: where the fit starts [s] (the model's t = 0)
    offset: float = 0.0
    a: float = 0.0
    b: float = 0.0

    def model(self, t: ArrayLike) -> NDArray[np.float64]:
        """The fitted response at times ``t`` [s] (absolute, as the record's)."""
        tt = np.asarray(t, dtype=float) - self.t0
        if not math.isfinite(self.omega_n):
            return np.full_like(tt, self.offset)
        wd = self.omega_n * math.sqrt(max(1.0 - self.zeta**2, 1e-9))
        env = np.exp(-self.zeta * self.omega_n * tt)
        return self.offset + env * (self.a * np.cos(wd * tt) + self.b * np.sin(wd * tt))


#: Natural-frequency search range [rad/s]: the paper's cranes are 1-5 rad/s (Table 1); stiff oil
#: columns of short cylinders reach tens.
OMEGA_RANGE = (0.3, 120.0)
ZETA_GRID = np.concatenate([np.linspace(0.01, 0.3, 30), np.linspace(0.32, 0.8, 25)])


def _vp_residuals(tt: NDArray[np.float64], x: NDArray[np.float64], w: NDArray[np.float64],
                  z: NDArray[np.float64], chunk: int = 256) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Residual sum of squares and coefficients (c, A, B) for every (w, zeta) pair (in chunks:
    the basis of every pair at once would be (pairs, samples, 3))."""
    if w.size > chunk:
        parts = [_vp_residuals(tt, x, w[i:i + chunk], z[i:i + chunk], chunk) for i in range(0, w.size, chunk)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    wd = w * np.sqrt(1 - z**2)
    env = np.exp(-(z * w)[:, None] * tt[None, :])
    basis = np.empty((w.size, tt.size, 3))
    basis[:, :, 0] = 1.0
    basis[:, :, 1] = env * np.cos(wd[:, None] * tt[None, :])
    basis[:, :, 2] = env * np.sin(wd[:, None] * tt[None, :])
    bt = basis.transpose(0, 2, 1)
    gram = bt @ basis + 1e-12 * np.eye(3)
    rhs = bt @ x
    coef = np.linalg.solve(gram, rhs[..., None])[..., 0]
    fit = basis @ coef[..., None]
    return np.sum((x[None, :] - fit[..., 0]) ** 2, axis=1), coef


def fit_ringdown(t: ArrayLike, x: ArrayLike, noise: float, min_amplitude_ratio: float = 8.0) -> RingFit:
    """Fit a damped oscillation to the free response after a valve stop.

    :param t: times [s], starting where the response is free (the valve closed).
    :param x: positions [rad or m].
    :param noise: sensor noise std (:func:`noise_std`) [rad or m].
    :param min_amplitude_ratio: the oscillation's amplitude must exceed this many noise stds.
    :returns: the fit; ``ok`` False when there is no ring to fit (overdamped, or below the noise),
        or when less than half a period rises above the noise.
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
    # Refine on a finer local grid (three times, halving the span).
    span_w, span_z = 0.15, 0.1
    for _ in range(3):
        wf = w0 * np.exp(np.linspace(-span_w, span_w, 15))
        zf = np.clip(z0 + np.linspace(-span_z, span_z, 15), 0.002, 0.95)
        W2, Z2 = np.meshgrid(wf, zf, indexing="ij")
        rss2, coef2 = _vp_residuals(tt, xx, W2.ravel(), Z2.ravel())
        j = int(np.argmin(rss2))
        w0, z0 = float(W2.ravel()[j]), float(Z2.ravel()[j])
        c, a, b = (float(v) for v in coef2[j])
        res = math.sqrt(float(rss2[j]) / tt.size)
        span_w, span_z = span_w / 2, span_z / 2
    amp = math.hypot(a, b)
    out = dict(omega_n=w0, zeta=z0, amplitude=amp, residual=res, t0=float(ta[0]), offset=c, a=a, b=b)
    if amp < min_amplitude_ratio * floor:
        return RingFit(**{**out, "omega_n": math.nan}, ok=False,
                       reason=f"no ring above the noise (amplitude {amp:.2g} < {min_amplitude_ratio:g} x noise {floor:.2g})")
    if z0 > 0.7:
        return RingFit(**{**out, "omega_n": math.nan}, ok=False, reason=f"no oscillation (damping ratio {z0:.2f})")
    # Time the envelope stays above 3 x noise must hold half a damped period.
    visible = math.log(amp / (3 * floor)) / (z0 * w0)
    half_period = math.pi / (w0 * math.sqrt(1 - z0**2))
    if visible < half_period:
        return RingFit(**{**out, "omega_n": math.nan}, ok=False,
                       reason=f"less than half a period above the noise ({visible:.2f} s < {half_period:.2f} s)")
    if res > 3 * floor + 0.15 * amp:
        return RingFit(**{**out, "omega_n": math.nan}, ok=False,
                       reason=f"not a damped oscillation (residual {res:.2g} against amplitude {amp:.2g})")
    return RingFit(**out, ok=True)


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

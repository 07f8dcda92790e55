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
  + w^2 (x - c) = -w^2 delta sign(x')`` (viscous and dry friction) under- or overdamped
  (:func:`fit_ringdown`), fitted by variable projection (grid over w, zeta; amplitudes and the
  friction offset by least squares). Whose mode a coupled ring is: :func:`energy_share`. Positions only: the hw node's CAN module
  reports no chamber pressures (the sim publishes ``effort``, the real crane's actuator_state
  need not), so nothing here relies on them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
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
    amplitude: float  #: largest excursion of the fitted response from where it ends [rad or m]
    residual: float  #: RMS residual [rad or m]
    ok: bool
    reason: str = ""
    t0: float = 0.0  #: where the fit starts [s] (the model's t = 0)
    offset: float = 0.0
    a: float = 0.0  #: coefficient of the first free-response basis function (:func:`free_basis`)
    b: float = 0.0  #: of the second
    friction: float = 0.0  #: coefficient of the dry-friction basis (:func:`friction_basis`) [rad or m]
    turns: tuple[float, ...] = ()  #: turning points, where dry friction reverses [s after t0]
    t_end: float = math.inf  #: where the fitted window ends (the motion stuck or the record ended) [s]

    def model(self, t: ArrayLike) -> NDArray[np.float64]:
        """The fitted response at times ``t`` [s] (absolute, as the record's)."""
        tt = np.asarray(t, dtype=float) - self.t0
        if not math.isfinite(self.omega_n):
            return np.full_like(tt, self.offset)
        basis = ring_basis(tt, np.array([self.omega_n]), np.array([self.zeta]), self.turns)[0]
        return basis @ np.array([self.offset, self.a, self.b, self.friction][:basis.shape[1]])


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
    T = tt[None, :]
    b1 = np.empty((w.size, tt.size))
    b2 = np.empty((w.size, tt.size))
    g2 = w**2 * (1.0 - z**2)
    g = np.sqrt(np.abs(g2))
    # Each row needs only its own functions (the transcendental calls are the fit's cost).
    under = g2 > 0
    if under.any():
        s, gu, wu = (z * w)[under][:, None], g[under][:, None], w[under][:, None]
        env = np.exp(-s * T)
        b1[under] = env * np.cos(gu * T)
        b2[under] = env * np.sin(gu * T) * wu / gu
    over = ~under
    if over.any():
        s, go, wo = (z * w)[over][:, None], g[over][:, None], w[over][:, None]
        # exp(-s t) cosh(g t) = (exp((g - s) t) + exp(-(g + s) t)) / 2, finite since g < s.
        ep = np.exp((go - s) * T)
        em = np.exp(-(go + s) * T)
        b1[over] = 0.5 * (ep + em)
        gt = go * T
        b2[over] = np.where(gt < 1e-6, np.exp(-s * T) * wo * T, 0.5 * (ep - em) * wo / np.where(go > 0, go, 1.0))
    return b1, b2


def friction_basis(tt: NDArray[np.float64], w: NDArray[np.float64], z: NDArray[np.float64],
                   turns: Sequence[float]) -> NDArray[np.float64]:
    """Response to dry friction that reverses at each turning point, per unit friction offset.

    Coulomb friction ``F`` against the motion adds ``-w^2 delta sign(x')`` (``delta = F / k``)
    to the mode's equation; ``sign(x')`` is constant between turning points and steps by 2 at
    each. Its response is the sum of the mode's step responses ``h(t - t_k)`` (``h = 1 - b1 -
    zeta b2`` of :func:`free_basis`), alternating in sign: linear in ``delta`` for a given
    (w, zeta), so it joins the variable projection as a fourth basis function. The constant
    part before the first turn is the offset's.
    :returns: (P, N).
    """
    out = np.zeros((w.size, tt.size))
    sign = 1.0
    for tk in turns:
        m = tt >= tk
        if m.any():
            c1, c2 = free_basis(tt[m] - tk, w, z)
            out[:, m] += sign * (1.0 - c1 - z[:, None] * c2)
        sign = -sign
    return out


def ring_basis(tt: NDArray[np.float64], w: NDArray[np.float64], z: NDArray[np.float64],
               turns: Sequence[float] = ()) -> NDArray[np.float64]:
    """(P, N, 3 or 4): constant, the two free solutions, and with ``turns`` the friction basis."""
    b1, b2 = free_basis(tt, w, z)
    cols = [np.ones_like(b1), b1, b2]
    if len(turns):
        cols.append(friction_basis(tt, w, z, turns))
    return np.stack(cols, axis=2)


def _vp_residuals(tt: NDArray[np.float64], x: NDArray[np.float64], w: NDArray[np.float64],
                  z: NDArray[np.float64], turns: Sequence[float] = (), chunk: int = 256
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Residual sum of squares and linear coefficients (c, a, b[, friction]) for every (w, zeta)
    pair (in chunks: the basis of every pair at once would be (pairs, samples, 4))."""
    if w.size > chunk:
        parts = [_vp_residuals(tt, x, w[i:i + chunk], z[i:i + chunk], turns, chunk) for i in range(0, w.size, chunk)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    basis = ring_basis(tt, w, z, turns)
    nb = basis.shape[2]
    bt = basis.transpose(0, 2, 1)
    gram = bt @ basis + 1e-12 * np.eye(nb)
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


def smooth(t: ArrayLike, x: ArrayLike, width: float = 0.01) -> NDArray[np.float64]:
    """Moving average over ``width`` [s] (the ends, where the window is cut, left raw)."""
    ta = np.asarray(t, dtype=float)
    xa = np.asarray(x, dtype=float)
    k = max(1, int(round(width / max(float(np.median(np.diff(ta))) if ta.size > 1 else 1.0, 1e-6))))
    if k < 2 or xa.size <= k:
        return xa.copy()
    xs = np.convolve(xa, np.ones(k) / k, mode="same")
    h = k // 2
    xs[:h] = xa[:h]
    xs[xa.size - h:] = xa[xa.size - h:]
    return xs


def turning_points(x: ArrayLike, threshold: float) -> list[int]:
    """Indices of the turning points of a (smoothed) record: extremes that the record then
    leaves the other way by more than ``threshold`` (hysteresis, so noise makes none)."""
    xs = np.asarray(x, dtype=float)
    turns: list[int] = []
    d = 0
    ext = 0
    for j in range(1, xs.size):
        if d == 0:
            if abs(xs[j] - xs[0]) > threshold:
                d = 1 if xs[j] > xs[0] else -1
                ext = int(np.argmax(xs[:j + 1]) if d > 0 else np.argmin(xs[:j + 1]))
        elif d * (xs[j] - xs[ext]) >= 0:
            ext = j
        elif d * (xs[ext] - xs[j]) > threshold:
            turns.append(ext)
            d = -d
            ext = j
    return turns


def _vp_fit(tt: NDArray[np.float64], xx: NDArray[np.float64], w_lo: float, turns: Sequence[float],
            w_hi: float = OMEGA_RANGE[1], points: int = 70) -> tuple[float, float, list[float], float]:
    """Best (omega_n, zeta, linear coefficients, residual sum of squares) over the grid
    (``points`` frequencies from ``w_lo`` to ``w_hi``, every :data:`ZETA_GRID` damping), refined."""
    w_grid = np.geomspace(w_lo, w_hi, points)
    W, Z = np.meshgrid(w_grid, ZETA_GRID, indexing="ij")
    # The coarse grid on every 2nd or 3rd sample (8-12 ms, at most 400 of them, 4 or more per
    # period at the top frequency): its job is only the basin.
    k = int(min(3, max(2, math.ceil(tt.size / 400))))
    rss, _ = _vp_residuals(tt[::k], xx[::k], W.ravel(), Z.ravel(), turns)
    best = int(np.argmin(rss))
    w0, z0 = float(W.ravel()[best]), float(Z.ravel()[best])
    # Refine on a finer local grid (four times, halving the span; zeta in ratio, as the grid).
    span_w, span_z = 0.15, 0.2
    for _ in range(4):
        wf = np.clip(w0 * np.exp(np.linspace(-span_w, span_w, 15)), w_lo, OMEGA_RANGE[1])
        zf = np.clip(z0 * np.exp(np.linspace(-span_z, span_z, 15)), 0.002, ZETA_MAX)
        W2, Z2 = np.meshgrid(wf, zf, indexing="ij")
        rss2, coef2 = _vp_residuals(tt, xx, W2.ravel(), Z2.ravel(), turns)
        j = int(np.argmin(rss2))
        w0, z0 = float(W2.ravel()[j]), float(Z2.ravel()[j])
        coef = [float(v) for v in coef2[j]]
        rss_min = float(rss2[j])
        span_w, span_z = span_w / 2, span_z / 2
    return w0, z0, coef, rss_min


def _best_model(ta: NDArray[np.float64], xs: NDArray[np.float64], tt: NDArray[np.float64],
                xx: NDArray[np.float64], n_raw: int, threshold: float, floor: float, coulomb: bool,
                viscous: tuple[float, float, list[float], float] | None = None
                ) -> tuple[float, float, list[float], float, tuple[float, ...]]:
    """The viscous fit of the window ``tt`` (the first ``n_raw`` raw samples, smoothed ``xs``;
    ``viscous`` when already fitted), or with dry friction where the record turns and the
    friction term earns its coefficient."""
    w_lo = max(OMEGA_RANGE[0], 2 * math.pi / (4 * max(float(tt[-1]), 1e-3)))  # a quarter period inside
    w0, z0, coef, rss = viscous if viscous is not None else _vp_fit(tt, xx, w_lo, ())
    turn_idx = turning_points(xs[:n_raw], threshold) if coulomb else []
    if not turn_idx:
        return w0, z0, coef, rss, ()
    turns = tuple(float(ta[j] - ta[0]) for j in turn_idx)
    # Friction moves the frequency far less than the damping: search +-40 % about the viscous
    # fit's (the costly basis, one step response per turn, on a fifth of the grid).
    lo, hi = max(w_lo, w0 / 1.4), min(OMEGA_RANGE[1], w0 * 1.4)
    if not lo < hi:
        return w0, z0, coef, rss, ()
    fw, fz, fc, frss = _vp_fit(tt, xx, lo, turns, hi, 15)
    # It must lower the residual by more than an extra coefficient buys from noise alone.
    if rss - frss > 25.0 * floor**2 and lo * 1.001 < fw < hi * 0.999:
        return fw, fz, fc, frss, turns
    return w0, z0, coef, rss, ()


def fit_ringdown(t: ArrayLike, x: ArrayLike, noise: float, min_amplitude_ratio: float = 8.0,
                 coulomb: bool = True) -> RingFit:
    """Fit the free response of a second-order mode after a valve stop, under- or overdamped,
    with dry friction.

    Valve closed, the actuator's mass on its oil column is ``x'' + 2 zeta w x' + w^2 (x - c) =
    -w^2 delta sign(x')`` (eqs 3-6 linearised about the holding pressure: ``w^2 = k / m`` with
    the hydraulic stiffness ``k = beta (A_a^2 / V_a + A_b^2 / V_b)``; ``delta = F_c / k`` the
    Coulomb friction's offset). The solution is ``x = c + a b1(t) + b b2(t) + delta g(t)``
    (:func:`free_basis`, :func:`friction_basis` with the record's turning points); under- or
    overdamped, so a heavily damped crane still gives a frequency (the slow pole ``k / c``
    shows in the creep back to rest, the fast one ``c / m`` in how abruptly the motion ends).
    Dry friction is why it is there: the seals' and the slew bearing's friction band
    ``+-delta`` is a good part of a ring's amplitude, and a viscous-only model fitted to such a
    ring is biased either way (an exponential envelope bent to the friction's linear decay, an
    offset that jumps at each turn; figures in bench/results.md). Stiction ends the
    motion at a turning point where the model would carry on, so the fit ends where the
    record comes to rest. Fitted by variable projection: a grid over (w, zeta), refined; the
    linear coefficients by least squares at each point.

    :param t: times [s], starting where the response is free (the valve closed).
    :param x: positions [rad or m].
    :param noise: sensor noise std (:func:`noise_std`) [rad or m].
    :param min_amplitude_ratio: the response's excursion must exceed this many noise stds.
    :param coulomb: fit the dry-friction term (False: the viscous-only model).
    :returns: the fit; ``ok`` False when the response is below the noise, first order (the fit
        runs to the edge of the search), decays before half an undamped period rises above the
        noise, or the model does not fit.
    """
    ta = np.asarray(t, dtype=float)
    xa = np.asarray(x, dtype=float)
    if ta.size < 20:
        return RingFit(math.nan, math.nan, 0.0, math.nan, False, "record too short")
    floor = max(noise, 1e-12)
    xs = smooth(ta, xa)
    # 4 ms samples (13 per period at 120 rad/s) keep the grid affordable.
    step = max(1, int(round(0.004 / max(float(np.median(np.diff(ta))), 1e-6))))
    tt = ta[::step] - ta[0]
    xx = xa[::step]
    threshold = 4.0 * floor
    # Where the motion ends: the last sample farther than the threshold from the final rest.
    rest = float(np.median(xs[-max(5, xs.size // 20):]))
    far = np.nonzero(np.abs(xs - rest) > threshold)[0]
    cut = int(far[-1]) + 1 if far.size else xa.size
    n_cut = (cut + step - 1) // step
    w_lo = max(OMEGA_RANGE[0], 2 * math.pi / (4 * max(float(tt[-1]), 1e-3)))  # a quarter period inside
    viscous = _vp_fit(tt, xx, w_lo, ())
    best = None
    if math.sqrt(viscous[3] / tt.size) <= 2.0 * floor:
        best = (*viscous, ())  # the viscous mode explains the whole record to the noise
        j_end = xa.size
    elif n_cut >= 20 and n_cut < 0.9 * tt.size:
        # Stiction can end the motion where the model would carry on (at a turning point):
        # fit up to the end of the motion; if that fit, carried on, leaves the still tail, the
        # motion stuck and the window stays cut; else the tail is the mode's own rest.
        best = _best_model(ta, xs, tt[:n_cut], xx[:n_cut], cut, threshold, floor, coulomb)
        tail = ring_basis(tt[n_cut:], np.array([best[0]]), np.array([best[1]]), best[4])[0] @ np.array(best[2])
        if np.max(np.abs(tail - xs[::step][n_cut:])) <= 2.0 * threshold:
            best = None
        else:
            tt, xx, j_end = tt[:n_cut], xx[:n_cut], cut
    if best is None:
        j_end = xa.size
        best = _best_model(ta, xs, tt, xx, xa.size, threshold, floor, coulomb, viscous)
    w0, z0, coef, rss_min, turns = best
    w_lo = max(OMEGA_RANGE[0], 2 * math.pi / (4 * max(float(tt[-1]), 1e-3)))  # as _best_model's
    res = math.sqrt(rss_min / tt.size)
    c, a, b = coef[:3]
    fr = coef[3] if len(coef) > 3 else 0.0
    model = ring_basis(tt, np.array([w0]), np.array([z0]), turns)[0] @ np.array(coef)
    amp = float(np.max(np.abs(model - model[-1])))
    out = dict(omega_n=w0, zeta=z0, amplitude=amp, residual=res, t0=float(ta[0]), offset=c, a=a, b=b,
               friction=fr, turns=turns, t_end=float(ta[j_end - 1]))
    if amp < min_amplitude_ratio * floor:
        return RingFit(**{**out, "omega_n": math.nan}, ok=False,
                       reason=f"no response above the noise (amplitude {amp:.2g} < {min_amplitude_ratio:g} x noise {floor:.2g})")
    if z0 >= 0.999 * ZETA_MAX or w0 >= 0.999 * OMEGA_RANGE[1] or w0 <= 1.001 * w_lo:
        return RingFit(**{**out, "omega_n": math.nan}, ok=False,
                       reason=f"no second-order response (fit at the search edge: omega_n {w0:.3g}, zeta {z0:.2f})")
    if z0 > 1.0:
        # Overdamped: both real poles must show (x = c + A_s exp(-p_s t) + A_f exp(-p_f t)); a
        # first-order creep fits any fast pole with a part below the noise.
        g = w0 * math.sqrt(z0**2 - 1.0)
        part = min(abs(a / 2 + b * w0 / (2 * g)), abs(a / 2 - b * w0 / (2 * g)))
        if part < min_amplitude_ratio * floor:
            return RingFit(**{**out, "omega_n": math.nan}, ok=False,
                           reason=f"first order, no second pole above the noise (its part {part:.2g})")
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
    """How far a coupled actuator strokes in the fitted mode, relative to the fitted actuator:
    the excursion of the same response (``fit``'s omega_n, zeta and turning points; own linear
    coefficients by least squares) in ``x_other`` over ``fit.amplitude``, within the fitted
    window. Main and knuckle share the arm's coupled modes (Table 1 gives one per actuator), and
    a stop of one rings the other's mode too; :func:`energy_share` says whose mode it is."""
    if not fit.ok or fit.amplitude <= 0:
        return math.nan
    ta = np.asarray(t, dtype=float)
    keep = ta <= fit.t_end
    tt = ta[keep] - fit.t0
    xo = np.asarray(x_other, dtype=float)[keep]
    if tt.size < 3:
        return math.nan
    basis = ring_basis(tt, np.array([fit.omega_n]), np.array([fit.zeta]), fit.turns)[0]
    coef, *_ = np.linalg.lstsq(basis, xo, rcond=None)
    m = basis @ coef
    return float(np.max(np.abs(m - m[-1]))) / fit.amplitude


def energy_share(stroke_ratio: float, stiffness_ratio: float = 1.0) -> float:
    """Share of a coupled mode's energy in the other actuator, from its stroke relative to the
    fitted one's (:func:`mode_share`) and the hydraulic stiffness ratio ``k_other / k_own``.

    The hydraulic springs act on each cylinder alone (K diagonal in actuator space), so in a
    mode ``K phi = w^2 M phi`` the kinetic-energy share ``phi_i (M phi)_i`` of actuator ``i``
    that :func:`kbcrane_sim.mechanics.natural_frequencies` assigns modes by equals its spring's
    share ``k_i phi_i^2 / sum_j k_j phi_j^2``; no mass matrix needed. Above 0.5 the mode is the
    other actuator's.
    """
    e = stiffness_ratio * stroke_ratio**2
    return e / (1.0 + e) if math.isfinite(e) else math.nan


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

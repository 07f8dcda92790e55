"""The estimators on synthetic records with known answers (seeded noise)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kbcrane_commissioning.estimators import energy_share, fit_deadband, fit_ringdown, mode_share, noise_std, slope


def test_noise_std_ignores_the_trend() -> None:
    rng = np.random.default_rng(0)
    x = 1.5 + 1e-3 * np.arange(2000) / 1000 + rng.normal(0, 5e-6, 2000)
    assert noise_std(x) == pytest.approx(5e-6, rel=0.1)


def test_slope_of_a_ramp() -> None:
    t = np.linspace(0, 2, 2001)
    assert slope(t, 0.03 * t + 1.2) == pytest.approx(0.03)


@pytest.mark.parametrize(("edge", "gain", "sign"), [(0.23, 0.042, 1), (0.31, 0.068, -1)])
def test_fit_deadband_finds_the_zero_crossing(edge: float, gain: float, sign: int) -> None:
    u = np.array([0.3, 0.45, 0.6, 0.8, 1.0])
    rng = np.random.default_rng(1)
    v = gain * (u - edge) * (1 + rng.normal(0, 0.005, u.size))
    fit = fit_deadband(u, v)
    assert fit.edge == pytest.approx(edge, abs=0.005)
    assert fit.gain == pytest.approx(gain, rel=0.02)
    del sign


def test_fit_deadband_refuses_a_wrong_sign() -> None:
    with pytest.raises(ValueError, match="does not grow"):
        fit_deadband([0.4, 0.6, 0.8], [0.03, 0.02, 0.01])
    with pytest.raises(ValueError, match="two or more"):
        fit_deadband([0.5], [0.01])


@pytest.mark.parametrize(("w", "zeta"), [(1.0, 0.05), (3.7, 0.3), (14.0, 0.25), (45.0, 0.1)])
def test_fit_ringdown_recovers_frequency_and_damping(w: float, zeta: float) -> None:
    rng = np.random.default_rng(2)
    t = np.arange(0, max(3.0, 12.0 / w), 0.001)
    wd = w * math.sqrt(1 - zeta**2)
    x = 1.4 + 2e-3 * np.exp(-zeta * w * t) * np.cos(wd * t + 0.4) + rng.normal(0, 5e-6, t.size)
    fit = fit_ringdown(t, x, 5e-6)
    assert fit.ok, fit.reason
    assert fit.omega_n == pytest.approx(w, rel=0.02)
    assert fit.zeta == pytest.approx(zeta, abs=0.02)


def test_fit_ringdown_says_when_there_is_no_ring() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0, 3.0, 0.001)
    flat = 1.4 + rng.normal(0, 5e-6, t.size)
    assert not fit_ringdown(t, flat, 5e-6).ok
    creep = 1.4 + 1e-3 * np.exp(-t / 0.05) + rng.normal(0, 5e-6, t.size)  # first order: no oscillation
    fit = fit_ringdown(t, creep, 5e-6)
    assert not fit.ok and math.isnan(fit.omega_n)


def _free(t: np.ndarray, w: float, zeta: float, x0: float, v0: float) -> np.ndarray:
    """Exact free response of x'' + 2 zeta w x' + w^2 x = 0 from (x0, v0) (poles, any zeta != 1)."""
    p = np.roots([1.0, 2 * zeta * w, w**2]).astype(complex)
    c = np.linalg.solve(np.array([[1, 1], [p[0], p[1]]]), np.array([x0, v0], dtype=complex))
    return np.real(c[0] * np.exp(p[0] * t) + c[1] * np.exp(p[1] * t))


@pytest.mark.parametrize(("w", "zeta"), [(9.5, 0.75), (20.0, 0.9), (30.0, 1.3), (15.0, 2.0), (40.0, 3.0)])
def test_fit_ringdown_covers_heavy_and_overdamped_stops(w: float, zeta: float) -> None:
    """A stop at speed (x0 = 0, v0 = 0.05 m/s) without a ring: the two real poles give omega_n."""
    rng = np.random.default_rng(5)
    t = np.arange(0, 1.5, 0.001)
    x = 1.3 + _free(t, w, zeta, 0.0, 0.05) + rng.normal(0, 5e-6, t.size)
    fit = fit_ringdown(t, x, 5e-6)
    assert fit.ok, fit.reason
    assert fit.omega_n == pytest.approx(w, rel=0.05)
    assert fit.zeta == pytest.approx(zeta, rel=0.05)
    assert np.sqrt(np.mean((fit.model(t) - x) ** 2)) < 2e-5


def test_mode_share_tells_whose_mode_it_is() -> None:
    rng = np.random.default_rng(6)
    t = np.arange(0, 2.0, 0.001)
    mode = _free(t, 9.0, 0.2, 1e-3, 0.0)
    own = 1.3 + 0.45 * mode + rng.normal(0, 5e-6, t.size)  # this actuator moves less in the mode
    other = 1.5 + mode + rng.normal(0, 5e-6, t.size)
    fit = fit_ringdown(t, own, 5e-6)
    assert fit.ok and fit.omega_n == pytest.approx(9.0, rel=0.02)
    assert mode_share(t, other, fit) == pytest.approx(1 / 0.45, rel=0.05)
    assert mode_share(t, 1.5 + rng.normal(0, 5e-6, t.size), fit) < 0.05


def _dry_friction_ring(w: float, zeta: float, delta: float, stick: float, x0: float, t_end: float,
                       dt: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """x'' + 2 zeta w x' + w^2 x = -w^2 delta sign(x'), released from rest at x0; it sticks where
    the velocity turns with the spring's pull within the stiction band (|x| <= stick). Sampled
    at 1 ms."""
    x, v, stuck = x0, 0.0, False
    ts, xs = [], []
    every = int(round(1e-3 / dt))
    for k in range(int(t_end / dt)):
        if not stuck:
            s = np.sign(v) if v != 0 else -np.sign(x)
            a = -2 * zeta * w * v - w**2 * x - w**2 * delta * s
            v_new = v + a * dt
            if v != 0 and np.sign(v_new) != np.sign(v) and abs(x) <= stick:
                v_new, stuck = 0.0, True
            x += v_new * dt
            v = v_new
        if k % every == 0:
            ts.append(k * dt)
            xs.append(x)
    return np.asarray(ts), np.asarray(xs)


@pytest.mark.slow  # two fits of a 3 s record: 1-2 s on the shared machine
def test_fit_ringdown_sees_through_dry_friction() -> None:
    """A slew-like ring whose Coulomb band is a tenth of its amplitude and which sticks at a turn
    (2.7 s): the viscous-only model is biased, the fit with the friction term is not."""
    rng = np.random.default_rng(7)
    t, x = _dry_friction_ring(w=3.5, zeta=0.1, delta=3e-3, stick=4e-3, x0=0.03, t_end=3.2)
    assert np.ptp(x[t > 2.8]) == 0.0  # it stuck before the record ends
    x = 0.5 + x + rng.normal(0, 1e-4, t.size)
    viscous = fit_ringdown(t, x, 1e-4, coulomb=False)
    fit = fit_ringdown(t, x, 1e-4)
    assert fit.ok, fit.reason
    assert len(fit.turns) >= 1 and fit.t_end < 2.8  # the still tail left out
    assert fit.omega_n == pytest.approx(3.5, rel=0.01)
    assert fit.zeta == pytest.approx(0.1, abs=0.02)
    assert abs(viscous.omega_n / 3.5 - 1) > 0.03, viscous  # what the friction term is for


def test_energy_share_weighs_the_stroke_by_the_stiffness() -> None:
    assert energy_share(1.0) == pytest.approx(0.5)
    assert energy_share(0.5, 1.0) == pytest.approx(0.2)
    # The knuckle strokes 1.3 x the main in the low mode, but the main's column is 1.8 x as
    # stiff: the main holds 1.8 / (1.8 + 1.69) of the energy, the mode is the main's.
    assert energy_share(1 / 1.3, 1.8) == pytest.approx(1.8 / (1.8 + 1.69), rel=1e-6)
    assert energy_share(1 / 1.3, 1.8) > 0.5 > energy_share(1 / 1.3, 1.0)

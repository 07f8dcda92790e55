"""Eq 30 against hand-computed cases, and the block accumulator against the whole-series form."""

from __future__ import annotations

import numpy as np
import pytest

from kbcrane_control.deadband import TABLE5_U_MINUS, TABLE5_U_PLUS, compensate
from kbcrane_control.tuning.objective import C1, C2, ObjectiveAccumulator, objective, objective_terms


def test_normalization_vectors_are_the_papers() -> None:
    assert C1 == (1.0, 1.0, 1.0)  # [1/rad, 1/m, 1/m]
    assert C2 == (1.0, 1.0, 1.0)  # [s, s, s]


def test_objective_hand_computed() -> None:
    dt = 0.5
    # Four samples of three actuators.
    e = np.array([
        [1.0, 0.0, 3.0],
        [-1.0, 0.0, 4.0],
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
    ])
    u = np.array([
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.5],
        [1.0, 0.0, 1.0],
        [1.0, 0.0, 1.5],
    ])
    # RMS(e): 1; 0; sqrt((9 + 16) / 4) = 2.5
    # du/dt: [2, 0, 0] -> RMS sqrt(4 / 3); [0, 0, 0] -> 0; [1, 1, 1] -> 1
    t = objective_terms(e, u, dt)
    np.testing.assert_allclose(t.rms_e, [1.0, 0.0, 2.5])
    np.testing.assert_allclose(t.rms_du, [np.sqrt(4.0 / 3.0), 0.0, 1.0])
    expected = 1.0 + np.sqrt(4.0 / 3.0) + 0.0 + 2.5 + 1.0
    assert objective(e, u, dt) == pytest.approx(expected)
    # weights: C1 = (2, 0, 0), C2 = (0, 0, 10): 2 * 1 + 10 * 1
    assert objective(e, u, dt, c1=(2.0, 0.0, 0.0), c2=(0.0, 0.0, 10.0)) == pytest.approx(12.0)


def test_objective_batched_over_copies() -> None:
    rng = np.random.default_rng(0)
    e = rng.normal(size=(200, 4, 3))
    u = rng.normal(size=(200, 4, 3))
    f = objective(e, u, 1e-3)
    assert f.shape == (4,)
    for k in range(4):
        assert f[k] == pytest.approx(objective(e[:, k], u[:, k], 1e-3))


def test_du_by_first_differences_at_the_step() -> None:
    # A ramp of slope 0.2 /s sampled at 1 ms: du/dt = 0.2 exactly, whatever the length.
    t = np.arange(1001) * 1e-3
    u = np.stack([0.2 * t, -0.2 * t, np.zeros_like(t)], axis=1)
    terms = objective_terms(np.zeros_like(u), u, 1e-3)
    np.testing.assert_allclose(terms.rms_du, [0.2, 0.2, 0.0], rtol=1e-9)


def test_accumulator_equals_whole_series() -> None:
    rng = np.random.default_rng(1)
    e = rng.normal(size=(1000, 5, 3))
    u = rng.normal(size=(1000, 5, 3))
    acc = ObjectiveAccumulator((5, 3), 1e-3)
    for lo, hi in [(0, 1), (1, 7), (7, 7), (7, 500), (500, 1000)]:  # uneven, one empty, one single
        acc.add(e[lo:hi], u[lo:hi])
    assert acc.samples == 1000
    ref = objective_terms(e, u, 1e-3)
    got = acc.terms()
    np.testing.assert_allclose(got.rms_e, ref.rms_e, rtol=1e-12)
    np.testing.assert_allclose(got.rms_du, ref.rms_du, rtol=1e-12)
    np.testing.assert_allclose(got.total, ref.total, rtol=1e-12)


def test_compensated_u_would_count_deadband_crossings() -> None:
    """Why eq 30 takes u_raw (eq 29) and not the eq 34 output: a smooth u_raw through zero has
    a small RMS(du/dt); the compensated signal jumps by ~u+ - u- in one 1 ms step at each
    crossing of the small deadband, and that one jump dominates the term."""
    t = np.arange(2001) * 1e-3
    u_raw = np.repeat((0.1 * (t - 1.0))[:, None], 3, axis=1)  # -0.1 .. 0.1 over 2 s
    u_hat = compensate(u_raw, TABLE5_U_PLUS, TABLE5_U_MINUS)
    e = np.zeros_like(u_raw)
    raw = objective_terms(e, u_raw, 1e-3).rms_du
    hat = objective_terms(e, u_hat, 1e-3).rms_du
    np.testing.assert_allclose(raw, 0.1, rtol=1e-9)
    assert np.all(hat > 50 * raw)


@pytest.mark.parametrize(
    ("e", "u", "dt"),
    [
        (np.zeros((1, 3)), np.zeros((1, 3)), 1e-3),  # one sample: no difference
        (np.zeros((5, 3)), np.zeros((5, 2)), 1e-3),  # shapes differ
        (np.zeros((5, 3)), np.zeros((5, 3)), 0.0),  # dt
    ],
)
def test_objective_rejects_bad_input(e: np.ndarray, u: np.ndarray, dt: float) -> None:
    with pytest.raises(ValueError):
        objective(e, u, dt)


def test_accumulator_rejects_bad_input() -> None:
    acc = ObjectiveAccumulator((2, 3), 1e-3)
    with pytest.raises(ValueError):
        acc.add(np.zeros((4, 3)), np.zeros((4, 3)))
    acc.add(np.zeros((1, 2, 3)), np.zeros((1, 2, 3)))
    with pytest.raises(ValueError):
        acc.terms()
    with pytest.raises(ValueError):
        ObjectiveAccumulator((3,), 0.0)

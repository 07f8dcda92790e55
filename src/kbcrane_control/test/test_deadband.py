"""Eq 34 on tables of values (Table 5), the small deadband u~, per-actuator switch-off."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kbcrane_control.deadband import (
    TABLE5_U_MINUS,
    TABLE5_U_PLUS,
    U_TILDE,
    compensate,
    validate_deadband,
)

UP = np.array(TABLE5_U_PLUS)
UM = np.array(TABLE5_U_MINUS)


def test_table5_values() -> None:
    assert TABLE5_U_PLUS == (0.23, 0.24, 0.21)
    assert TABLE5_U_MINUS == (-0.26, -0.22, -0.31)
    assert U_TILDE == 0.01


# u (slew, main, knuckle) -> u_hat by hand from eq 34 and Table 5.
EQ34_TABLE = [
    ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
    ([0.01, -0.01, 0.005], [0.0, 0.0, 0.0]),  # |u| <= u~: exactly closed
    ([1.0, 1.0, 1.0], [1.0, 1.0, 1.0]),
    ([-1.0, -1.0, -1.0], [-1.0, -1.0, -1.0]),
    ([0.5, 0.5, 0.5], [0.23 + 0.77 * 0.5, 0.24 + 0.76 * 0.5, 0.21 + 0.79 * 0.5]),
    ([-0.5, -0.5, -0.5], [-0.26 - 0.74 * 0.5, -0.22 - 0.78 * 0.5, -0.31 - 0.69 * 0.5]),
    ([0.8, -0.8, 0.02], [0.23 + 0.77 * 0.8, -0.22 - 0.78 * 0.8, 0.21 + 0.79 * 0.02]),
    ([0.011, -0.011, 2.0], [0.23 + 0.77 * 0.011, -0.22 - 0.78 * 0.011, 1.0]),  # clamped input
]


@pytest.mark.parametrize(("u", "expected"), EQ34_TABLE)
def test_eq34_table(u: list[float], expected: list[float]) -> None:
    np.testing.assert_allclose(compensate(np.array(u), UP, UM, U_TILDE), expected, atol=1e-12)


def test_zero_is_exact() -> None:
    out = compensate(np.array([0.0, 0.009, -0.0099]), UP, UM)
    assert np.all(out == 0.0)


def test_switch_off_per_actuator() -> None:
    u = np.array([0.5, -0.5, 0.005])
    out = compensate(u, UP, UM, U_TILDE, enabled=np.array([True, False, False]))
    np.testing.assert_allclose(out, [0.23 + 0.77 * 0.5, -0.5, 0.005])


def test_batch() -> None:
    u = np.array([[0.5, -0.5, 0.0], [-0.2, 0.3, 0.9]])
    out = compensate(u, UP, UM)
    assert out.shape == (2, 3)
    np.testing.assert_allclose(out[1], compensate(u[1], UP, UM))


@pytest.mark.parametrize(
    ("up", "um", "ut", "bad"),
    [([1.0, 0.2, 0.2], UM, 0.01, "deadband_out"), (UP, [0.1, -0.2, -0.2], 0.01, "deadband_in"),
     (UP, UM, -0.01, "u_tilde"), (UP, UM, float("nan"), "u_tilde")],
)
def test_validate(up: list[float], um: list[float], ut: float, bad: str) -> None:
    assert validate_deadband(UP, UM, 0.01) is None
    reason = validate_deadband(up, um, ut)
    assert reason is not None and bad in reason


@settings(max_examples=200, deadline=None)
@given(a=st.floats(-1.0, 1.0), b=st.floats(-1.0, 1.0))
def test_monotonic_and_in_range(a: float, b: float) -> None:
    lo, hi = min(a, b), max(a, b)
    out = compensate(np.array([[lo] * 3, [hi] * 3]), UP, UM)
    assert np.all(out >= -1.0) and np.all(out <= 1.0)
    assert np.all(out[1] >= out[0])
    # Outside the small deadband the sign is kept and |u_hat| >= the deadband edge.
    if hi > U_TILDE:
        assert np.all(out[1] >= UP)
    if lo < -U_TILDE:
        assert np.all(out[0] <= UM)

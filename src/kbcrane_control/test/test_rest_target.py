"""The options at planned rest (kbcrane_control.rest_target): the counterbalance spring-back
aimed past, and the in-position window."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from kbcrane_control.rest_target import VALVE_OPEN, rest_target

X_REF = 1.5
R_IN, R_OUT, W = 0.0015, 0.001, 0.002


def test_a_moving_reference_is_taken_as_it_is() -> None:
    for u_prev in (-0.3, 0.0, 0.3):
        for x in (X_REF - 0.001, X_REF + 0.001):
            assert rest_target(X_REF, 0.01, x, u_prev, R_IN, R_OUT, W) == X_REF
            assert rest_target(X_REF, -1e-9, x, u_prev, R_IN, R_OUT, W) == X_REF


def test_at_rest_a_valve_open_in_aims_past_the_spring_back() -> None:
    """Open moving in (lowering the main): eq 29 aims rebound_in below the reference, also
    inside the window (the valve is already open, the spring-back is still to come)."""
    for x in (X_REF + 0.004, X_REF + 0.0005, X_REF - 0.0005):
        assert rest_target(X_REF, 0.0, x, -VALVE_OPEN, R_IN, R_OUT, W) == pytest.approx(X_REF - R_IN)
        assert rest_target(X_REF, 0.0, x, -0.3, R_IN, R_OUT, W) == pytest.approx(X_REF - R_IN)
    assert rest_target(X_REF, 0.0, X_REF, 0.3, R_IN, R_OUT, W) == pytest.approx(X_REF + R_OUT)


def test_a_spring_back_that_is_off_leaves_the_window() -> None:
    assert rest_target(X_REF, 0.0, X_REF + 0.001, -0.3, 0.0, R_OUT, W) == X_REF + 0.001  # in the window
    assert rest_target(X_REF, 0.0, X_REF + 0.003, -0.3, 0.0, R_OUT, W) == X_REF


def test_at_rest_a_closed_valve_stays_shut_inside_the_window() -> None:
    """Closed (|u| below VALVE_OPEN): inside the window eq 29 sees no error, outside it the
    reference as it is (the correction is larger than what one opening springs back)."""
    for u_prev in (0.0, -0.9 * VALVE_OPEN, 0.9 * VALVE_OPEN):
        assert rest_target(X_REF, 0.0, X_REF + 0.0019, u_prev, R_IN, R_OUT, W) == X_REF + 0.0019
        assert rest_target(X_REF, 0.0, X_REF - 0.0019, u_prev, R_IN, R_OUT, W) == X_REF - 0.0019
        assert rest_target(X_REF, 0.0, X_REF + 0.0021, u_prev, R_IN, R_OUT, W) == X_REF
        assert rest_target(X_REF, 0.0, X_REF - 0.0021, u_prev, R_IN, R_OUT, W) == X_REF


@given(st.floats(-2.0, 2.0), st.floats(-1.0, 1.0), st.floats(-2.0, 2.0), st.floats(-1.0, 1.0))
def test_every_option_off_is_the_reference(x_ref: float, ff: float, x: float, u_prev: float) -> None:
    assert rest_target(x_ref, ff, x, u_prev, 0.0, 0.0, 0.0) == x_ref

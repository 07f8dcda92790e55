"""The valve held open in the direction of motion (kbcrane_control.motion_hold)."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from kbcrane_control.motion_hold import held_input, hold_state, rate_limited

DT = 0.001


def test_the_hold_follows_the_reference_and_counts_down_after_it_stops() -> None:
    assert hold_state(0.0, 0.002, -0.01, 0.5, DT) == 0.5  # moving out: held, whatever e
    assert hold_state(0.3, -1e-9, 0.01, 0.5, DT) == -0.5  # the reference turned: held the other way at once
    h = 0.5
    for _ in range(499):  # the reference stands, the actuator still behind it (e > 0 moving out)
        h = hold_state(h, 0.0, 0.002, 0.5, DT)
    assert h == pytest.approx(0.001)
    assert hold_state(h, 0.0, 0.002, 0.5, DT) == 0.0  # 0.5 s after the stop: no longer held
    assert hold_state(0.0, 0.0, 0.002, 0.5, DT) == 0.0
    assert hold_state(-0.3, 0.0, -0.001, 0.5, DT) == pytest.approx(-0.299)


def test_the_hold_ends_once_the_actuator_reaches_the_standing_reference() -> None:
    assert hold_state(0.4, 0.0, 0.0, 0.5, DT) == 0.0
    assert hold_state(0.4, 0.0, -0.0001, 0.5, DT) == 0.0  # moving out, now ahead
    assert hold_state(-0.4, 0.0, 0.0001, 0.5, DT) == 0.0  # moving in, now ahead
    assert hold_state(0.4, 0.0001, -0.003, 0.5, DT) == 0.5  # still moving: held even ahead


def test_the_held_input_is_eq34s_line_never_below_the_edge() -> None:
    a, b, u_t = 0.25, 0.75, 0.01
    behind, ahead = 0.002, -0.002  # e out: x_ref - x
    assert held_input(0.2, 0.5, behind, u_t, a, b) == pytest.approx(a + b * 0.2)  # out: eq 34's line
    assert held_input(0.2, 0.5, ahead, u_t, a, b) == pytest.approx(a + b * 0.2)
    for u_raw in (0.005, 0.0, -0.3):  # behind: at least eq 34's least opening, so it arrives
        assert held_input(u_raw, 0.5, behind, u_t, a, b) == pytest.approx(a + b * u_t)
    assert held_input(0.005, 0.5, ahead, u_t, a, b) == pytest.approx(a + b * 0.005)  # no band
    for u_raw in (0.0, -0.3, -1.0):  # ahead and eq 29 the other way: on the edge, no flow meant
        assert held_input(u_raw, 0.5, ahead, u_t, a, b) == a
    a_m, b_m = -0.22, 0.78  # in: e < 0 is behind
    assert held_input(-0.2, -0.5, -0.002, u_t, a_m, b_m) == pytest.approx(a_m + b_m * -0.2)
    for u_raw in (-0.005, 0.3):
        assert held_input(u_raw, -0.5, -0.002, u_t, a_m, b_m) == pytest.approx(a_m - b_m * u_t)
    for u_raw in (0.0, 0.3, 1.0):
        assert held_input(u_raw, -0.5, 0.002, u_t, a_m, b_m) == a_m


@given(st.floats(-1, 1), st.floats(0.01, 0.5), st.floats(0.0, 0.4), st.floats(-0.05, 0.05), st.booleans())
def test_the_held_input_never_crosses_the_edge_and_rises_with_u_raw(u_raw: float, du: float, edge: float,
                                                                     e: float, out: bool) -> None:
    a, b, held = (edge, 1.0 - edge, 0.5) if out else (-edge, 1.0 - edge, -0.5)
    u = held_input(u_raw, held, e, 0.01, a, b)
    assert (u >= a) if out else (u <= a)
    assert held_input(u_raw + du, held, e, 0.01, a, b) >= u - 1e-12  # monotonic in u_raw: eq 34's line
    if e * held < 0.0 and u_raw * held <= 0.0:  # ahead, eq 29 the other way: exactly on the edge
        assert u == a
    if e * held > 0.0:  # behind: at least eq 34's least opening (a + b u~ out, a - b u~ in)
        assert (u >= a + b * 0.01 - 1e-12) if out else (u <= a - b * 0.01 + 1e-12)


@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(0, 0.5))
def test_the_rate_limit_moves_at_most_one_step(u: float, u_prev: float, step: float) -> None:
    out = rate_limited(u, u_prev, step)
    assert abs(out - u_prev) <= step + 1e-15
    assert out == u or abs(out - u_prev) == pytest.approx(step)
    assert rate_limited(u, u_prev, -1.0) == u  # off

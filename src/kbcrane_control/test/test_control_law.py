"""Eq 29 on tables of values, v_FF direction switching, clamping, batches (K, N)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kbcrane_base.limits import ActuatorLimits
from kbcrane_base.params_file import load_node_params
from kbcrane_control.control_law import (
    TABLE4_K_P,
    as_gain_matrix,
    control_law,
    feed_forward_gain,
    feed_forward_gains,
    hold_law,
)

KP = np.array(TABLE4_K_P)
# Table 2: v_max out / in [rad/s, m/s, m/s] -> v_FF = 1 / v_max.
VFF_OUT = 1.0 / np.array([0.1, 0.032, 0.036])
VFF_IN = 1.0 / np.array([0.1, 0.046, 0.047])


def test_feed_forward_from_crane_limits() -> None:
    limits = ActuatorLimits.from_params(load_node_params("kbcrane_control_node"))
    out, inn = feed_forward_gains(limits)
    np.testing.assert_allclose(out, VFF_OUT)
    np.testing.assert_allclose(inn, VFF_IN)


# x_ref, v_ref, x -> expected u_raw, computed by hand from eq 29 with Table 4 gains.
EQ29_TABLE = [
    # no error, no velocity
    ([0.0, 1.5, 1.4], [0.0, 0.0, 0.0], [0.0, 1.5, 1.4], [0.0, 0.0, 0.0]),
    # P only: e = (0.1, 0.01, -0.01)
    ([0.1, 1.51, 1.39], [0.0, 0.0, 0.0], [0.0, 1.5, 1.4], [0.468, 0.0472, -0.1971]),
    # FF only, extending at the derated top speed 0.8 * v_max_out -> u = 0.8
    ([0.0, 1.5, 1.4], [0.08, 0.0256, 0.0288], [0.0, 1.5, 1.4], [0.8, 0.8, 0.8]),
    # FF only, retracting at 0.8 * v_max_in -> u = -0.8 (the "in" ratio is used)
    ([0.0, 1.5, 1.4], [-0.08, -0.0368, -0.0376], [0.0, 1.5, 1.4], [-0.8, -0.8, -0.8]),
    # both: slew 0.05 rad/s + e 0.02 rad; main -0.023 m/s + e -0.002 m; knuckle 0.018 m/s + e 0.001 m
    ([0.02, 1.498, 1.401], [0.05, -0.023, 0.018], [0.0, 1.5, 1.4],
     [0.05 * 10 + 0.02 * 4.68, -0.023 / 0.046 - 0.002 * 4.72, 0.018 / 0.036 + 0.001 * 19.71]),
]


@pytest.mark.parametrize(("x_ref", "v_ref", "x", "expected"), EQ29_TABLE)
def test_eq29_table(x_ref: list[float], v_ref: list[float], x: list[float], expected: list[float]) -> None:
    u = control_law(np.array(x_ref), np.array(v_ref), np.array(x), KP, VFF_OUT, VFF_IN)
    np.testing.assert_allclose(u, expected, atol=1e-12)


@pytest.mark.parametrize(
    ("v_ref", "expected"),
    [(0.01, VFF_OUT[1]), (-0.01, VFF_IN[1]), (0.0, VFF_OUT[1]), (1e-12, VFF_OUT[1]), (-1e-12, VFF_IN[1])],
)
def test_feed_forward_direction_switch(v_ref: float, expected: float) -> None:
    assert feed_forward_gain(np.array(v_ref), VFF_OUT[1], VFF_IN[1]) == pytest.approx(expected)


def test_direction_is_that_of_v_ref_not_of_error() -> None:
    # v_ref extending while the error says retract: v_FF must still be the "out" ratio.
    u = control_law(np.array([1.49]), np.array([0.01]), np.array([1.5]), np.array([0.0]), VFF_OUT[1:2], VFF_IN[1:2])
    assert u[0] == pytest.approx(0.01 / 0.032)


@pytest.mark.parametrize(
    ("e", "expected"),
    [(1.0, 1.0), (-1.0, -1.0), (0.3, 1.0), (-0.3, -1.0), (0.2, 0.944), (-0.2, -0.944)],
)
def test_clamped_to_valve_range(e: float, expected: float) -> None:
    # main cylinder, k_p = 4.72 1/m: e = 0.2 m -> 0.944, beyond 0.2119 m the valve saturates.
    u = control_law(np.array([1.5 + e]), np.array([0.0]), np.array([1.5]), np.array([4.72]), VFF_OUT[1:2], VFF_IN[1:2])
    assert u[0] == pytest.approx(expected)


def test_hold_law_is_p_only() -> None:
    u = hold_law(np.array([0.1, 1.51, 1.39]), np.array([0.0, 1.5, 1.4]), KP)
    np.testing.assert_allclose(u, [0.468, 0.0472, -0.1971])
    assert hold_law(np.array([1.0]), np.array([0.0]), np.array([100.0]))[0] == 1.0


def test_batch_with_per_copy_gains() -> None:
    k = 5
    rng = np.random.default_rng(1)
    x_ref = rng.uniform(-0.05, 0.05, (k, 3)) + [0.0, 1.5, 1.4]
    v_ref = rng.uniform(-0.03, 0.03, (k, 3))
    x = np.broadcast_to([0.0, 1.5, 1.4], (k, 3))
    gains = rng.uniform(0.0, 30.0, (k, 3))
    batch = control_law(x_ref, v_ref, x, gains, VFF_OUT, VFF_IN)
    assert batch.shape == (k, 3)
    for i in range(k):
        np.testing.assert_allclose(batch[i], control_law(x_ref[i], v_ref[i], x[i], gains[i], VFF_OUT, VFF_IN))
    # One reference for all copies, K gain sets.
    shared = control_law(x_ref[0], v_ref[0], x[0], gains, VFF_OUT, VFF_IN)
    assert shared.shape == (k, 3)
    np.testing.assert_allclose(shared[2], control_law(x_ref[0], v_ref[0], x[0], gains[2], VFF_OUT, VFF_IN))


def test_out_argument_is_filled() -> None:
    out = np.empty(3)
    res = control_law(np.array([0.1, 1.51, 1.39]), np.zeros(3), np.array([0.0, 1.5, 1.4]), KP, VFF_OUT, VFF_IN, out=out)
    assert res is out
    np.testing.assert_allclose(out, [0.468, 0.0472, -0.1971])


def test_as_gain_matrix() -> None:
    assert as_gain_matrix(KP, 4, 3).shape == (4, 3)
    np.testing.assert_array_equal(as_gain_matrix(np.ones((2, 3)), 2, 3), np.ones((2, 3)))
    with pytest.raises(ValueError):
        as_gain_matrix(np.ones(2), 4, 3)


finite = st.floats(-10.0, 10.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(e=finite, v=st.floats(-0.2, 0.2), kp=st.floats(0.0, 100.0))
def test_properties_range_and_monotonic(e: float, v: float, kp: float) -> None:
    u = control_law(np.array([e]), np.array([v]), np.array([0.0]), np.array([kp]), VFF_OUT[1:2], VFF_IN[1:2])[0]
    assert -1.0 <= u <= 1.0
    # More error in the same direction never lowers u (eq 29 is monotonic in x_ref).
    u2 = control_law(np.array([e + 0.01]), np.array([v]), np.array([0.0]), np.array([kp]), VFF_OUT[1:2], VFF_IN[1:2])[0]
    assert u2 >= u - 1e-12

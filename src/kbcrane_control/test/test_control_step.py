"""The compiled eq 29 + eq 34 step (closed loop, tuner) equals the node's numpy implementation
(control_law + deadband.compensate) over random inputs: K copies with their own gains, both
signs, inside and outside the deadband, saturation, compensation on and off per actuator."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from kbcrane_control.control_law import control_law
from kbcrane_control.control_step import control_step, eq34
from kbcrane_control.deadband import compensate

N = 3


def _floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def cases(draw: st.DrawFn) -> dict[str, np.ndarray | float]:
    k = draw(st.integers(1, 6))
    # Errors from far inside the deadband (|u_raw| <= u~) to well beyond saturation.
    scale = draw(st.sampled_from([1e-4, 1e-2, 0.1, 1.0]))
    v_scale = draw(st.sampled_from([0.0, 1e-4, 1e-2, 0.2]))
    return {
        "x_ref": draw(arrays(np.float64, N, elements=_floats(-scale, scale))),
        "v_ref": draw(arrays(np.float64, N, elements=_floats(-v_scale, v_scale))),
        "x": draw(arrays(np.float64, (k, N), elements=_floats(-scale, scale))),
        "k_p": draw(arrays(np.float64, (k, N), elements=_floats(0.0, 200.0))),
        "v_ff_out": draw(arrays(np.float64, N, elements=_floats(1.0, 40.0))),
        "v_ff_in": draw(arrays(np.float64, N, elements=_floats(1.0, 40.0))),
        "u_plus": draw(arrays(np.float64, N, elements=_floats(0.0, 0.5))),
        "u_minus": draw(arrays(np.float64, N, elements=_floats(-0.5, 0.0))),
        "u_tilde": draw(_floats(0.0, 0.49)),
        "enabled": draw(arrays(np.bool_, N)),
    }


@settings(max_examples=300, deadline=None)
@given(cases())
def test_compiled_step_equals_control_law_and_compensate(c: dict) -> None:
    k = c["x"].shape[0]
    u_raw = control_law(c["x_ref"], c["v_ref"], c["x"], c["k_p"], c["v_ff_out"], c["v_ff_in"])
    u = compensate(u_raw, c["u_plus"], c["u_minus"], c["u_tilde"], c["enabled"])

    ff = c["v_ref"] * np.where(c["v_ref"] >= 0.0, c["v_ff_out"], c["v_ff_in"])
    e_out, ur_out, u_out = (np.full((k, N), np.nan) for _ in range(3))
    control_step(c["x_ref"], ff, c["x"], c["k_p"], eq34(c["u_plus"], c["u_minus"], c["u_tilde"], c["enabled"]),
                 e_out, ur_out, u_out)

    np.testing.assert_array_equal(e_out, c["x_ref"] - c["x"])
    np.testing.assert_array_equal(ur_out, u_raw)
    np.testing.assert_array_equal(u_out, u)


def test_the_cases_cover_every_region() -> None:
    """The regions the property must visit, by construction: saturated both ways, each line of
    eq 34, the small deadband, and a pass-through actuator."""
    x_ref = np.array([0.0, 0.0, 0.0])
    x = np.array([[-1.0, 0.005, -0.0001], [1.0, -0.005, 0.0001]])
    k_p = np.full((2, N), 20.0)
    c = eq34([0.2, 0.2, 0.2], [-0.3, -0.3, -0.3], 0.01, [True, True, False])
    e, ur, u = (np.empty((2, N)) for _ in range(3))
    control_step(x_ref, np.zeros(N), x, k_p, c, e, ur, u)
    np.testing.assert_array_equal(ur, [[1.0, -0.1, 0.002], [-1.0, 0.1, -0.002]])
    np.testing.assert_allclose(u, [[1.0, -0.3 + 0.7 * -0.1, 0.002], [-1.0, 0.2 + 0.8 * 0.1, -0.002]], rtol=1e-15)
    c_on = eq34([0.2] * 3, [-0.3] * 3, 0.01, True)
    control_step(x_ref, np.zeros(N), x, k_p, c_on, e, ur, u)
    assert u[0, 2] == 0.0 and u[1, 2] == 0.0  # |u_raw| = 0.002 <= u~


# -- the options beyond the paper (issue 17) ---------------------------------------------------
from kbcrane_control.control_step import Beyond, control_step_beyond  # noqa: E402
from kbcrane_control.deadband import compensate_beyond  # noqa: E402

#: Beyond's last fields off: rebound_in, rebound_out, rest_window, motion_hold, rate_step, retreat.
OFF_TAIL = (np.zeros(N), np.zeros(N), np.zeros(N), np.zeros(N), np.full(N, -1.0), np.ones(N))


@st.composite
def beyond_cases(draw: st.DrawFn) -> dict:
    c = draw(cases())
    c["x"] = c["x"][:1]
    c["k_p"] = c["k_p"][:1]
    c["band"] = draw(arrays(np.float64, N, elements=_floats(0.0, 0.3)))
    c["adapt"] = draw(arrays(np.float64, N, elements=st.sampled_from([0.0, 0.5, 5.0, 500.0])))
    c["adapt_max"] = draw(arrays(np.float64, N, elements=_floats(0.0, 0.1)))
    # A few cycles with the positions moving, so the adapted offsets carry over.
    c["moves"] = draw(arrays(np.float64, (4, N), elements=_floats(-0.05, 0.05)))
    return c


@settings(max_examples=60, deadline=None)
@given(beyond_cases())
def test_compiled_options_step_equals_the_numpy_twin(c: dict) -> None:
    """control_step_beyond (closed loop, compare_methods, tuner) and compensate_beyond (the
    node's Controller): the same valve inputs and the same adapted offsets, cycle after cycle."""
    coeffs = eq34(c["u_plus"], c["u_minus"], c["u_tilde"], c["enabled"])
    on = c["enabled"]
    o = Beyond(np.where(on, c["band"], 0.0), np.where(on, c["adapt"], 0.0), c["adapt_max"], 0.001, np.ones(N), *OFF_TAIL)
    d_c = np.zeros((1, N, 2))
    d_n = np.zeros((N, 2))
    e_out, ur_out, u_out = (np.full((1, N), np.nan) for _ in range(3))
    for move in c["moves"]:
        x = c["x"] + move
        u_raw = control_law(c["x_ref"], c["v_ref"], x[0], c["k_p"][0], c["v_ff_out"], c["v_ff_in"])
        u = compensate_beyond(u_raw, c["u_plus"], c["u_minus"], c["u_tilde"], c["band"], d_n, c["x_ref"] - x[0],
                              c["adapt"], c["adapt_max"], 0.001, on)
        ff = c["v_ref"] * np.where(c["v_ref"] >= 0.0, c["v_ff_out"], c["v_ff_in"])
        control_step_beyond(c["x_ref"], np.zeros(N), ff, x, c["k_p"], coeffs, o, d_c, np.full((1, N), np.nan),
                            np.zeros((1, N)), np.zeros((1, N)), e_out, ur_out, u_out)
        np.testing.assert_array_equal(ur_out[0], u_raw)
        np.testing.assert_array_equal(u_out[0], u)
        np.testing.assert_array_equal(d_c[0], d_n)


@settings(max_examples=40, deadline=None)
@given(cases())
def test_options_off_is_the_papers_step(c: dict) -> None:
    """Every option off: control_step_beyond is eq 29 + eq 34 bit for bit (the default)."""
    k = c["x"].shape[0]
    coeffs = eq34(c["u_plus"], c["u_minus"], c["u_tilde"], c["enabled"])
    ff = c["v_ref"] * np.where(c["v_ref"] >= 0.0, c["v_ff_out"], c["v_ff_in"])
    a = [np.full((k, N), np.nan) for _ in range(3)]
    b = [np.full((k, N), np.nan) for _ in range(3)]
    control_step(c["x_ref"], ff, c["x"], c["k_p"], coeffs, *a)
    off = Beyond(np.zeros(N), np.zeros(N), np.full(N, 0.05), 0.001, np.ones(N), *OFF_TAIL)
    control_step_beyond(c["x_ref"], np.zeros(N), ff, c["x"], c["k_p"], coeffs, off, np.zeros((k, N, 2)),
                        np.full((k, N), np.nan), np.zeros((k, N)), np.zeros((k, N)), *b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_smooth_band_is_continuous_and_adaptation_moves_the_edge() -> None:
    """The band ramps from 0 at u~ to eq 34's line at w (no jump); a persistent positive error
    on the "out" side raises u+ by gamma * e * dt per cycle, up to the bound."""
    up, um = np.array([0.2] * N), np.array([-0.3] * N)
    band, d = np.full(N, 0.1), np.zeros((N, 2))
    u = np.array([0.0101, 0.05, 0.1])
    out = compensate_beyond(u, up, um, 0.01, band, d, np.zeros(N), np.zeros(N), np.full(N, 0.05), 0.001)
    np.testing.assert_allclose(out, [(0.2 + 0.8 * 0.1) * 0.0001 / 0.09, (0.2 + 0.8 * 0.1) * 0.04 / 0.09, 0.2 + 0.8 * 0.1])
    assert out[0] < 1e-3  # just past u~: nearly closed, where eq 34 jumps to 0.2
    for _ in range(100):
        compensate_beyond(np.full(N, 0.5), up, um, 0.01, band, d, np.full(N, 0.1), np.full(N, 2.0), np.full(N, 0.05), 0.001)
    np.testing.assert_allclose(d[:, 0], 100 * 2.0 * 0.1 * 0.001)
    assert np.all(d[:, 1] == 0.0)  # the "in" side was not in use
    for _ in range(1000):
        compensate_beyond(np.full(N, 0.5), up, um, 0.01, band, d, np.full(N, 0.1), np.full(N, 2.0), np.full(N, 0.05), 0.001)
    np.testing.assert_allclose(d[:, 0], 0.05)  # bounded
    d[:] = 0.01
    d0 = d.copy()
    compensate_beyond(np.full(N, 1.0), up, um, 0.01, band, d, np.full(N, 0.1), np.full(N, 2.0), np.full(N, 0.05), 0.001)
    np.testing.assert_array_equal(d, d0)  # saturated: anti-windup


def _filter_step(alpha: np.ndarray, x: np.ndarray, ef: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One control_step_beyond cycle with only the error filter on (weights ``alpha``), at
    x_ref = 0, k_p = 1 and no feed-forward: returns (e_out, u_raw)."""
    o = Beyond(np.zeros(N), np.zeros(N), np.full(N, 0.05), 0.001, alpha, *OFF_TAIL)
    e, ur, u = (np.full((1, N), np.nan) for _ in range(3))
    control_step_beyond(np.zeros(N), np.zeros(N), np.zeros(N), x[None, :], np.ones((1, N)), eq34([0.2] * 3, [-0.3] * 3, 0.0),
                        o, np.zeros((1, N, 2)), ef, np.zeros((1, N)), np.zeros((1, N)), e, ur, u)
    return e[0], ur[0]


def test_error_filter_is_a_first_order_low_pass_of_the_error() -> None:
    """error_filter: the first error passes as it is; after it, ef += alpha (e - ef), so a step
    of the error reaches 1 - (1 - alpha)^n after n cycles; alpha = 1 (tau 0) is no filter."""
    from kbcrane_control.control_step import error_alpha

    alpha = error_alpha([0.01, 0.0, 0.05], 0.001)
    np.testing.assert_allclose(alpha, [1 / 11, 1.0, 1 / 51])
    ef = np.full((1, N), np.nan)
    e, ur = _filter_step(alpha, np.array([-0.001, -0.001, -0.001]), ef)
    np.testing.assert_array_equal(e, [0.001, 0.001, 0.001])  # the first sample, unfiltered
    step = np.array([-0.002, -0.002, -0.002])  # the error steps from 1 mm to 2 mm
    for n in range(1, 11):
        e, ur = _filter_step(alpha, step, ef)
        np.testing.assert_allclose(e, 0.002 - 0.001 * (1 - alpha) ** n, rtol=1e-12)
        np.testing.assert_array_equal(ur, e)  # eq 29's P term takes the filtered error
    assert e[1] == 0.002 and np.isnan(ef[0, 1])  # tau 0: unfiltered, its state untouched


def test_error_filter_takes_the_sensor_noise_out_of_the_valve_command() -> None:
    """White position noise: the valve input's cycle-to-cycle change (RMS du/dt) falls to
    alpha / sqrt(2 - alpha) of the unfiltered one's (a tenth at tau = 10 ms), within sampling
    error."""
    rng = np.random.default_rng(3)
    noise = rng.normal(0.0, 5e-6, (20000, N))
    alpha = np.array([1 / 11, 1.0, 1 / 3])
    ef = np.full((1, N), np.nan)
    u = np.array([_filter_step(alpha, x, ef)[1] for x in noise])
    du = np.sqrt(np.mean(np.diff(u, axis=0) ** 2, axis=0))
    raw = du[1]
    # A first-order filter y += a (x - y) on white x: var(y) = a / (2 - a) var(x) and
    # var(dy) = a^2 (var(x) + var(y)) = 2 a^2 / (2 - a) var(x); unfiltered, var(dx) = 2 var(x).
    np.testing.assert_allclose(du / raw, alpha / np.sqrt(2 - alpha), rtol=0.03)
    assert du[0] < 0.1 * raw

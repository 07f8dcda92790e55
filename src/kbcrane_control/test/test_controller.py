"""Controller core: configuration, extrapolation horizon, every watchdog transition."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kbcrane_base.param_values import ConfigError
from kbcrane_base.params_file import load_node_params
from kbcrane_control.control_law import control_law
from kbcrane_control.controller import (
    LEVEL_ERROR,
    LEVEL_OK,
    LEVEL_WARN,
    Controller,
    ControllerConfig,
    ControlOutput,
    Reason,
    SetpointSample,
    StateSample,
    Status,
    default_config,
    severity,
)
from kbcrane_control.deadband import compensate

X0 = np.array([0.0, 1.5, 1.4])
# The tables below are written for a 5 ms horizon (the crane file has 20 ms).
CFG = default_config().replace(extrapolation_horizon=0.005)


def state(t: float, x: np.ndarray = X0) -> StateSample:
    return StateSample(received=t, position=np.array(x, dtype=float))


def sp(t: float, x: np.ndarray = X0, v: tuple[float, ...] = (0.0, 0.0, 0.0), stamp: float = math.nan) -> SetpointSample:
    return SetpointSample(received=t, position=np.array(x, dtype=float), velocity=np.array(v, dtype=float), stamp=stamp)


def running(cfg: ControllerConfig = CFG) -> Controller:
    c = Controller(cfg)
    out = c.step(0.0, state(0.0), sp(0.0))
    assert out.status == Status.RUN
    return c


# -- configuration ----------------------------------------------------------------------------
def test_default_config_is_the_paper() -> None:
    assert CFG.k_p == (4.68, 4.72, 19.71)  # Table 4
    assert CFG.deadband_out == (0.23, 0.24, 0.21)  # Table 5
    assert CFG.deadband_in == (-0.26, -0.22, -0.31)
    assert CFG.u_tilde == 0.01
    np.testing.assert_allclose(CFG.v_ff_out, [10.0, 1 / 0.032, 1 / 0.036])  # 1 / Table 2
    np.testing.assert_allclose(CFG.v_ff_in, [10.0, 1 / 0.046, 1 / 0.047])
    assert CFG.state_timeout == 0.02
    assert CFG.validate() is None


@pytest.mark.parametrize(
    ("key", "value", "named"),
    [("k_p", [1.0, 2.0], "k_p"), ("k_p", [1.0, -2.0, 3.0], "k_p"), ("k_p", [1.0, float("nan"), 3.0], "k_p"),
     ("deadband_out", [0.2, 1.2, 0.2], "deadband_out"), ("deadband_in", [0.2, -0.2, -0.2], "deadband_in"),
     ("state_timeout", 0.0, "state_timeout"), ("setpoint_timeout", -1.0, "setpoint_timeout"),
     ("extrapolation_horizon", 0.5, "extrapolation_horizon"), ("resume_tolerance", [0.0, 0.1, 0.1], "resume_tolerance"),
     ("deadband_compensation", [True, "yes", True], "deadband_compensation"), ("u_tilde", "x", "u_tilde")],
)
def test_from_params_names_the_bad_value(key: str, value: object, named: str) -> None:
    params = load_node_params("kbcrane_control_node")
    params[key] = value
    with pytest.raises(ConfigError, match=named):
        ControllerConfig.from_params(params)


def test_missing_key_is_named() -> None:
    params = load_node_params("kbcrane_control_node")
    del params["k_p"]
    with pytest.raises(ConfigError, match="k_p"):
        ControllerConfig.from_params(params)


def test_replace_and_validate() -> None:
    new = CFG.replace(k_p=[1.0, 2.0, 3.0])
    assert new.k_p == (1.0, 2.0, 3.0) and new.validate() is None
    assert "k_p" in (CFG.replace(k_p=[1.0, 2.0]).validate() or "")


def test_controller_refuses_bad_config_at_construction_only() -> None:
    with pytest.raises(ConfigError):
        Controller(CFG.replace(state_timeout=-1.0))


# -- RUN: eq 29 + eq 34 -----------------------------------------------------------------------
def test_run_applies_eq29_then_eq34() -> None:
    c = Controller(CFG)
    x_sp = X0 + [0.01, 0.002, -0.001]
    v = (0.05, -0.02, 0.01)
    out = c.step(0.0, state(0.0), sp(0.0, x_sp, v, stamp=0.0))
    assert out.status == Status.RUN and out.reason == Reason.OK
    a = np.array
    u_raw = control_law(x_sp, a(v), X0, a(CFG.k_p), a(CFG.v_ff_out), a(CFG.v_ff_in))
    np.testing.assert_allclose(out.u_raw, u_raw)
    np.testing.assert_allclose(out.u, compensate(u_raw, a(CFG.deadband_out), a(CFG.deadband_in), 0.01))
    np.testing.assert_array_equal(out.error, x_sp - X0)  # stamp = now: x_ref is the setpoint


def test_deadband_compensation_off_passes_u_raw() -> None:
    c = Controller(CFG.replace(deadband_compensation=(False, False, False)))
    out = c.step(0.0, state(0.0), sp(0.0, X0, (0.05, -0.02, 0.01)))
    np.testing.assert_array_equal(out.u, out.u_raw)


def test_step_fills_out_without_allocating() -> None:
    c = Controller(CFG)
    out = ControlOutput.zeros(3)
    res = c.step(0.0, state(0.0), sp(0.0, X0, (0.05, 0.0, 0.0)), out=out)
    assert res is out and out.u[0] > 0


# -- extrapolation horizon --------------------------------------------------------------------
@pytest.mark.parametrize(
    ("age", "x_expected", "v_expected", "reason"),
    [
        (0.0, 1.5, 0.02, Reason.OK),
        (0.001, 1.5 + 0.02 * 0.001, 0.02, Reason.OK),
        (0.005, 1.5 + 0.02 * 0.005, 0.02, Reason.OK),  # exactly at the horizon
        (0.006, 1.5 + 0.02 * 0.005, 0.0, Reason.EXTRAPOLATION_LIMIT),  # beyond: held, v_ref = 0
        (0.05, 1.5 + 0.02 * 0.005, 0.0, Reason.EXTRAPOLATION_LIMIT),
        (-0.002, 1.5, 0.02, Reason.OK),  # a stamp in the future is not extrapolated backwards
    ],
)
def test_extrapolation_horizon(age: float, x_expected: float, v_expected: float, reason: Reason) -> None:
    c = Controller(CFG)
    setpoint = sp(0.0, X0, (0.0, 0.02, 0.0), stamp=0.0)
    c.step(0.0, state(0.0), setpoint)
    out = c.step(age, state(age), setpoint)
    assert out.status == Status.RUN and out.reason == reason
    assert out.x_ref[1] == pytest.approx(x_expected)
    assert out.v_ref[1] == pytest.approx(v_expected)


def test_extrapolation_uses_stamp_not_received() -> None:
    c = Controller(CFG)
    # Received now, but refers to 3 ms ago (transport latency): extrapolated 3 ms forward.
    out = c.step(0.010, state(0.010), sp(0.010, X0, (0.0, 0.02, 0.0), stamp=0.007))
    assert out.x_ref[1] == pytest.approx(1.5 + 0.02 * 0.003)


@settings(max_examples=100, deadline=None)
@given(age=st.floats(0.0, 0.099), v=st.floats(-0.05, 0.05))
def test_extrapolation_never_beyond_horizon(age: float, v: float) -> None:
    c = Controller(CFG)
    setpoint = sp(0.0, X0, (0.0, v, 0.0), stamp=0.0)
    c.step(0.0, state(0.0), setpoint)
    out = c.step(age, state(age), setpoint)
    assert abs(out.x_ref[1] - 1.5) <= abs(v) * CFG.extrapolation_horizon + 1e-15


# -- watchdog transitions ---------------------------------------------------------------------
def test_start_neutral_without_state() -> None:
    c = Controller(CFG)
    out = c.step(0.0, None, sp(0.0))
    assert out.status == Status.NEUTRAL and out.reason == Reason.NO_STATE
    assert np.all(out.u == 0.0) and np.all(out.u_raw == 0.0)
    assert severity(out.status, out.reason) == LEVEL_ERROR


def test_start_neutral_without_setpoint() -> None:
    c = Controller(CFG)
    out = c.step(0.0, state(0.0), None)
    assert out.status == Status.NEUTRAL and out.reason == Reason.NO_SETPOINT
    assert np.all(out.u == 0.0)
    assert severity(out.status, out.reason) == LEVEL_WARN


def test_neutral_to_run_needs_setpoint_near_measured() -> None:
    c = Controller(CFG)
    far = X0 + [0.0, 0.006, 0.0]  # 6 mm > resume_tolerance 5 mm
    out = c.step(0.0, state(0.0), sp(0.0, far))
    assert out.status == Status.NEUTRAL and out.reason == Reason.SETPOINT_FAR and np.all(out.u == 0.0)
    near = X0 + [0.019, 0.004, -0.004]
    out = c.step(0.001, state(0.001), sp(0.001, near))
    assert out.status == Status.RUN and severity(out.status, out.reason) == LEVEL_OK
    assert c.counters.resumes == 1


def test_neutral_stays_on_stale_setpoint() -> None:
    c = Controller(CFG)
    out = c.step(0.5, state(0.5), sp(0.0))  # setpoint 0.5 s old
    assert out.status == Status.NEUTRAL and out.reason == Reason.NO_SETPOINT


@pytest.mark.parametrize("start", [Status.RUN, Status.HOLD])
def test_stale_state_gives_exact_zero(start: Status) -> None:
    c = running()
    s = state(0.0)
    if start == Status.HOLD:
        out = c.step(0.015, state(0.015), None)
        # setpoint still fresh at 15 ms; force HOLD by a stale setpoint
        out = c.step(0.2, state(0.2, X0 + 0.001), None)
        assert out.status == Status.HOLD
        s = state(0.2, X0 + 0.001)
    t0 = s.received
    out = c.step(t0 + 0.0199, s, None)  # just inside the timeout: still fine
    assert out.status == start
    out = c.step(t0 + 0.0201, s, None)
    assert out.status == Status.NEUTRAL and out.reason == Reason.STATE_STALE
    assert np.all(out.u == 0.0) and np.all(out.u_raw == 0.0)
    assert severity(out.status, out.reason) == LEVEL_ERROR
    assert c.counters.state_trips == 1


def test_missing_or_invalid_state_gives_zero() -> None:
    c = running()
    out = c.step(0.001, StateSample(0.001, np.array([0.0, math.nan, 1.4])), sp(0.001))
    assert out.status == Status.NEUTRAL and out.reason == Reason.NO_STATE and np.all(out.u == 0.0)
    assert c.counters.rejected_states == 1 and c.counters.state_trips == 1
    c2 = running()
    out = c2.step(0.001, StateSample(0.001, np.zeros(2)), sp(0.001))  # wrong length
    assert out.status == Status.NEUTRAL


def test_resume_after_state_fault_needs_fresh_state_and_setpoint_near() -> None:
    c = running()
    c.step(0.05, state(0.0), sp(0.05))  # state 50 ms old -> NEUTRAL
    assert c.status == Status.NEUTRAL
    # fresh state but the setpoint has moved away meanwhile: stay neutral
    out = c.step(0.06, state(0.06), sp(0.06, X0 + [0.0, 0.01, 0.0]))
    assert out.status == Status.NEUTRAL and out.reason == Reason.SETPOINT_FAR
    # fresh state, stale setpoint: stay neutral
    out = c.step(0.3, state(0.3), None)
    assert out.status == Status.NEUTRAL and out.reason == Reason.NO_SETPOINT
    # fresh state and a fresh setpoint near the measured position: run
    out = c.step(0.31, state(0.31), sp(0.31, X0 + [0.0, 0.001, 0.0]))
    assert out.status == Status.RUN


def test_run_to_hold_on_stale_setpoint_anchored_to_last_command() -> None:
    c = Controller(CFG)
    x_sp = X0 + [0.01, 0.003, 0.0]
    c.step(0.0, state(0.0), sp(0.0, x_sp, (0.01, 0.001, 0.0), stamp=0.0))
    out = c.step(0.003, state(0.003), None)  # extrapolated 3 ms
    commanded = out.x_ref.copy()
    np.testing.assert_allclose(commanded, x_sp + np.array([0.01, 0.001, 0.0]) * 0.003)
    out = c.step(0.1, state(0.1), None)  # exactly at the timeout: still RUN, beyond the horizon
    assert out.status == Status.RUN and out.reason == Reason.EXTRAPOLATION_LIMIT
    commanded = out.x_ref.copy()
    x_meas = X0 + [0.005, 0.001, 0.0]  # the crane lags its reference
    out = c.step(0.1001, state(0.1001, x_meas), None)
    assert out.status == Status.HOLD and out.reason == Reason.SETPOINT_STALE
    assert severity(out.status, out.reason) == LEVEL_WARN
    assert c.counters.setpoint_trips == 1
    # P only toward the last commanded x_ref, not toward the measured position, no feed-forward
    np.testing.assert_allclose(out.x_ref, commanded)
    np.testing.assert_allclose(out.v_ref, 0.0)
    np.testing.assert_allclose(out.u_raw, (commanded - x_meas) * np.array(CFG.k_p))
    np.testing.assert_allclose(out.error, commanded - x_meas)
    np.testing.assert_allclose(c.hold_anchor, commanded)
    # Anchor stays while holding
    out = c.step(0.5, state(0.5, X0), None)
    np.testing.assert_allclose(out.x_ref, commanded)


def test_hold_to_run_on_fresh_setpoint_near_anchor_or_measured() -> None:
    c = running()
    c.step(0.2, state(0.2), None)
    assert c.status == Status.HOLD
    out = c.step(0.21, state(0.21), sp(0.21, X0 + [0.0, 0.05, 0.0]))  # far from both
    assert out.status == Status.HOLD and out.reason == Reason.SETPOINT_FAR
    out = c.step(0.22, state(0.22), sp(0.22, X0 + [0.0, 0.004, 0.0]))
    assert out.status == Status.RUN


def test_hold_to_neutral_on_stale_state() -> None:
    c = running()
    c.step(0.15, state(0.14), None)
    assert c.status == Status.HOLD
    out = c.step(0.17, state(0.14), None)
    assert out.status == Status.NEUTRAL and np.all(out.u == 0.0)


def test_nan_setpoint_is_ignored_and_counted() -> None:
    c = running()
    good = sp(0.001, X0 + [0.0, 0.001, 0.0])
    c.step(0.001, state(0.001), good)
    out = c.step(0.002, state(0.002), sp(0.002, np.array([0.0, math.nan, 1.4])))
    assert c.counters.rejected_setpoints == 1
    assert out.status == Status.RUN
    np.testing.assert_allclose(out.x_ref, good.position)


def test_runtime_config_applied_at_next_step() -> None:
    c = running()
    err = X0 + [0.0, 0.01, 0.0]
    out = c.step(0.001, state(0.001), sp(0.001, err))
    assert out.u_raw[1] == pytest.approx(4.72 * 0.01)
    assert c.request_config(CFG.replace(k_p=(4.68, 10.0, 19.71))) is None
    assert c.config.k_p[1] == 4.72  # not yet: applied between cycles
    out = c.step(0.002, state(0.002), sp(0.002, err))
    assert out.u_raw[1] == pytest.approx(0.1)
    assert c.counters.config_changes == 1


def test_runtime_config_refused_keeps_old() -> None:
    c = running()
    assert "k_p" in (c.request_config(CFG.replace(k_p=(1.0, -1.0, 1.0))) or "")
    assert "actuators" in (c.request_config(CFG.replace(
        names=("a", "b"), k_p=(1.0, 1.0), v_ff_out=(1.0, 1.0), v_ff_in=(1.0, 1.0), deadband_out=(0.1, 0.1),
        deadband_in=(-0.1, -0.1), deadband_compensation=(True, True), resume_tolerance=(0.1, 0.1))) or "")
    c.step(0.001, state(0.001), sp(0.001))
    assert c.config.k_p == CFG.k_p


@settings(max_examples=150, deadline=None)
@given(
    events=st.lists(
        st.tuples(st.floats(0.0, 0.05), st.booleans(), st.booleans(), st.floats(-0.02, 0.02)), min_size=1, max_size=40
    )
)
def test_invariants_random_sequences(events: list[tuple[float, bool, bool, float]]) -> None:
    """Random arrivals: u in [-1, 1]; NEUTRAL iff the state is stale/missing or not yet resumed;
    in NEUTRAL u is exactly 0; a stale state always gives NEUTRAL."""
    c = Controller(CFG)
    t = 0.0
    st_s: StateSample | None = None
    sp_s: SetpointSample | None = None
    for gap, new_state, new_sp, offset in events:
        t += gap
        if new_state:
            st_s = state(t, X0 + [0.0, offset / 4, 0.0])
        if new_sp:
            sp_s = sp(t, X0 + [0.0, offset, 0.0], (0.0, 0.01, 0.0))
        out = c.step(t, st_s, sp_s)
        assert np.all(np.abs(out.u) <= 1.0) and np.all(np.abs(out.u_raw) <= 1.0)
        if st_s is None or t - st_s.received > CFG.state_timeout:
            assert out.status == Status.NEUTRAL
        if out.status == Status.NEUTRAL:
            assert np.all(out.u == 0.0) and np.all(out.u_raw == 0.0)
            assert np.all(np.isnan(out.x_ref)) and np.all(np.isnan(out.error))
        else:  # the published error is eq 29's e on the reference and the state this cycle used
            assert st_s is not None
            np.testing.assert_array_equal(out.error, out.x_ref - st_s.position)
        if out.status == Status.RUN:
            assert sp_s is not None and t - sp_s.received <= CFG.setpoint_timeout


# -- the options beyond the paper (issue 17) ---------------------------------------------------
def _preset() -> ControllerConfig:
    from kbcrane_base.params_file import load_with_overrides

    return ControllerConfig.from_params(load_with_overrides("kbcrane_control_node", None, ("beyond_paper.yaml",)))


def test_the_crane_file_is_the_papers_method_and_the_preset_is_not() -> None:
    assert not CFG.beyond_paper
    assert CFG.deadband_band == CFG.deadband_adapt_rate == CFG.ff_lead == (0.0, 0.0, 0.0)
    p = _preset()
    assert p.beyond_paper and p.validate() is None
    assert p.k_p != CFG.k_p and all(w > p.u_tilde for w in p.deadband_band)
    assert "deadband_band" in (p.replace(deadband_band=(0.1, -0.1, 0.1)).validate() or "")
    assert "deadband_adapt_max" in (p.replace(deadband_adapt_max=(0.31, 0.31, 0.31)).validate() or "")


def test_options_step_smooth_band_adaptation_and_hold() -> None:
    """Small errors ramp the valve (no jump to the edge), a persistent error moves the edge in
    use, HOLD keeps the adapted edge without adapting, and the result equals compensate_beyond."""
    from kbcrane_control.deadband import compensate_beyond

    cfg = _preset().replace(ff_lead=(0.0, 0.0, 0.0), error_filter=(0.0, 0.0, 0.0), extrapolation_horizon=0.005,
                            valve_rate_limit=(0.0, 0.0, 0.0))  # the band's own output, not rate-limited
    c = running(cfg)
    x = X0 - np.array([0.002, 0.0005, 0.0002])  # u_raw = k_p e: 0.012, 0.0075, 0.005
    out = c.step(0.001, state(0.001, x), sp(0.001))
    assert out.u[0] < 0.05 < cfg.deadband_out[0]  # eq 34 would jump to u+ = 0.23
    assert out.u[1] == 0.0 and out.u[2] == 0.0  # inside u~
    d = np.zeros((3, 2))
    ref = compensate_beyond(out.u_raw, cfg.deadband_out, cfg.deadband_in, cfg.u_tilde, cfg.deadband_band, d,
                            X0 - x, np.zeros(3), cfg.deadband_adapt_max, 0.0)
    np.testing.assert_array_equal(out.u, ref)
    # beyond the band, out side, persistent; 1 s of it moves each edge by gamma e, within adapt_max
    far = X0 - np.array([0.025, 0.004, 0.004])
    for i in range(2, 1002):
        c.step(i * 0.001, state(i * 0.001, far), sp(i * 0.001))
    edges = c.adapted_deadband
    assert np.all(np.array(cfg.deadband_adapt_rate) * (X0 - far) < cfg.deadband_adapt_max)
    np.testing.assert_allclose(edges[:, 0] - cfg.deadband_out, np.array(cfg.deadband_adapt_rate) * (X0 - far),
                               rtol=0.01)
    np.testing.assert_array_equal(edges[:, 1], cfg.deadband_in)
    # HOLD (setpoint stale): the adapted edge is used, not moved.
    t = 1.002 + cfg.setpoint_timeout + 0.01
    out = c.step(t, state(t, far), None)
    assert out.status == Status.HOLD
    np.testing.assert_array_equal(c.adapted_deadband, edges)
    assert out.u[1] == pytest.approx(edges[1, 0] + (1 - edges[1, 0]) * out.u_raw[1])


class _CompiledTwin:
    """control_step_beyond (the closed loop's, the tuner's and compare_methods' step) for one
    copy of ``cfg``, with its state, as the twin of a Controller that ran one cycle at X0 with
    no error (``running``): the filter starts at e = 0 and the last valve commands are 0."""

    def __init__(self, cfg: ControllerConfig) -> None:
        from kbcrane_control.control_step import beyond, eq34_of

        self.cfg, self.o, self.coeffs = cfg, beyond(cfg, 0.001), eq34_of(cfg)
        self.k_p = np.array([cfg.k_p])
        self.d = np.zeros((1, 3, 2))  # the adapted offsets
        self.ef, self.up, self.hs = np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3))
        self.e, self.ur, self.u = (np.empty((1, 3)) for _ in range(3))

    def step(self, x_ref: np.ndarray, v: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One cycle on the reference (x_ref, v) and the measured x (N,); :returns: (u_raw, u)."""
        from kbcrane_control.control_step import control_step_beyond

        cfg = self.cfg
        ff = v * np.where(v >= 0.0, cfg.v_ff_out, cfg.v_ff_in)
        control_step_beyond(x_ref, v, ff, x[None, :], self.k_p, self.coeffs, self.o, self.d, self.ef, self.up, self.hs,
                            self.e, self.ur, self.u)
        return self.ur[0], self.u[0]


def test_error_filter_in_the_node_equals_the_compiled_step() -> None:
    """error_filter: the node's Controller gives the compiled step's (control_step_beyond, the
    closed loop's and the tuner's) valve inputs cycle after cycle at 1 kHz on noisy states; the
    published error stays the unfiltered x_ref - x; a tau outside [0, 0.1] s is refused by name."""
    cfg = _preset().replace(ff_lead=(0.0, 0.0, 0.0), deadband_adapt_rate=(0.0, 0.0, 0.0))
    assert cfg.error_filter == (0.01, 0.01, 0.01)
    c, twin = running(cfg), _CompiledTwin(cfg)
    x_ref = X0 + np.array([0.003, 0.0004, -0.0003])  # u_raw across the band and the line
    rng = np.random.default_rng(1)
    for i in range(1, 400):
        t = i * 0.001
        x = X0 + rng.normal(0.0, 5e-5, 3)
        out = c.step(t, state(t, x), sp(t, x_ref))
        ur, u = twin.step(x_ref, np.zeros(3), x)
        np.testing.assert_allclose(out.u_raw, ur, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(out.u, u, rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(out.error, x_ref - x)
    assert np.abs(out.u_raw - np.array(cfg.k_p) * (x_ref - x)).max() > 1e-4  # it did filter
    # An actuator with tau 0 beside filtered ones takes its error exactly, as the compiled step.
    mixed = cfg.replace(error_filter=(0.01, 0.0, 0.01))
    c, twin = running(mixed), _CompiledTwin(mixed)
    for i in range(1, 50):
        t = i * 0.001
        x = X0 + rng.normal(0.0, 5e-5, 3)
        out = c.step(t, state(t, x), sp(t, x_ref))
        ur, u = twin.step(x_ref, np.zeros(3), x)
        assert out.u_raw[1] == ur[1] and out.u[1] == u[1]
        np.testing.assert_allclose(out.u_raw, ur, rtol=1e-9, atol=1e-12)
    for bad in ((-0.01, 0.0, 0.0), (0.0, 0.2, 0.0)):
        assert "error_filter of" in (cfg.replace(error_filter=bad).validate() or "")


def test_rest_options_in_the_node_equal_the_compiled_step() -> None:
    """rebound_in and rest_window: the node's Controller gives the compiled step's valve inputs
    cycle after cycle, through a lowering at planned rest (aimed past the spring-back), the
    spring-back (inside the window: shut), a move (the reference as it is) and HOLD; values
    outside [0, resume_tolerance] are refused by name."""
    # The options at rest with the band, adaptation and filter (the hold and the rate limit have
    # their own twin test: a rate-limited ramp lands on VALVE_OPEN to the last bit, where the
    # node's measured dt and the step's fixed one part).
    cfg = _preset().replace(ff_lead=(0.0, 0.0, 0.0), rebound_in=(0.0, 0.0015, 0.0), rest_window=(0.0, 0.002, 0.0),
                            motion_hold=(0.0, 0.0, 0.0), valve_rate_limit=(0.0, 0.0, 0.0))
    c, twin = running(cfg), _CompiledTwin(cfg)
    u = np.zeros(3)
    rng = np.random.default_rng(2)
    x = X0.copy()
    seen = {"aimed past": 0, "window": 0, "moving": 0}
    for i in range(1, 1500):
        t = i * 0.001
        v = np.array([0.0, -0.002, 0.0]) if 900 <= i < 1100 else np.zeros(3)
        # the main 4 mm above its reference, lowered by its valve; then 1.2 mm (a spring-back)
        x[1] += -0.00002 * (u[1] < -0.05) + (0.0012 / 100 if 600 <= i < 700 else 0.0)
        xm = x + rng.normal(0.0, 5e-6, 3)
        x_ref = X0 - np.array([0.0, 0.004, 0.0]) + v * t
        out = c.step(t, state(t, xm), sp(t, x_ref, tuple(v)))
        was_open = twin.up[0, 1] <= -0.05
        ur, u = twin.step(x_ref, v, xm)
        np.testing.assert_allclose(out.u_raw, ur, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(out.u, u, rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(out.error, x_ref - xm)
        if v[1] != 0.0:
            seen["moving"] += 1
        elif was_open:
            seen["aimed past"] += 1
        elif abs(x_ref[1] - xm[1]) < 0.002:
            seen["window"] += out.u[1] == 0.0  # shut once the error filter has let go
    assert min(seen.values()) > 50, seen
    for key in ("rebound_in", "rebound_out", "rest_window"):
        assert f"{key} of 'main'" in (cfg.replace(**{key: (0.0, 0.006, 0.0)}).validate() or "")
        assert f"{key} of 'slew'" in (cfg.replace(**{key: (-0.001, 0.0, 0.0)}).validate() or "")


def test_motion_hold_in_the_node_equals_the_compiled_step() -> None:
    """motion_hold and valve_rate_limit (with the preset's band, adaptation and filter): the
    node's Controller gives the compiled step's valve inputs and adapted edges cycle after cycle
    while the reference moves out, stands, moves in and the actuators run behind and ahead of
    it; while held the valve never closes; the rate limit holds; bad values are refused by name."""
    cfg = _preset().replace(ff_lead=(0.0, 0.0, 0.0), motion_hold=(0.5, 0.5, 0.5), valve_rate_limit=(5.0, 5.0, 5.0))
    c, twin = running(cfg), _CompiledTwin(cfg)
    rng = np.random.default_rng(3)
    x_ref = X0.copy()
    held_open = 0
    for i in range(1, 3000):
        t = i * 0.001
        v = np.array([0.01, 0.002, -0.002]) * (1.0 if i < 1200 else (0.0 if i < 1800 else -1.0))
        x_ref = x_ref + v * 0.001
        # the actuators wander behind and ahead of the reference by a few mm
        xm = x_ref + 0.004 * np.sin(np.array([1.0, 1.7, 2.3]) * t * 3.0) + rng.normal(0.0, 5e-6, 3)
        out = c.step(t, state(t, xm), sp(t, x_ref, tuple(v)))
        ur, u = twin.step(x_ref, v, xm)
        np.testing.assert_allclose(out.u_raw, ur, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(out.u, u, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(c.adapted_deadband - np.stack([cfg.deadband_out, cfg.deadband_in], axis=1), twin.d[0],
                                   rtol=1e-9, atol=1e-12)
        if i > 200 and (i < 1200 or 1900 <= i):  # held (after the rate limit's ramp to the edge)
            assert np.all(np.abs(out.u) >= 0.1), (i, out.u)
            held_open += 1
    assert held_open > 2000
    for key, bad in (("motion_hold", (0.0, 6.0, 0.0)), ("valve_rate_limit", (0.0, -1.0, 0.0)),
                     ("motion_hold_retreat", (1.0, 0.5, 1.0))):
        assert f"{key} of 'main'" in (cfg.replace(**{key: bad}).validate() or "")


def test_error_filter_restarts_after_hold() -> None:
    """HOLD is the paper's P on the raw error; back in RUN the filter starts again from the
    first error rather than from a value a stale setpoint left."""
    cfg = CFG.replace(error_filter=(0.05, 0.05, 0.05))
    c = running(cfg)
    for i in range(1, 50):
        c.step(i * 0.001, state(i * 0.001), sp(i * 0.001))
    t = 0.049 + cfg.setpoint_timeout + 0.01
    assert c.step(t, state(t), None).status == Status.HOLD
    far = X0 + np.array([0.0, 0.002, 0.0])  # within resume_tolerance of the measured position
    out = c.step(t + 0.001, state(t + 0.001), sp(t + 0.001, far))
    assert out.status == Status.RUN
    assert out.u_raw[1] == pytest.approx(cfg.k_p[1] * 0.002)  # unfiltered: the first sample of a RUN


def test_acceleration_feed_forward_from_the_setpoints() -> None:
    """ff_lead: eq 29's v_ref becomes v_ref + tau * a_ref, a_ref the setpoints' velocity
    difference over ACCEL_BASELINE (20 ms), held between setpoints; none before 20 ms of them."""
    from kbcrane_control.controller import ACCEL_BASELINE

    cfg = CFG.replace(ff_lead=(0.01, 0.0, 0.0))
    c = running(cfg)
    a = 0.5  # rad/s^2, setpoints every 2 ms
    out = None
    for k in range(1, 13):
        t = 0.002 * k
        out = c.step(t, state(t), sp(t, v=(0.01 + a * (t - 0.002), 0.0, 0.0), stamp=t))
        if k == 2:  # 2 ms of setpoints: no a_ref yet (the paper's eq 29)
            assert out.u_raw[0] == pytest.approx((0.01 + a * 0.002) * cfg.v_ff_out[0], rel=1e-9)
    assert ACCEL_BASELINE == 0.02
    v = 0.01 + a * 0.022
    assert out.u_raw[0] == pytest.approx((v + 0.01 * a) * cfg.v_ff_out[0], rel=1e-9)
    held = sp(0.024, v=(v, 0.0, 0.0), stamp=0.024)
    out = c.step(0.025, state(0.025), held)  # the same instant again: a_ref held; x_ref extrapolated 1 ms
    assert out.u_raw[0] == pytest.approx(v * 0.001 * cfg.k_p[0] + (v + 0.01 * a) * cfg.v_ff_out[0], rel=1e-9)
    paper = running(CFG)
    for k in range(1, 13):
        t = 0.002 * k
        out = paper.step(t, state(t), sp(t, v=(0.01 + a * (t - 0.002), 0.0, 0.0), stamp=t))
    assert out.u_raw[0] == pytest.approx(v * CFG.v_ff_out[0], rel=1e-12)  # the paper's eq 29

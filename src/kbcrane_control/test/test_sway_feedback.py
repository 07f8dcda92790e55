"""Sway feedback (issue 18): the law, its settings, the controller's use and watchdog of the rope
sample. The closed loop's agreement with Controller.step is in test_closed_loop.py, its effect
on the sim's pendulum in test/test_closed_loop_sway.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kbcrane_base.param_values import ConfigError
from kbcrane_base.params_file import load_node_params
from kbcrane_control.controller import (
    Controller,
    ControllerConfig,
    SetpointSample,
    StateSample,
    Status,
    default_config,
)
from kbcrane_control.sway_feedback import MAX_GAIN, SwaySample, sway_velocity, validate_sway

X0 = np.array([0.0, 1.5, 1.4])
GAIN = 0.33  #: [1/s]
CFG = default_config().replace(sway_feedback_gain=GAIN)


def state(t: float) -> StateSample:
    return StateSample(received=t, position=X0.copy())


def sp(t: float, v: tuple[float, ...] = (0.0, 0.0, 0.0)) -> SetpointSample:
    return SetpointSample(received=t, position=X0.copy(), velocity=np.array(v, dtype=float), stamp=t)


# -- the law ----------------------------------------------------------------------------------
@settings(max_examples=200, deadline=None)
@given(phi=st.floats(-0.5, 0.5), gain=st.floats(0.0, MAX_GAIN), limit=st.floats(1e-4, 0.1))
def test_sway_velocity_follows_the_load_within_its_bound(phi: float, gain: float, limit: float) -> None:
    v = sway_velocity(phi, gain, limit)
    assert abs(v) <= limit
    assert v * phi >= 0.0  # the slew moves toward where the load hangs
    if abs(gain * phi) <= limit:
        assert v == pytest.approx(gain * phi)


@pytest.mark.parametrize(("gain", "limit", "timeout", "names", "named"), [
    (-0.1, 0.02, 0.1, ("slew", "main"), "sway_feedback_gain"),
    (math.nan, 0.02, 0.1, ("slew", "main"), "sway_feedback_gain"),
    (MAX_GAIN * 2, 0.02, 0.1, ("slew", "main"), "sway_feedback_gain"),
    (0.3, 0.0, 0.1, ("slew", "main"), "sway_feedback_limit"),
    (0.3, 0.02, -1.0, ("slew", "main"), "sway_timeout"),
    (0.3, 0.02, 0.1, ("a", "b"), "needs an actuator named 'slew'"),
])
def test_bad_settings_are_named(gain, limit, timeout, names, named) -> None:
    reason = validate_sway(gain, limit, timeout, names)
    assert reason is not None and named in reason
    assert validate_sway(0.0, 0.02, 0.1, ("a", "b")) is None  # off: no slew needed


def test_the_crane_file_has_it_off_and_from_params_reads_and_checks_it() -> None:
    params = load_node_params("kbcrane_control_node")
    assert not ControllerConfig.from_params(params).sway_feedback  # the paper's method
    cfg = ControllerConfig.from_params({**params, "sway_feedback_gain": 0.3, "sway_feedback_limit": 0.01,
                                        "sway_timeout": 0.2})
    assert (cfg.sway_feedback_gain, cfg.sway_feedback_limit, cfg.sway_timeout) == (0.3, 0.01, 0.2)
    with pytest.raises(ConfigError, match="sway_feedback_gain"):
        ControllerConfig.from_params({**params, "sway_feedback_gain": -1.0})


# -- in the controller ------------------------------------------------------------------------
def test_run_adds_the_feedback_to_the_slews_feed_forward_only() -> None:
    v = (0.05, 0.01, -0.01)
    plain = Controller(CFG.replace(sway_feedback_gain=0.0)).step(0.0, state(0.0), sp(0.0, v))
    c = Controller(CFG)
    out = c.step(0.0, state(0.0), sp(0.0, v), sway=SwaySample(0.0, 0.02))
    assert out.status == Status.RUN and c.sway_feedback_active
    # slew: (v + k phi) * v_FF (v > 0: 1 / v_max_out); main and knuckle untouched
    assert out.u_raw[0] == pytest.approx(plain.u_raw[0] + GAIN * 0.02 * CFG.v_ff_out[0])
    np.testing.assert_array_equal(out.u_raw[1:], plain.u_raw[1:])
    np.testing.assert_array_equal(out.v_ref, v)  # v_ref reports the setpoint's velocity


def test_the_feedback_is_bounded() -> None:
    c = Controller(CFG.replace(sway_feedback_limit=0.005))
    base = Controller(CFG.replace(sway_feedback_gain=0.0)).step(0.0, state(0.0), sp(0.0)).u_raw[0]
    out = c.step(0.0, state(0.0), sp(0.0), sway=SwaySample(0.0, 0.05))  # 0.4 * 0.05 = 0.02 > 0.005
    assert out.u_raw[0] == pytest.approx(base + 0.005 * CFG.v_ff_out[0])


def test_a_stale_or_missing_rope_sample_drops_the_feedback_and_is_counted_once() -> None:
    c = Controller(CFG)
    assert c.step(0.0, state(0.0), sp(0.0)).status == Status.RUN
    assert not c.sway_feedback_active  # none yet
    sample = SwaySample(0.0, 0.02)
    u_on = c.step(0.001, state(0.001), sp(0.001), sway=sample).u_raw[0]
    assert c.sway_feedback_active and u_on > 0.0
    late = CFG.sway_timeout + 0.01
    for t in (late, late + 0.001, late + 0.002):  # same sample, now too old
        out = c.step(t, state(t), sp(t), sway=sample)
        assert out.status == Status.RUN and not c.sway_feedback_active
        assert out.u_raw[0] == 0.0
    assert c.counters.sway_trips == 1
    t = late + 0.003
    c.step(t, state(t), sp(t), sway=SwaySample(t, 0.02))  # a fresh one: back on
    assert c.sway_feedback_active


def test_a_nan_rope_sample_is_ignored_and_counted() -> None:
    c = Controller(CFG)
    out = c.step(0.0, state(0.0), sp(0.0), sway=SwaySample(0.0, math.nan))
    assert out.status == Status.RUN and not c.sway_feedback_active and np.isfinite(out.u_raw).all()
    assert c.counters.rejected_sway == 1


def test_no_feedback_in_hold_or_neutral() -> None:
    c = Controller(CFG)
    c.step(0.0, state(0.0), sp(0.0))
    t = CFG.setpoint_timeout + 0.01  # the setpoint went stale: HOLD, P only
    out = c.step(t, state(t), None, sway=SwaySample(t, 0.05))
    assert out.status == Status.HOLD and not c.sway_feedback_active
    assert out.u_raw[0] == 0.0  # at the anchor, nothing to correct
    t2 = t + CFG.state_timeout + 0.01  # the state went stale too: NEUTRAL
    out = c.step(t2, None, None, sway=SwaySample(t2, 0.05))
    assert out.status == Status.NEUTRAL and not c.sway_feedback_active
    assert np.all(out.u == 0.0)


def test_an_angle_above_the_maximum_stops_the_feedback_until_a_configuration_is_set() -> None:
    """A sensor with the wrong sign makes the feedback drive the swing: past
    sway_feedback_max_angle the controller stops it for good, not only while the angle is large."""
    c = Controller(CFG)
    c.step(0.0, state(0.0), sp(0.0), sway=SwaySample(0.0, 0.02))
    assert c.sway_feedback_active
    big = CFG.sway_feedback_max_angle + 0.01
    out = c.step(0.001, state(0.001), sp(0.001), sway=SwaySample(0.001, big))
    assert out.status == Status.RUN and out.u_raw[0] == 0.0
    assert c.sway_feedback_stopped and not c.sway_feedback_active
    out = c.step(0.002, state(0.002), sp(0.002), sway=SwaySample(0.002, 0.01))  # small again
    assert out.u_raw[0] == 0.0 and c.sway_feedback_stopped
    assert c.counters.sway_angle_trips == 1 and c.counters.sway_trips == 0
    assert c.request_config(CFG) is None  # the settings set again: it may run
    c.step(0.003, state(0.003), sp(0.003), sway=SwaySample(0.003, 0.01))
    assert c.sway_feedback_active and not c.sway_feedback_stopped


@pytest.mark.parametrize("angle", [0.0, -0.1, 0.6, math.inf])
def test_bad_max_angle_is_named(angle: float) -> None:
    cfg = CFG.replace(sway_feedback_max_angle=angle)
    reason = cfg.validate()
    assert reason is not None and "sway_feedback_max_angle" in reason

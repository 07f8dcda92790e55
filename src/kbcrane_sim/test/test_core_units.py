"""Small pieces of kbcrane_sim: valve map, linkage, sensors, batch API (the command gate is
kbcrane_base's: src/kbcrane_base/test/test_command_gate.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kbcrane_base.param_values import ConfigError
from kbcrane_sim.kinematics import joint_angles, linkage_angle, linkage_length, tool_point
from kbcrane_sim.plant import CraneSim, SimParams
from kbcrane_sim.valve import compensator_factor, effective_opening, effective_opening_array


@settings(max_examples=200, deadline=None)
@given(u=st.floats(-1.0, 1.0), up=st.floats(0.05, 0.5), un=st.floats(-0.5, -0.05))
def test_eq34_compensation_undoes_the_valve_deadband(u: float, up: float, un: float) -> None:
    """Paper eq 34 applied to a command, then the valve's overlap: the opening is the command."""
    u_tilde = 0.01
    if u > u_tilde:
        comp = up + (1 - up) * u
    elif u < -u_tilde:
        comp = un + (1 + un) * u
    else:
        comp = 0.0
    e = effective_opening(comp, up, un)
    assert e == pytest.approx(u if abs(u) > u_tilde else 0.0, abs=1e-12)


def test_valve_map_deadband_and_saturation() -> None:
    assert effective_opening(0.2, 0.23, -0.26) == 0.0
    assert effective_opening(-0.25, 0.23, -0.26) == 0.0
    assert effective_opening(1.0, 0.23, -0.26) == 1.0
    assert effective_opening(-1.0, 0.23, -0.26) == -1.0
    np.testing.assert_allclose(effective_opening_array([0.615, -0.63], 0.23, -0.26), [0.5, -0.5])
    assert compensator_factor(100e5, 250e5, 10e5) == 1.0
    assert compensator_factor(245e5, 250e5, 10e5) == pytest.approx(math.sqrt(0.5))
    assert compensator_factor(260e5, 250e5, 10e5) == 0.0


@pytest.mark.parametrize("x", [1.30, 1.45, 1.62, 1.70])
def test_linkage_round_trip_and_arm(params: SimParams, x: float) -> None:
    a, b, phi0 = params.main_linkage
    q, dqdx = linkage_angle(x, a, b, phi0)
    assert linkage_length(q, a, b, phi0) == pytest.approx(x, abs=1e-12)
    h = 1e-6
    numeric = (linkage_angle(x + h, a, b, phi0)[0] - linkage_angle(x - h, a, b, phi0)[0]) / (2 * h)
    assert dqdx == pytest.approx(numeric, rel=1e-6)


def test_tool_point_geometry(params: SimParams) -> None:
    """Slewing turns the tool point about z at constant radius and height; extending the
    main cylinder raises it (the arc the paper describes)."""
    x = np.array([[0.0, 1.5, 1.4], [math.pi / 2, 1.5, 1.4], [0.0, 1.6, 1.4]])
    p = tool_point(params, x)
    assert p[1, 0] == pytest.approx(0.0, abs=1e-12) and p[1, 1] == pytest.approx(p[0, 0])
    assert p[1, 2] == pytest.approx(p[0, 2])
    assert p[2, 2] > p[0, 2]
    q = joint_angles(params, x[0])
    r = params.main_hinge_offset + params.main_boom_length * math.cos(q[1]) + params.knuckle_boom_length * math.cos(q[1] + q[2])
    assert p[0, 0] == pytest.approx(r)
    sim = CraneSim(params, k=3)
    sim.reset(x)
    np.testing.assert_allclose(sim.tool_point(), p, atol=1e-12)


def test_api_shapes_and_reset(params: SimParams) -> None:
    sim = CraneSim(params, k=4, seed=0)
    assert sim.position.shape == sim.velocity.shape == (4, 3)
    m = sim.measure()
    assert m.position.shape == m.velocity.shape == m.effort.shape == (4, 3)
    assert sim.tool_point().shape == (4, 3)
    np.testing.assert_allclose(sim.position, np.tile(params.initial_position, (4, 1)))
    sim.step([0.0, 0.8, np.nan], 100)
    assert sim.time == pytest.approx(0.1)
    assert np.all(sim.spool[:, 2] == 0.0), "NaN is neutral"
    assert np.all(sim.position[:, 1] > params.initial_position[1])
    sim.reset([[0.1, 1.4, 1.3]] * 4)
    assert sim.time == 0.0
    np.testing.assert_allclose(sim.position, [[0.1, 1.4, 1.3]] * 4)
    with pytest.raises(ValueError, match="shape"):
        sim.step(np.zeros((2, 3)))


def test_batch_copies_are_independent(params: SimParams) -> None:
    """Copy i of a batch with variations equals a single sim with those parameters."""
    payload = [0.0, 300.0]
    batch = CraneSim(params, k=2, seed=5, variations={"payload_mass": payload, "valve_deadband_out": [[0.23, 0.24, 0.21], [0.1, 0.1, 0.1]]})
    single = CraneSim(params.replace(payload_mass=300.0, valve_deadband_out=(0.1, 0.1, 0.1)), k=1, seed=5)
    single._rng[:] = batch._rng[1]  # same noise stream as copy 1
    u = np.array([0.2, -0.5, 0.4])
    for _ in range(3):
        batch.step(np.tile(u, (2, 1)), 400)
        single.step(u, 400)
    np.testing.assert_array_equal(batch.position[1], single.position[0])
    np.testing.assert_array_equal(batch.measure().position[1], single.measure().position[0])
    assert batch.position[1, 0] > params.initial_position[0], "deadband 0.1: the second copy slews"
    assert batch.position[0, 0] == params.initial_position[0], "deadband 0.23: no flow at 0.2 in the first copy"
    with pytest.raises(ConfigError, match="copy 1"):
        CraneSim(params, k=2, variations={"payload_mass": [0.0, -5.0]})
    with pytest.raises(ConfigError, match="one value per copy"):
        CraneSim(params, k=2, variations={"payload_mass": [0.0]})


def test_sensors_quantize_delay_and_differentiate(params: SimParams) -> None:
    quiet = params.replace(position_noise=(0.0,) * 3, pressure_noise=0.0, sample_delay=0.005)
    sim = CraneSim(quiet, k=1)
    history = []
    for _ in range(1500):
        sim.step([0.0, 1.0, 0.0])
        history.append(sim.position[0, 1])
    m = sim.measure()
    # Delayed by 5 steps and quantized to the resolution.
    res = quiet.position_resolution[1]
    assert m.position[0, 1] == pytest.approx(round(history[-6] / res) * res, abs=1e-12)
    # Filtered difference: the top speed, once steady.
    assert m.velocity[0, 1] == pytest.approx(quiet.limits.v_max_out[1], rel=0.05)
    # Effort is the cylinder force from the (quantized) pressures.
    assert m.effort[0, 1] == pytest.approx(sim.force[0, 1], rel=0.05)
    noisy = CraneSim(params, k=1, seed=1)
    samples = []
    for _ in range(2000):
        noisy.step([0.0, 0.0, 0.0])
        samples.append(noisy.measure().position[0, 1])
    assert np.std(samples) == pytest.approx(params.position_noise[1], rel=0.3)

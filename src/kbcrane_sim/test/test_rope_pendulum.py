"""The hanging payload (issue #18): a spherical rope pendulum from the tool point whose tension
acts back on the slew and the booms (kbcrane_sim.integrator.rope_substep and crane_substep)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kbcrane_base.param_values import ConfigError
from kbcrane_sim import layout as L
from kbcrane_sim.kinematics import tool_point
from kbcrane_sim.mechanics import mass_and_gravity
from kbcrane_sim.plant import CraneSim, SimParams

NEUTRAL = np.zeros(3)


def _rope(params: SimParams, length: float = 3.0, mass: float = 200.0, **more) -> SimParams:
    return params.replace(rope_length=length, payload_mass=mass, rope_damping=0.0, **more)


def _held_booms(params: SimParams) -> SimParams:
    """Friction no load can overcome: every actuator stays exactly still (the pendulum alone)."""
    return params.replace(friction_static=(1e12,) * 3, friction_coulomb=(1e12,) * 3)


def _run_sway(sim: CraneSim, seconds: float, every: int = 5) -> np.ndarray:
    out = []
    for _ in range(int(round(seconds / (every * sim.dt)))):
        sim.step(NEUTRAL, every)
        out.append(sim.sway()[0][0].copy())
    return np.array(out)


def _period(x: np.ndarray, dt: float) -> float:
    up = np.where((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    # Linear interpolation of each upward zero crossing.
    t = (up + x[up] / (x[up] - x[up + 1])) * dt
    return float(np.diff(t).mean())


@settings(max_examples=5, deadline=None)
@given(length=st.floats(0.5, 8.0), radial=st.booleans())
def test_small_angle_period(params: SimParams, length: float, radial: bool) -> None:
    """2 pi sqrt(L / g) within 5 % (measured: within 0.1 %), radially and tangentially, with the
    crane holding still under its valves' neutral."""
    sim = CraneSim(_rope(params, length), k=1)
    sim.set_sway([0.01, 0.0] if radial else [0.0, 0.01])
    expected = 2.0 * math.pi * math.sqrt(length / params.gravity)
    sway = _run_sway(sim, 2.5 * expected)
    got = _period(sway[:, 0 if radial else 1], 5 * sim.dt)
    assert abs(got - expected) <= 0.05 * expected, (got, expected)
    assert abs(got - expected) <= 0.005 * expected, (got, expected)  # the integrator's actual accuracy


def _energy(sim: CraneSim) -> tuple[float, float]:
    """Payload energy per kg relative to the tool point [J/kg] and the vertical angular
    momentum per kg [m^2/s] (booms still, so the tool point is a fixed pivot)."""
    s = sim.kernel_state().state[0]
    rho = s[:, L.S_ROPE]
    v = s[:, L.S_ROPE_V]
    return float(sim.params.gravity * rho[2] + 0.5 * v @ v), float(rho[0] * v[1] - rho[1] * v[0])


def test_undamped_energy_conserved_with_booms_held(params: SimParams) -> None:
    """Booms held (the pendulum alone), no damping, a large conical swing: energy and angular
    momentum about the vertical stay (semi-implicit Euler plus the constraint projection)."""
    sim = CraneSim(_held_booms(_rope(params, 3.0)), k=1)
    sim.set_sway([0.3, 0.1], [0.0, 0.4])
    e0, h0 = _energy(sim)
    energies, moments = [], []
    for _ in range(300):  # 30 s, about 9 periods
        sim.step(NEUTRAL, 100)
        e, h = _energy(sim)
        energies.append(e)
        moments.append(h)
    swing = params.gravity * 3.0 * (1.0 - math.cos(0.3))  # the energy's scale: the swing's height
    assert np.max(np.abs(np.array(energies) - e0)) < 2e-3 * swing
    assert np.max(np.abs(np.array(moments) - h0)) < 2e-3 * abs(h0)
    assert np.all(sim.position == params.initial_position)  # the booms really were held


def test_damping_decays_the_swing(params: SimParams) -> None:
    sim = CraneSim(_held_booms(params.replace(rope_length=3.0, payload_mass=200.0, rope_damping=0.05)), k=1)
    sim.set_sway([0.05, 0.0])
    sway = _run_sway(sim, 20.0)
    # zeta 0.05 at omega_p = 1.81 rad/s: amplitude exp(-zeta omega t) = 0.16 after 20 s.
    late = np.abs(sway[-700:, 0]).max()
    assert 0.1 * 0.05 < late < 0.25 * 0.05


def test_rope_length_zero_is_the_rigid_payload(params: SimParams) -> None:
    """rope_length 0 reproduces the point mass at the tool point bit for bit (the stored
    reference of test_reference_trajectory runs with it too); the rope's parameters are then unused."""
    rigid = CraneSim(params.replace(payload_mass=300.0), k=1, seed=4)
    same = CraneSim(params.replace(payload_mass=300.0, rope_length=0.0, rope_damping=0.5), k=1, seed=4)
    rng = np.random.default_rng(1)
    for _ in range(300):
        u = rng.uniform(-1, 1, 3)
        rigid.step(u, 5)
        same.step(u, 5)
    np.testing.assert_array_equal(same.position, rigid.position)
    np.testing.assert_array_equal(same.measure().effort, rigid.measure().effort)
    angle, rate = same.sway()
    assert np.all(angle == 0.0) and np.all(rate == 0.0)


def test_hanging_payload_starts_at_rest(params: SimParams) -> None:
    """Reset: plumb and at rest, pressures holding the rope's load (the same as a rigid payload's)."""
    p = params.replace(rope_length=3.0, payload_mass=300.0)
    sim = CraneSim(p, k=1)
    x0 = sim.position.copy()
    sim.step(NEUTRAL, 2000)
    np.testing.assert_allclose(sim.position, x0, atol=1e-6)
    assert np.abs(sim.sway()[0]).max() < 1e-6
    _, g_rope = mass_and_gravity(p, x0[0])
    _, g_rigid = mass_and_gravity(p.replace(rope_length=0.0), x0[0])
    np.testing.assert_allclose(g_rope, g_rigid, rtol=1e-12)


def test_swinging_load_acts_on_the_slew(params: SimParams) -> None:
    """A tangential swing pulls the slew round with the pendulum's period (the rope's torque
    r m g sin(phi) against the slew's trapped oil; slew friction off, which would hold it).
    The booms' reaction while moving: test_closed_loop_sway.py (the tracking error)."""
    p = _rope(params, 3.0, 400.0)
    period = 2.0 * math.pi * math.sqrt(3.0 / params.gravity)
    sim = CraneSim(p.replace(friction_static=(0.0, 3000.0, 2500.0), friction_coulomb=(0.0, 2000.0, 1600.0)), k=1)
    x0 = sim.position[0].copy()
    sim.set_sway([0.0, 0.15])
    slew = []
    for _ in range(int(3 * period / 0.01)):
        sim.step(NEUTRAL, 10)
        slew.append(sim.position[0, 0] - x0[0])
    slew = np.array(slew)
    assert np.abs(slew).max() > 1e-4  # [rad]: the slew moves
    assert abs(_period(slew - slew.mean(), 0.01) - period) < 0.1 * period


def test_sway_angles_round_trip(params: SimParams) -> None:
    sim = CraneSim(_rope(params, 2.0), k=2)
    sim.set_sway([[0.2, -0.1], [-0.05, 0.3]], [[0.1, 0.0], [0.0, -0.2]])
    angle, rate = sim.sway()
    np.testing.assert_allclose(angle, [[0.2, -0.1], [-0.05, 0.3]], atol=1e-12)
    np.testing.assert_allclose(rate, [[0.1, 0.0], [0.0, -0.2]], atol=1e-12)
    s = sim.kernel_state().state
    np.testing.assert_allclose(np.linalg.norm(s[:, :, L.S_ROPE], axis=1), 2.0, rtol=1e-12)
    np.testing.assert_allclose(np.einsum("kj,kj->k", s[:, :, L.S_ROPE], s[:, :, L.S_ROPE_V]), 0.0, atol=1e-12)


def test_rope_length_changes_at_run_time(params: SimParams) -> None:
    """A winch: the rope keeps its direction; 0 makes the payload rigid, and back."""
    sim = CraneSim(_rope(params, 3.0), k=1)
    sim.set_sway([0.1, 0.0])
    sim.set_rope_length(1.5)
    assert sim.rope_length[0] == 1.5 and sim.params.rope_length == 1.5
    np.testing.assert_allclose(sim.sway()[0][0], [0.1, 0.0], atol=1e-12)
    sim.set_rope_length(0.0)
    assert np.all(sim.sway()[0] == 0.0)
    rigid = CraneSim(params.replace(payload_mass=200.0), k=1)
    assert sim.kernel_state().crane[0, L.C_PAYLOAD] == rigid.kernel_state().crane[0, L.C_PAYLOAD] == 200.0
    sim.set_rope_length(3.0)
    np.testing.assert_allclose(sim.kernel_state().state[0, :, L.S_ROPE], [0.0, 0.0, -3.0])
    with pytest.raises(ConfigError, match="rope_length"):
        sim.set_rope_length(-1.0)


def test_rope_parameters_validated(params: SimParams) -> None:
    for bad in (-1.0, 0.01, 80.0):
        with pytest.raises(ConfigError, match="rope_length"):
            params.replace(rope_length=bad)
    with pytest.raises(ConfigError, match="rope_damping"):
        params.replace(rope_length=3.0, rope_damping=1.0)


def test_the_tool_point_carries_the_rope(params: SimParams) -> None:
    """The payload hangs L below the tool point of the kinematics (the frame's origin)."""
    sim = CraneSim(_rope(params, 2.5), k=1)
    tp = tool_point(sim.params, sim.position[0])
    np.testing.assert_allclose(tp, sim.tool_point()[0])
    assert sim.kernel_state().state[0, 2, L.S_ROPE] == -2.5

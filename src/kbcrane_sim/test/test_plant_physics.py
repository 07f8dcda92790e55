"""The plant's physics against what the paper and the parameters say it must do.

Steady velocity = Q / A (eq 8 with the valve's own deadband), natural frequency from a step
response against the eigenanalysis of the parameters, load holding with closed valves,
counterbalance metering (eqs 10-13) and end stops.
"""

from __future__ import annotations

import numpy as np
import pytest

from kbcrane_sim.mechanics import mass_and_gravity, modal_frequencies, natural_frequencies
from kbcrane_sim.plant import CraneSim, SimParams

#: Valve commands spanning both directions, inside and beyond the deadband.
COMMANDS = np.array([-1.0, -0.7, -0.45, -0.36, -0.2, 0.0, 0.15, 0.3, 0.45, 0.7, 1.0])


def expected_velocity(params: SimParams, i: int, u: np.ndarray) -> np.ndarray:
    """Q / A: Table 2 speed times the opening after the valve's deadband (Table 5)."""
    up = params.valve_deadband_out[i]
    un = params.valve_deadband_in[i]
    e = np.where(u > up, (u - up) / (1 - up), np.where(u < un, (u - un) / (1 + un), 0.0))
    return np.where(e > 0, e * params.limits.v_max_out[i], e * params.limits.v_max_in[i])


@pytest.mark.parametrize(("i", "settle", "window", "tol"), [(0, 2.0, 12.0, 0.03), (1, 6.0, 1.5, 0.02), (2, 6.0, 1.5, 0.02)])
def test_steady_velocity_is_flow_over_area(params: SimParams, i: int, settle: float, window: float, tol: float) -> None:
    """Both directions, deadband included, one copy per command in a batch.

    Tolerance: the load pressure changes as the booms move, and the oil it compresses is
    flow that does not move the piston (up to ~1 % here). The slew is averaged over 12 s with
    3 %: at small openings a crane whose counterbalance valves have a high pilot ratio moves in
    stick-slip (the variant hmf2020k4_cbv_unstable.yaml; docs/sim-fidelity.md), and the test
    must not depend on which counterbalance values the crane file has. At the smallest openings
    the pump first has to raise the fed chamber to the counterbalance pilot pressure
    (seconds at 1 % opening), hence the long settle.
    """
    k = len(COMMANDS)
    sim = CraneSim(params, k=k)
    x0 = np.tile(params.initial_position, (k, 1))
    # Start each copy so that it stays inside the limits for the whole run.
    v_exp = expected_velocity(params, i, COMMANDS)
    x0[:, i] -= v_exp * (settle + window) / 2
    sim.reset(x0)
    u = np.zeros((k, 3))
    u[:, i] = COMMANDS
    sim.step(u, int(settle / params.dt))
    start = sim.position[:, i]
    sim.step(u, int(window / params.dt))
    v = (sim.position[:, i] - start) / window
    inside = v_exp == 0
    assert np.all(v[inside] == 0.0), "inside the deadband the valve passes no flow"
    slow = np.abs(v_exp) < 0.2 * params.limits.v_max_out[i] if i == 0 else np.zeros(k, dtype=bool)
    steady = ~inside & ~slow
    # atol: at the smallest openings the piston-seal leakage is a few % of the flow.
    np.testing.assert_allclose(v[steady], v_exp[steady], rtol=tol, atol=2e-3 * params.limits.v_max_out[i])
    np.testing.assert_allclose(v[slow & ~inside], v_exp[slow & ~inside], rtol=0.10)
    # Saturation: beyond full stroke nothing more.
    assert abs(v[-1]) <= params.limits.v_max_out[i] * (1 + tol)


def identify_modes(sim: CraneSim, dofs: list[int], n: int = 2000) -> np.ndarray:
    """Natural frequencies [rad/s] of a free response: least-squares fit z[t+1] = A z[t] + c.

    z is the true position and velocity of ``dofs``; with the valves closed the chambers are
    trapped (or vented), so the pressures are functions of the positions and z is the state.
    """
    z = []
    for _ in range(n):
        sim.step([0.0, 0.0, 0.0])
        z.append(np.r_[sim.position[0, dofs], sim.velocity[0, dofs]])
    zz = np.array(z)
    x = np.c_[zz[:-1], np.ones(len(zz) - 1)]
    sol, *_ = np.linalg.lstsq(x, zz[1:], rcond=None)
    poles = np.log(np.linalg.eigvals(sol[: 2 * len(dofs)].T).astype(complex)) / sim.dt
    return np.sort(np.abs(poles))[::2]  # one per conjugate pair


@pytest.mark.parametrize("x0", [None, [0.0, 1.35, 1.25]])
@pytest.mark.parametrize(("i", "u0", "t_move"), [(0, 0.5, 2.0), (1, 0.6, 1.0), (2, -0.6, 1.0)])
def test_natural_frequency_from_step_response(ringing: SimParams, x0: list[float] | None, i: int, u0: float, t_move: float) -> None:
    """Move one actuator, step its valve shut, identify the ringing: within 15 % of the parameters'.

    The slew is one degree of freedom; main and knuckle are compared with the coupled mode
    each one dominates (mechanics.natural_frequencies). Measured: within 2 %.
    """
    sim = CraneSim(ringing, k=1)
    sim.reset(x0)
    u = np.zeros(3)
    u[i] = u0
    sim.step(u, int(t_move / ringing.dt))
    sim.step([0.0, 0.0, 0.0], 30)  # the spool closes (time constant 2 ms here)
    x_stop = sim.position[0]
    predicted = natural_frequencies(ringing, x_stop)[i]
    if i == 0:
        found = identify_modes(sim, [0])
    else:
        found = identify_modes(sim, [1, 2])
        np.testing.assert_allclose(found, modal_frequencies(ringing, x_stop)[1:], rtol=0.15)
    nearest = found[np.argmin(np.abs(found - predicted))]
    assert abs(nearest / predicted - 1) < 0.15, (found, predicted)


def test_default_crane_rings_at_the_slew_frequency(params: SimParams) -> None:
    """With its real spool lag and friction the slew still rings at its natural frequency.

    Zero crossings of the velocity after the valve closes: half-periods of pi / omega_d.
    """
    sim = CraneSim(params, k=1)
    sim.step([0.8, 0.0, 0.0], 3000)
    v = []
    for _ in range(3000):
        sim.step([0.0, 0.0, 0.0])
        v.append(sim.velocity[0, 0])
    va = np.array(v)
    crossings = [j - va[j - 1] / (va[j] - va[j - 1]) for j in range(1, len(va)) if va[j - 1] * va[j] < 0]
    assert len(crossings) >= 2
    half_period = np.diff(crossings)[0] * params.dt
    w = natural_frequencies(params, sim.position[0])[0]
    assert abs(np.pi / half_period / w - 1) < 0.15


def test_load_holding_without_leakage(params: SimParams) -> None:
    """Closed valves, no friction to help, no leakage: nothing moves for 20 s."""
    p = params.replace(internal_leakage=(0.0,) * 3, friction_static=(0.0,) * 3, friction_coulomb=(0.0,) * 3)
    sim = CraneSim(p, k=3, variations={"payload_mass": [0.0, 250.0, 500.0]})
    x0 = sim.position
    sim.step([0.0, 0.0, 0.0], 20000)
    assert np.max(np.abs(sim.position - x0)) < 1e-6
    a, b = sim.cb_opening
    assert np.all(a < 1e-6) and np.all(b < 1e-6), "counterbalance valves stay shut while holding"


def test_load_holding_sag_is_the_modelled_leakage(params: SimParams) -> None:
    """Main cylinder (CB on a, b vented): sags at the piston-seal leakage rate C p_a / A_a.

    With the default friction the stiction holds it (no sag at all); without friction it
    sags at the rate the leakage gives, and never faster.
    """
    frictionless = params.replace(friction_static=(0.0,) * 3, friction_coulomb=(0.0,) * 3)
    for p, exact in ((frictionless, True), (params, False)):
        sim = CraneSim(p, k=1)
        sim.step([0.0, 0.0, 0.0], 1000)
        x1 = sim.position[0, 1]
        p_a = sim.pressures[0][0, 1]
        sim.step([0.0, 0.0, 0.0], 10000)
        sag = x1 - sim.position[0, 1]
        predicted = p.internal_leakage[1] * p_a / p.area_out[1] * 10.0
        assert predicted > 0
        if exact:
            assert sag == pytest.approx(predicted, rel=0.1)
        else:
            assert -1e-9 <= sag <= predicted * 1.1


@pytest.mark.parametrize("payload", [0.0, 500.0])
def test_counterbalance_meters_the_lowering(params: SimParams, payload: float) -> None:
    """Lowering the main boom: the CB valve throttles the outflow so the load goes down at
    the pump flow's speed (Q / A_b) instead of falling; the rod side keeps pressure (no
    cavitation); on a closed valve the CB valve shuts and holds."""
    p = params.replace(payload_mass=payload)
    sim = CraneSim(p, k=1)
    p_hold = sim.pressures[0][0, 1]
    u = [0.0, -0.6, 0.0]
    sim.step(u, 1500)
    openings = []
    p_rod = []
    x_start = sim.position[0, 1]
    for _ in range(1000):
        sim.step(u)
        openings.append(sim.cb_opening[0][0, 1])
        p_rod.append(sim.pressures[1][0, 1])
    v = (sim.position[0, 1] - x_start) / 1.0
    assert v == pytest.approx(expected_velocity(p, 1, np.array(-0.6)), rel=0.02)
    assert 0.0 < np.mean(openings) < 0.9, "the CB valve meters: partly open"
    assert min(p_rod) > 5e5, "the rod side stays pressurized (pilot), the load does not run away"
    # The CB valve holds the piston side above the holding pressure (it throttles).
    assert sim.pressures[0][0, 1] > p_hold
    sim.step([0.0, 0.0, 0.0], 3000)  # the stop rings out
    x_closed = sim.position[0, 1]
    assert sim.cb_opening[0][0, 1] < 1e-3
    sim.step([0.0, 0.0, 0.0], 2000)
    assert abs(sim.position[0, 1] - x_closed) < 1e-6


def test_without_the_pilot_the_counterbalance_valve_stays_shut(params: SimParams) -> None:
    """Eq 10: a CB valve opens only when load pressure + rho * pilot exceeds p_crack."""
    p = params.replace(cb_pilot_ratio=(1e-3, 1e-3, 1e-3))
    sim = CraneSim(p, k=1)
    x0 = sim.position[0, 1]
    sim.step([0.0, -0.6, 0.0], 2000)
    # The pump fills the rod side to its top pressure; the piston side gets out only once
    # it reaches the crack pressure (the relief function), far slower than the pump flow.
    assert abs(sim.position[0, 1] - x0) < 0.2 * abs(expected_velocity(p, 1, np.array(-0.6))) * 2.0
    assert sim.pressures[1][0, 1] > 0.9 * p.supply_pressure
    assert sim.pressures[0][0, 1] <= p.cb_crack_pressure_a[1] + p.cb_delta_p


@pytest.mark.parametrize(("i", "u"), [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0), (2, 1.0), (2, -1.0)])
def test_end_stops(params: SimParams, i: int, u: float) -> None:
    """Driven into a stop, an actuator stays on it at rest, the fed chamber rises to the
    pump's top pressure, the other actuators do not move, and it leaves on reversal."""
    stop = params.stop_max[i] if u > 0 else params.stop_min[i]
    x0 = np.array(params.initial_position)
    x0[i] = stop - np.sign(u) * (0.05 if i else 0.1)
    sim = CraneSim(params, k=1)
    sim.reset(x0)
    cmd = np.zeros(3)
    cmd[i] = u
    sim.step(cmd, 6000)
    assert sim.position[0, i] == stop
    assert sim.velocity[0, i] == 0.0
    others = [j for j in range(3) if j != i]
    assert np.max(np.abs(sim.position[0, others] - x0[others])) < 2e-3
    fed = sim.pressures[0][0, i] if u > 0 else sim.pressures[1][0, i]
    assert fed > 0.95 * params.supply_pressure
    sim.step(-cmd, 1500)
    assert (sim.position[0, i] - stop) * np.sign(u) < -1e-3


def test_pressures_stay_physical_under_random_commands(params: SimParams) -> None:
    """16 copies, random valve commands changed every 0.2 s for 8 s: finite, inside the
    stops, no negative pressure, nothing above the highest relief setting."""
    rng = np.random.default_rng(1)
    k = 16
    sim = CraneSim(params, k=k, variations={"payload_mass": rng.uniform(0, 500, k)})
    p_top = max(params.supply_pressure, *params.cb_crack_pressure_a, *params.cb_crack_pressure_b) + 2 * params.cb_delta_p
    for _ in range(40):
        sim.step(rng.uniform(-1, 1, (k, 3)), 200)
        x = sim.position
        p_a, p_b = sim.pressures
        assert np.all(np.isfinite(x)) and np.all(np.isfinite(p_a)) and np.all(np.isfinite(p_b))
        assert np.all(x >= np.array(params.stop_min)) and np.all(x <= np.array(params.stop_max))
        assert np.all(p_a >= 0) and np.all(p_b >= 0)
        assert np.all(p_a <= 1.5 * p_top) and np.all(p_b <= 1.5 * p_top)
        assert np.all(np.abs(sim.velocity) <= 3 * np.array(params.limits.v_max_in))


def test_gravity_load_changes_with_configuration(params: SimParams) -> None:
    """Stretching the arm out raises the main cylinder's load; payload adds to it."""
    _, g_folded = mass_and_gravity(params, [0.0, 1.35, 1.25])
    _, g_out = mass_and_gravity(params, [0.0, 1.35, 1.55])
    _, g_load = mass_and_gravity(params.replace(payload_mass=500.0), [0.0, 1.35, 1.55])
    assert g_out[1] > g_folded[1] > 0
    assert g_load[1] > g_out[1] and g_load[2] > g_out[2]
    # Reset holds that load: the holding pressure times the area is the gravity force.
    sim = CraneSim(params, k=1)
    sim.reset([0.0, 1.35, 1.55])
    np.testing.assert_allclose(sim.force[0, 1:], g_out[1:], rtol=1e-9)

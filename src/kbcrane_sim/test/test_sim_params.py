"""SimParams: read from the parameters file, one source per number, readable validation."""

from __future__ import annotations

import numpy as np
import pytest

from kbcrane_base.param_values import ConfigError
from kbcrane_base.params_file import load_node_params
from kbcrane_sim.mechanics import modal_frequencies, natural_frequencies
from kbcrane_sim.plant import SimParams


def test_defaults_from_config(params: SimParams) -> None:
    assert params.names == ("slew", "main", "knuckle")
    assert params.dt == 0.001
    assert params.validate() is None
    # Initial position: the middle of each position range of /**.
    mid = 0.5 * (np.array(params.limits.position_min) + np.array(params.limits.position_max))
    np.testing.assert_allclose(params.initial_position, mid)
    # The issue: at least +-1.2 rad of slew and +-0.12 m per cylinder from the initial position.
    assert params.limits.position_max[0] - mid[0] >= 1.2 and mid[0] - params.limits.position_min[0] >= 1.2
    for i in (1, 2):
        assert params.limits.position_max[i] - mid[i] >= 0.12 and mid[i] - params.limits.position_min[i] >= 0.12
    # End stops 0.02 m beyond the cylinder limits, beyond +-1.5 rad for the slew.
    np.testing.assert_allclose(np.array(params.limits.position_min[1:]) - params.stop_min[1:], 0.02)
    np.testing.assert_allclose(np.array(params.stop_max[1:]) - params.limits.position_max[1:], 0.02)
    assert params.stop_min[0] < -1.5 and params.stop_max[0] > 1.5


def test_valve_flow_is_table2_times_area(params: SimParams) -> None:
    """Eq 8 with Table 2: Q_max_out / A_a = v_max_out and Q_max_in / A_b = v_max_in."""
    np.testing.assert_allclose(np.array(params.q_max_out) / params.area_out, params.limits.v_max_out)
    np.testing.assert_allclose(np.array(params.q_max_in) / params.area_in, params.limits.v_max_in)
    np.testing.assert_allclose(params.limits.v_max_out, [0.1, 0.032, 0.036])
    np.testing.assert_allclose(params.limits.v_max_in, [0.1, 0.046, 0.047])


def test_paper_values(params: SimParams) -> None:
    assert params.main_boom_mass == 700.0 and params.main_boom_length == 2.4 and params.main_boom_inertia == 1350.0
    assert params.compensator_pressure == 10e5 and params.cb_delta_p == 10e5
    np.testing.assert_allclose(params.valve_deadband_out, [0.23, 0.24, 0.21])
    np.testing.assert_allclose(params.valve_deadband_in, [-0.26, -0.22, -0.31])
    assert params.cb_side_a == (True, True, True) and params.cb_side_b == (True, False, True)


def test_areas_are_shared_with_the_path_node(params: SimParams) -> None:
    """The cylinder areas are in /** once: sim and path generator read the same numbers."""
    path = load_node_params("kbcrane_path_node")
    np.testing.assert_allclose(params.area_out, path["area_out"])
    np.testing.assert_allclose(params.area_in, path["area_in"])


def test_natural_frequencies_not_below_table1(params: SimParams) -> None:
    """Over the whole position box, every mode is at or above Table 1 and within 20x of it."""
    lo = np.array(params.limits.position_min)
    hi = np.array(params.limits.position_max)
    table1 = np.array(params.limits.omega_n)
    lowest = np.full(3, np.inf)
    highest = np.zeros(3)
    for xm in np.linspace(lo[1], hi[1], 5):
        for xk in np.linspace(lo[2], hi[2], 5):
            w = natural_frequencies(params, [0.0, xm, xk])
            lowest = np.minimum(lowest, w)
            highest = np.maximum(highest, w)
            assert modal_frequencies(params, [0.0, xm, xk])[1] >= table1[1:].max()
    assert np.all(lowest >= table1), (lowest, table1)
    assert np.all(highest <= 20 * table1), (highest, table1)


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [
        ("bulk_modulus", None, "'bulk_modulus' is missing"),
        ("bulk_modulus", "stiff", "'bulk_modulus' must be a number"),
        ("dead_volume_a", [1e-3, 1e-3], "'dead_volume_a' has 2 values"),
        ("dead_volume_a", [1e-3, -1e-3, 1e-3], "dead_volume_a of 'main' must be > 0"),
        ("valve_deadband_out", [0.23, 1.2, 0.21], "valve_deadband_out of 'main'"),
        ("valve_deadband_in", [0.1, -0.22, -0.31], "valve_deadband_in of 'slew'"),
        ("stop_max", [1.6, 1.65, 1.6], "end stops of 'main'"),
        ("cb_side_a", [True, False, True], "'main' needs a counterbalance valve"),
        ("cb_side_b", "yes", "'cb_side_b' must be a list"),
        ("friction_static", [100.0, 3000.0, 2500.0], "friction_static of 'slew'"),
        ("main_linkage", [0.1, 0.2, 1.0], "main_linkage"),
        ("supply_pressure", 5e5, "supply_pressure"),
        ("initial_position", [0.0, 2.0, 1.4], "initial_position of 'main'"),
        ("v_max_out", [0.1, 0.0, 0.036], "v_max_out of 'main'"),
    ],
)
def test_bad_values_are_named(raw_params: dict, key: str, value: object, needle: str) -> None:
    bad = dict(raw_params)
    if value is None:
        bad.pop(key)
    else:
        bad[key] = value
    with pytest.raises(ConfigError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        SimParams.from_params(bad)


def test_replace_validates(params: SimParams) -> None:
    assert params.replace(payload_mass=250.0).payload_mass == 250.0
    with pytest.raises(ConfigError, match="payload_mass"):
        params.replace(payload_mass=-1.0)
    with pytest.raises(ConfigError, match="unknown"):
        params.replace(no_such_thing=1.0)

"""The ROS-free parameters reader and the shared actuator limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kbcrane_base.limits import ActuatorLimits
from kbcrane_base.param_values import ConfigError
from kbcrane_base.params_file import ParamsFileError, load_node_params
from kbcrane_base.share import default_crane_file


def test_node_section_merges_over_shared(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    a: 1\n    b: 2\nnode_x:\n  ros__parameters:\n    b: 3\n"
                 "/crane2/node_x:\n  ros__parameters:\n    c: 4\nother:\n  ros__parameters:\n    a: 9\n")
    assert load_node_params("node_x", f) == {"a": 1, "b": 3, "c": 4}
    assert load_node_params("nobody", f) == {"a": 1, "b": 2}
    # What ``kbcrane param set --file`` sends: the node's own sections only.
    assert load_node_params("node_x", f, include_shared=False) == {"b": 3, "c": 4}
    assert load_node_params("nobody", f, include_shared=False) == {}


@pytest.mark.parametrize("text, match", [
    ("[1, 2]", "not a mapping of node sections"),
    ("/**: 3", "section '/\\*\\*' is not a mapping"),
    ("a: [", "not valid YAML"),
])
def test_bad_params_files_are_named(tmp_path, text, match):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ParamsFileError, match=match):
        load_node_params("n", f)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ParamsFileError, match="cannot read parameters file .*nope.yaml"):
        load_node_params("n", tmp_path / "nope.yaml")


def test_default_crane_limits_are_the_papers():
    limits = ActuatorLimits.from_params(load_node_params("kbcrane_path_node", default_crane_file()))
    assert limits.names == ("slew", "main", "knuckle")
    # Table 2 and eq 9
    np.testing.assert_allclose(limits.v_ref_max([True] * 3), [0.08, 0.0256, 0.0288])
    np.testing.assert_allclose(limits.v_ref_max([False] * 3), [0.08, 0.0368, 0.0376])
    # Eq 17 on the derated speed: the ramp time is exactly 6 / omega_n (eq 15 with equality).
    for positive in (True, False):
        ramp = limits.v_ref_max([positive] * 3) / limits.a_max([positive] * 3)
        np.testing.assert_allclose(ramp, 6.0 / np.array([1.0, 4.0, 5.0]))


BASE = dict(actuator_names=["a", "b"], actuator_units=["m", "m"], v_max_out=[1.0, 1.0], v_max_in=[1.0, 1.0],
            u_threshold=0.8, omega_n=[1.0, 2.0], position_min=[0.0, 0.0], position_max=[1.0, 1.0])


@pytest.mark.parametrize("change, match", [
    ({"v_max_out": [1.0]}, "v_max_out' has 1 values, expected 2"),
    ({"v_max_in": [1.0, -1.0]}, "v_max_in of 'b' must be > 0"),
    ({"omega_n": [1.0, math.nan]}, "omega_n' has a NaN"),
    ({"u_threshold": 1.5}, "u_threshold must be in \\(0, 1\\]"),
    ({"position_min": [0.0, 2.0]}, "position_min of 'b' \\(2.0\\) must be below"),
    ({"actuator_names": ["a", "a"]}, "duplicates"),
    ({"actuator_names": "ab"}, "list of strings"),
    ({"v_max_out": "fast"}, "must be a list of numbers"),
    ({"position_max": None}, "must be a list of numbers"),
])
def test_bad_limits_name_the_parameter(change, match):
    params = {**BASE, **change}
    with pytest.raises(ConfigError, match=match):
        ActuatorLimits.from_params(params)


def test_missing_parameter_is_named():
    params = dict(BASE)
    del params["omega_n"]
    with pytest.raises(ConfigError, match="parameter 'omega_n' is missing"):
        ActuatorLimits.from_params(params)


def test_every_node_section_matches_in_any_namespace():
    """rcl matches a bare ``node:`` key only in the root namespace; the graph runs in /kbcrane."""
    import yaml

    doc = yaml.safe_load(default_crane_file().read_text())
    bad = [key for key in doc if key != "/**" and not str(key).startswith("/**/")]
    assert not bad, f"sections that would not match a node in a namespace: {bad}"


def test_node_supervision_settings_from_the_crane_file():
    from kbcrane_path.path_settings import NodeSettings

    s = NodeSettings.from_params(load_node_params("kbcrane_path_node", default_crane_file()))
    assert s.path_tolerance == (0.1, 0.03, 0.03)
    assert s.goal_tolerance == (0.01, 0.003, 0.003)
    assert s.goal_time == 3.0 and s.state_timeout == 0.5
    assert s.stopped_velocity_tolerance == (0.0, 0.0, 0.0)  # off: the file says why (sensor noise)
    # Missing: off, as joint_trajectory_controller's defaults; zeros stay (0 = off per actuator).
    off = NodeSettings.from_params({"actuator_names": ["a", "b", "c"]})
    assert off.path_tolerance == () and off.goal_tolerance == () and off.goal_time == 0.0
    assert off.stopped_velocity_tolerance == ()
    on = NodeSettings.from_params({"stopped_velocity_tolerance": [0.05, 0.005, 0.0]}, n=3)
    assert on.stopped_velocity_tolerance == (0.05, 0.005, 0.0)
    assert NodeSettings.from_params({"path_tolerance": [0, 0.1, 0]}, n=3).path_tolerance == (0.0, 0.1, 0.0)


@pytest.mark.parametrize("change, match", [
    ({"path_tolerance": [0.1, 0.03]}, "path_tolerance' has 2 values, expected 3"),
    ({"goal_tolerance": [0.1, -0.03, 0.0]}, "goal_tolerance' must be finite and >= 0"),
    ({"goal_tolerance": [0.1, math.nan, 0.0]}, "goal_tolerance' must be finite"),
    ({"path_tolerance": "tight"}, "path_tolerance' must be a list of numbers"),
    ({"path_tolerance": [True, 0.1, 0.1]}, "path_tolerance' must be a list of numbers"),
    ({"goal_time": -1.0}, "goal_time' must be >= 0 s"),
    ({"stopped_velocity_tolerance": [0.1, 0.1]}, "stopped_velocity_tolerance' has 2 values, expected 3"),
    ({"stopped_velocity_tolerance": [0.1, -0.1, 0.1]}, "stopped_velocity_tolerance' must be finite and >= 0"),
])
def test_bad_supervision_settings_name_the_parameter(change, match):
    from kbcrane_path.path_settings import NodeSettings

    with pytest.raises(ConfigError, match=match):
        NodeSettings.from_params({"actuator_names": ["a", "b", "c"], **change})

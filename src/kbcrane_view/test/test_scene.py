"""The crane's drawn shape: the sim's tool point, cylinders as long as measured, slew about z."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kbcrane_base.params_file import load_node_params
from kbcrane_sim.kinematics import tool_point
from kbcrane_sim.sim_params import SimParams
from kbcrane_view.foxglove_scene import quaternion_z_to
from kbcrane_view.scene import crane_pose, side_view, top_view

PATH = load_node_params("kbcrane_path_node")
LO, HI = PATH["position_min"], PATH["position_max"]
positions = st.tuples(*(st.floats(lo, hi) for lo, hi in zip(LO, HI)))


@settings(max_examples=60, deadline=None)
@given(positions)
def test_tool_point_is_the_sims_and_cylinders_are_as_long_as_measured(geom, x):
    sim = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    pose = crane_pose(geom, x)
    np.testing.assert_allclose(pose.tool, tool_point(sim, np.array(x)), atol=1e-9)
    assert pose.cylinder_length("main") == pytest.approx(x[1], abs=1e-9)
    assert pose.cylinder_length("knuckle") == pytest.approx(x[2], abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(positions)
def test_slew_turns_every_point_about_z_and_the_plane_keeps_its_shape(geom, x):
    pose = crane_pose(geom, x)
    at_zero = crane_pose(geom, (0.0, x[1], x[2]))
    assert pose.plane == at_zero.plane
    for name, p in pose.to_base().items():
        r, z = pose.plane[name]
        assert math.hypot(p[0], p[1]) == pytest.approx(abs(r), abs=1e-9)
        assert p[2] == pytest.approx(z)
        if abs(r) > 1e-6:
            assert math.atan2(p[1], p[0]) == pytest.approx(math.atan2(math.sin(x[0]), math.cos(x[0])) if r > 0
                                                          else math.atan2(-math.sin(x[0]), -math.cos(x[0])), abs=1e-9)


def test_bodies_connect_at_the_joints_and_the_rope_needs_a_payload(geom):
    pose = crane_pose(geom, (0.2, 1.5, 1.4))
    side = side_view(pose)
    assert side["main_boom"][0] == side["column"][-1]
    assert side["knuckle_boom"][0] == side["main_boom"][-1]
    assert "rope" not in side and "payload" not in pose.plane
    top = top_view(pose)
    assert set(top) == set(side)
    loaded = crane_pose(geom.__class__(**{**geom.__dict__, "payload_mass": 250.0, "rope_length": 1.5}), (0.2, 1.5, 1.4))
    rope = side_view(loaded)["rope"]
    assert rope[0][0] == rope[1][0] and rope[0][1] - rope[1][1] == pytest.approx(1.5)


@pytest.mark.parametrize("d", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, -1), (1, 2, -3), (-0.3, 0.01, 0.2)])
def test_quaternion_turns_z_onto_the_direction(d):
    qx, qy, qz, qw = quaternion_z_to(d)
    assert qx * qx + qy * qy + qz * qz + qw * qw == pytest.approx(1.0)
    # rotate (0, 0, 1) by q: v' = v + 2 w (u x v) + 2 u x (u x v)
    u = np.array([qx, qy, qz])
    v = np.array([0.0, 0.0, 1.0])
    t = 2.0 * np.cross(u, v)
    rotated = v + qw * t + np.cross(u, t)
    np.testing.assert_allclose(rotated, np.asarray(d, float) / np.linalg.norm(d), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(slew=st.floats(-3.0, 3.0), a_r=st.floats(-0.6, 0.6), a_t=st.floats(-0.6, 0.6))
def test_payload_hangs_on_its_rope_at_the_payload_state_angles(geom, slew, a_r, a_t):
    """The payload is a rope length from the tool point, at atan2(radial / tangential offset,
    depth) = payload_state's angles in the slew-fixed frame (kbcrane_sim's CraneSim.sway)."""
    roped = geom.__class__(**{**geom.__dict__, "payload_mass": 200.0, "rope_length": 3.0})
    pose = crane_pose(roped, (slew, 1.5, 1.4), (a_r, a_t))
    d = pose.point("payload") - pose.tool
    radial = d[0] * math.cos(slew) + d[1] * math.sin(slew)
    tangential = -d[0] * math.sin(slew) + d[1] * math.cos(slew)
    assert float(np.linalg.norm(d)) == pytest.approx(3.0)
    assert math.atan2(radial, -d[2]) == pytest.approx(a_r, abs=1e-9)
    assert math.atan2(tangential, -d[2]) == pytest.approx(a_t, abs=1e-9)
    assert "rope" in side_view(pose) and "rope" in top_view(pose)


def test_without_a_rope_the_payload_sits_at_the_tool_point(geom):
    loaded = geom.__class__(**{**geom.__dict__, "payload_mass": 250.0, "rope_length": 0.0})
    pose = crane_pose(loaded, (0.2, 1.5, 1.4), (0.3, 0.3))
    assert pose.point("payload") == pytest.approx(pose.tool)
    assert "rope" not in side_view(pose)

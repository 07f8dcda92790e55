"""CDR decoding of the 1 kHz inputs against rclpy's own serialization (no DDS needed)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from kbcrane_base.cdr import CdrError, decode_actuator_setpoint, decode_joint_state
from kbcrane_msgs.msg import ActuatorSetpoint

floats = st.floats(allow_nan=False, allow_infinity=False, width=64)
name = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=0, max_size=12)


@settings(max_examples=150, deadline=None)
@given(
    sec=st.integers(0, 2**31 - 1), nsec=st.integers(0, 999_999_999), frame=name,
    names=st.lists(name, max_size=5), pos=st.lists(floats, max_size=5), vel=st.lists(floats, max_size=5),
    eff=st.lists(floats, max_size=5),
)
def test_joint_state_round_trip(sec: int, nsec: int, frame: str, names: list[str], pos: list[float],
                                vel: list[float], eff: list[float]) -> None:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = sec, nsec, frame
    m.name, m.position, m.velocity, m.effort = names, pos, vel, eff
    stamp, got_names, got_pos, _ = decode_joint_state(serialize_message(m))
    assert stamp == sec * 1_000_000_000 + nsec
    assert got_names == names
    assert list(got_pos) == pos


@settings(max_examples=150, deadline=None)
@given(sec=st.integers(0, 2**31 - 1), nsec=st.integers(0, 999_999_999), frame=name,
       pos=st.lists(floats, max_size=5), vel=st.lists(floats, max_size=5), goal=st.integers(0, 2**32 - 1))
def test_setpoint_round_trip(sec: int, nsec: int, frame: str, pos: list[float], vel: list[float], goal: int) -> None:
    m = ActuatorSetpoint()
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = sec, nsec, frame
    m.position, m.velocity, m.goal_id, m.moving = pos, vel, goal, True
    stamp, got_pos, got_vel, _, _ = decode_actuator_setpoint(serialize_message(m))
    assert stamp == sec * 1_000_000_000 + nsec
    assert list(got_pos) == pos and list(got_vel) == vel


def test_nan_survives() -> None:
    m = ActuatorSetpoint()
    m.position = [math.nan, 1.0, 2.0]
    m.velocity = [0.0, 0.0, 0.0]
    _, pos, _, _, _ = decode_actuator_setpoint(serialize_message(m))
    assert math.isnan(pos[0])


@pytest.mark.parametrize("buf", [b"", b"\x01\x01\x00\x00", b"\x00\x07\x00\x00" + bytes(40), b"\x00\x01\x00\x00" + bytes(3)])
def test_malformed_raises_cdr_error(buf: bytes) -> None:
    with pytest.raises(CdrError):
        decode_joint_state(buf)
    with pytest.raises(CdrError):
        decode_actuator_setpoint(buf)


def test_truncated_raises() -> None:
    m = JointState()
    m.name = ["a", "b", "c"]
    m.position = [1.0, 2.0, 3.0]
    data = serialize_message(m)
    for cut in (8, 20, len(data) - 30):
        with pytest.raises(CdrError):
            decode_joint_state(data[:cut])


@settings(max_examples=100, deadline=None)
@given(frame=name, u=st.lists(floats, max_size=4), u_raw=st.lists(floats, max_size=4), state=st.integers(0, 2),
       x_ref=st.lists(floats, max_size=4), v_ref=st.lists(floats, max_size=4), err=st.lists(floats, max_size=4))
def test_valve_command_every_field_round_trips(frame: str, u: list[float], u_raw: list[float], state: int,
                                               x_ref: list[float], v_ref: list[float], err: list[float]) -> None:
    from kbcrane_base.cdr import decode_valve_command, decode_valve_command_all
    from kbcrane_msgs.msg import ValveCommand

    m = ValveCommand(u=u, u_raw=u_raw, state=state, position_reference=x_ref, velocity_reference=v_ref,
                     position_error=err)
    m.header.frame_id = frame
    buf = serialize_message(m)
    got = decode_valve_command_all(buf)
    assert [list(v) if isinstance(v, tuple) else v for v in got[1:]] == [u, u_raw, state, x_ref, v_ref, err]
    assert decode_valve_command(buf) == got[:4]
    with pytest.raises(CdrError):
        decode_valve_command_all(buf[:20])  # cut inside the header or before u's count

"""The recording's fast CDR decoders against rclpy's serialization, the schema gate, and
load_run's fallback to the generic decoder when a schema that looks right decodes differently."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from kbcrane_base.cdr import CdrError
from kbcrane_cli.recording_decode import (
    decode_command,
    decode_setpoint,
    decode_state,
    decoder_for,
    safe_decode,
    top_level_fields,
)
from kbcrane_msgs.msg import ActuatorSetpoint, ValveCommand

floats = st.floats(width=64)  # NaN and inf too: valve_command carries NaN in NEUTRAL
vectors = st.lists(floats, max_size=5)
text = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", max_size=12)
stamps = st.tuples(st.integers(0, 2**31 - 1), st.integers(0, 999_999_999))


def _stamp(msg, stamp: tuple[int, int], frame: str) -> int:
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    msg.header.frame_id = frame
    return stamp[0] * 1_000_000_000 + stamp[1]


def _same(a: tuple[float, ...], b: list[float]) -> bool:
    return len(a) == len(b) and all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b))


@settings(max_examples=120, deadline=None)
@given(stamp=stamps, frame=text, names=st.lists(text, max_size=5), pos=vectors, vel=vectors, eff=vectors)
def test_state_matches_rclpy(stamp, frame, names, pos, vel, eff) -> None:
    m = JointState(name=names, position=pos, velocity=vel, effort=eff)
    ns = _stamp(m, stamp, frame)
    got = decode_state(serialize_message(m))
    assert got[0] == ns and got[1] == names and _same(got[2], pos) and _same(got[3], vel)


@settings(max_examples=120, deadline=None)
@given(stamp=stamps, frame=text, pos=vectors, vel=vectors, goal=st.integers(0, 2**32 - 1),
       segment=st.integers(0, 2**32 - 1), moving=st.booleans())
def test_setpoint_matches_rclpy(stamp, frame, pos, vel, goal, segment, moving) -> None:
    m = ActuatorSetpoint(position=pos, velocity=vel, goal_id=goal, segment=segment, moving=moving)
    ns = _stamp(m, stamp, frame)
    got = decode_setpoint(serialize_message(m))
    assert got[0] == ns and _same(got[1], pos) and _same(got[2], vel) and got[3] is moving and got[4] == goal


@settings(max_examples=120, deadline=None)
@given(stamp=stamps, frame=text, u=vectors, u_raw=vectors, state=st.integers(0, 2), ref=vectors, err=vectors)
def test_command_matches_rclpy(stamp, frame, u, u_raw, state, ref, err) -> None:
    m = ValveCommand(u=u, u_raw=u_raw, state=state, position_reference=ref, velocity_reference=ref,
                     position_error=err)
    ns = _stamp(m, stamp, frame)
    got = decode_command(serialize_message(m))
    assert got[0] == ns and _same(got[1], u) and _same(got[2], u_raw) and got[3] == state


@pytest.mark.parametrize("decode", [decode_state, decode_setpoint, decode_command])
@pytest.mark.parametrize("buf", [b"", b"\x01\x01\x00\x00", b"\x00\x07\x00\x00" + bytes(40),
                                 b"\x00\x01\x00\x00" + bytes(3), b"\x00\x01\x00\x00" + bytes(8) + b"\xff" * 8])
def test_malformed_bytes_raise_cdr_error(decode, buf: bytes) -> None:
    with pytest.raises(CdrError):
        safe_decode(decode, buf)


def test_truncated_real_messages_raise_cdr_error() -> None:
    buf = serialize_message(ValveCommand(u=[0.1, 0.2, 0.3], u_raw=[0.1, 0.2, 0.3], state=1))
    # The decoder reads up to state, at byte 84: header 4 + stamp 8 + frame_id 5 -> 17, u count
    # at 20, its doubles at 28 (8-aligned after the 4-byte header) to 52, u_raw count at 52,
    # doubles 60-84. Every shorter buffer must raise; the later fields are never read.
    assert decode_command(buf[:85]) == decode_command(buf)
    for cut in range(85):
        with pytest.raises(CdrError):
            safe_decode(decode_command, buf[:cut])


VALVE_COMMAND_BEFORE_THE_REFERENCE_FIELDS = """\
# Valve inputs from the controller.
std_msgs/Header header
float64[] u   # after eq 34
float64[] u_raw
uint8 state
uint8 STATE_RUN=0
uint8 STATE_HOLD = 1

================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
"""


def test_top_level_fields_skip_comments_constants_and_nested_definitions() -> None:
    assert top_level_fields(VALVE_COMMAND_BEFORE_THE_REFERENCE_FIELDS) == [
        ("std_msgs/Header", "header"), ("float64[]", "u"), ("float64[]", "u_raw"), ("uint8", "state")]
    assert top_level_fields("Header header\nstd_msgs/msg/Header h2\nint32 x 5\n") == [
        ("std_msgs/Header", "header"), ("std_msgs/Header", "h2"), ("int32", "x")]


def _schema(type_name: str) -> str:
    """The schema text kbcrane record writes for a type (its complete definition)."""
    from kbcrane_cli.msg_defs import complete_definition

    return complete_definition(type_name)


@pytest.mark.parametrize("schema, decode", [
    ("sensor_msgs/msg/JointState", decode_state),
    ("kbcrane_msgs/msg/ActuatorSetpoint", decode_setpoint),
    ("kbcrane_msgs/msg/ValveCommand", decode_command),
])
def test_what_kbcrane_record_writes_qualifies(schema, decode) -> None:
    assert decoder_for(schema, "ros2msg", _schema(schema)) is decode


def test_the_gate_says_no_to_anything_else() -> None:
    old = VALVE_COMMAND_BEFORE_THE_REFERENCE_FIELDS
    assert decoder_for("kbcrane_msgs/msg/ValveCommand", "ros2msg", old) is decode_command  # older file
    assert decoder_for("kbcrane_msgs/msg/ValveCommand", "ros2idl", old) is None
    assert decoder_for("kbcrane_msgs/msg/PathStatus", "ros2msg", old) is None
    swapped = old.replace("float64[] u   # after eq 34\nfloat64[] u_raw", "float64[] u_raw\nfloat64[] u")
    assert decoder_for("kbcrane_msgs/msg/ValveCommand", "ros2msg", swapped) is None
    bounded = old.replace("float64[] u ", "float64[<=3] u ")
    assert decoder_for("kbcrane_msgs/msg/ValveCommand", "ros2msg", bounded) is None


# A setpoint whose top-level fields pass the gate, but whose Header is not the standard one:
# the bytes of ``stamp`` are one uint64, which the fast decoder would read as (sec, nanosec).
ODD_HEADER_SETPOINT = """\
std_msgs/Header header
float64[] position
float64[] velocity
uint32 goal_id
uint32 segment
bool moving
================================================================================
MSG: std_msgs/Header
uint64 stamp
string frame_id
"""


def _write_mcap(path: Path, channels: dict[str, tuple[str, str, list[bytes]]]) -> None:
    """An MCAP file with one schema per channel: topic -> (schema name, ros2msg text, messages)."""
    from mcap.writer import Writer

    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        for k, (topic, (schema_name, schema_text, messages)) in enumerate(channels.items()):
            sid = w.register_schema(schema_name, "ros2msg", schema_text.encode())
            cid = w.register_channel(topic, "cdr", sid)
            for i, data in enumerate(messages):
                t = 1_000_000_000 * (k + 1) + i * 1_000_000
                w.add_message(cid, log_time=t, data=data, publish_time=t)
        w.finish()


def _odd_setpoint(stamp_ns: int, pos: list[float], goal: int) -> bytes:
    import struct

    # CDR: header, u64 stamp (aligned 8 from the body start), empty frame_id, then the fields.
    body = struct.pack("<Q", stamp_ns) + struct.pack("<I", 1) + b"\x00" + b"\x00" * 3
    for values in (pos, [0.0] * len(pos)):  # count at 16 (48), 4 bytes padding, the doubles at 24 (56)
        body += struct.pack("<I", len(values)) + b"\x00" * 4 + struct.pack(f"<{len(values)}d", *values)
    body += struct.pack("<IIB", goal, 0, 1)
    return b"\x00\x01\x00\x00" + body


def test_load_run_falls_back_when_a_qualifying_schema_decodes_differently(tmp_path: Path) -> None:
    from kbcrane_cli.recording import load_run

    stamps = [5_000_000_000 + i * 2_000_000 for i in range(20)]
    setpoints = [_odd_setpoint(s, [0.1 * i, 1.5, 1.4], 7) for i, s in enumerate(stamps)]
    js = [serialize_message(JointState(name=["slew", "main", "knuckle"], position=[0.0, 1.5, 1.4])) for _ in range(5)]
    path = tmp_path / "odd.mcap"
    _write_mcap(path, {
        "/c/setpoint": ("kbcrane_msgs/msg/ActuatorSetpoint", ODD_HEADER_SETPOINT, setpoints),
        "/c/actuator_state": ("sensor_msgs/msg/JointState", _schema("sensor_msgs/msg/JointState"), js),
    })
    run = load_run(path)
    # The generic decoder reads the odd header: no (sec, nanosec) stamp, so log times are used
    # for the setpoints; with the fast decoder the times would come from the misread bytes.
    np.testing.assert_allclose(run.sp_x[:, 0], [0.1 * i for i in range(20)])
    assert run.sp_goal.tolist() == [7] * 20 and run.sp_moving.all()
    log_s = np.array([1.0 + i * 1e-3 for i in range(20)])
    np.testing.assert_allclose(run.sp_t + run.t0_ns / 1e9, log_s, atol=1e-6)


def test_load_run_is_the_same_with_and_without_the_fast_decoders(tmp_path: Path, monkeypatch) -> None:
    """A recording as kbcrane record writes it, with NaN commands, unstamped and malformed rows."""
    import dataclasses

    import kbcrane_cli.recording as recording
    from kbcrane_cli.recorder import McapSink
    from kbcrane_msgs.msg import PathStatus

    rng = np.random.default_rng(3)
    path = tmp_path / "run.mcap"
    sink = McapSink(path, threaded=False)
    ch = {role: sink.add_channel(f"/k/{topic}", type_name) for role, topic, type_name in [
        ("state", "actuator_state", "sensor_msgs/msg/JointState"),
        ("sp", "setpoint", "kbcrane_msgs/msg/ActuatorSetpoint"),
        ("cmd", "valve_command", "kbcrane_msgs/msg/ValveCommand"),
        ("status", "path_status", "kbcrane_msgs/msg/PathStatus")]}
    for i in range(300):
        log = 2_000_000_000 + i * 1_000_000 + int(rng.integers(0, 500_000))
        stamp = (2, i * 1_000_000) if i % 50 else (0, 0)  # some unstamped: log time is used
        js = JointState(name=["slew", "main", "knuckle"], position=rng.normal(size=3).tolist(),
                        velocity=rng.normal(size=3).tolist() if i % 3 else [])
        sp = ActuatorSetpoint(position=rng.normal(size=3 if i != 7 else 2).tolist(), velocity=[0.0] * 3,
                              goal_id=i // 100, segment=i // 10, moving=bool(i % 2))
        neutral = i % 4 == 0
        vc = ValveCommand(u=[0.0] * 3 if neutral else rng.uniform(-1, 1, 3).tolist(), u_raw=rng.normal(size=3).tolist(),
                          state=2 if neutral else 0, position_reference=[math.nan] * 3 if neutral else [0.1] * 3)
        for msg, role in ((js, "state"), (sp, "sp"), (vc, "cmd")):
            msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
            sink.put(ch[role], log, log, serialize_message(msg))
        if i % 25 == 0:
            sink.put(ch["status"], log, log, serialize_message(PathStatus(state=1, goal_id=i, message=f"m{i}")))
    sink.close()

    slow_calls: dict[str, int] = defaultdict(int)
    slow = recording._ChannelDecoder._slow

    def counted(self, data: bytes) -> tuple:
        slow_calls[self.role] += 1
        return slow(self, data)

    monkeypatch.setattr(recording._ChannelDecoder, "_slow", counted)
    fast = recording.load_run(path)
    # The generic decoder checks each fast channel's first message only; path_status has no fast one.
    assert dict(slow_calls) == {"state": 1, "setpoint": 1, "command": 1, "status": 12}
    monkeypatch.setattr(recording, "decoder_for", lambda *_args: None)
    generic = recording.load_run(path)
    assert fast.malformed == generic.malformed == 1
    for f in dataclasses.fields(fast):
        a, b = getattr(fast, f.name), getattr(generic, f.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), f.name
        else:
            assert a == b, f.name
    assert np.isnan(fast.state_v[::3]).all() and not np.isnan(fast.state_v[1::3]).any()

"""The CAN codec: DBC loading and validation, round-trips over full ranges, scaling, saturation,
checksum and alive-counter rejection. No bus, no ROS."""

from __future__ import annotations

import math
from dataclasses import replace

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kbcrane_base.param_values import ConfigError
from kbcrane_base.params_file import load_node_params
from kbcrane_base.share import default_dbc_file
from kbcrane_hw.codec import (
    CmdMode,
    Codec,
    CodecConfig,
    CommandSample,
    FaultKind,
    FaultRequest,
    IoStatusSample,
    SensorSample,
    Status,
    counter_ok,
    crc8_j1850,
)


@pytest.fixture(scope="module")
def codec() -> Codec:
    return Codec(CodecConfig.from_params(load_node_params("kbcrane_hw_node")))


def test_crc8_check_value() -> None:
    # SAE J1850 CRC-8 check value (AUTOSAR E2E profile 1 uses the same polynomial).
    assert crc8_j1850(b"123456789") == 0x4B


def test_layout_of_the_shipped_dbc(codec: Codec) -> None:
    assert (codec.command_id, codec.sensor_id, codec.status_id) == (0x100, 0x180, 0x710)
    assert codec.cmd.length == codec.sensor.length == codec.status.length == 8
    assert codec.counter_modulus == 16
    assert codec.u_resolution == (1e-4, 1e-4, 1e-4)
    assert codec.position_resolution == (1e-4, 1e-5, 1e-5)


def test_resolution_is_fine_for_the_controller(codec: Codec) -> None:
    # |k_p * e| < u_tilde keeps a valve closed (eq 29, 34): the closed band is u_tilde / k_p
    # (0.5 mm on the knuckle). One position step must be a small fraction of it.
    ctrl = load_node_params("kbcrane_control_node")
    for res, kp in zip(codec.position_resolution, ctrl["k_p"], strict=True):
        band = ctrl["u_tilde"] / kp
        assert res <= band / 20, (res, band)


u_values = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(u=st.tuples(u_values, u_values, u_values), counter=st.integers(0, 1000))
def test_command_round_trip(codec: Codec, u: tuple[float, float, float], counter: int) -> None:
    msg = codec.encode_command(u, counter)
    assert msg.arbitration_id == 0x100 and len(msg.data) == 8 and not msg.is_extended_id
    out = codec.decode_command(msg)
    assert isinstance(out, CommandSample)
    assert out.mode is CmdMode.RUN and out.counter == counter % 16
    for a, b in zip(u, out.u, strict=True):
        assert abs(a - b) <= 0.5e-4 + 1e-12  # rounding to the nearest step


@settings(max_examples=200, deadline=None)
@given(u=st.tuples(*[st.floats(allow_nan=True, allow_infinity=True)] * 3))
def test_command_saturation_and_nan(codec: Codec, u: tuple[float, float, float]) -> None:
    out = codec.decode_command(codec.encode_command(u, 0))
    assert isinstance(out, CommandSample)
    for a, b in zip(u, out.u, strict=True):
        assert -1.0 <= b <= 1.0
        if math.isnan(a):
            assert b == 0.0
        elif a >= 1.0:
            assert b == 1.0
        elif a <= -1.0:
            assert b == -1.0


def test_neutral_frame_is_an_explicit_zero(codec: Codec) -> None:
    for mode in (CmdMode.NEUTRAL, CmdMode.ESTOP):
        msg = codec.neutral_command(5, mode)
        assert len(msg.data) == 8  # a real frame, not silence
        out = codec.decode_command(msg)
        assert isinstance(out, CommandSample) and out.u == (0.0, 0.0, 0.0) and out.mode is mode
        raw = codec.cmd.msg.decode(msg.data, scaling=False)
        assert raw["ValveSlew"] == raw["ValveMain"] == raw["ValveKnuckle"] == 0
    # A non-RUN mode forces zero whatever u says; RUN is never a neutral mode.
    assert codec.decode_command(codec.encode_command((1, 1, 1), 0, CmdMode.ESTOP)).u == (0.0, 0.0, 0.0)
    assert codec.decode_command(codec.neutral_command(0, CmdMode.RUN)).mode is CmdMode.NEUTRAL


def _positions(codec: Codec):  # type: ignore[no-untyped-def]
    cfg = codec.config
    out = []
    for i, name in enumerate(cfg.position_signals):
        lo, hi = codec.sensor.raw_range[name]
        s = codec.sensor.sig[name]
        a = cfg.position_offset[i] + cfg.position_sign[i] * (lo * s.scale + s.offset)
        b = cfg.position_offset[i] + cfg.position_sign[i] * (hi * s.scale + s.offset)
        out.append(st.floats(min_value=min(a, b), max_value=max(a, b), allow_nan=False))
    return st.tuples(*out)


@settings(max_examples=200, deadline=None)
@given(
    data=st.data(),
    counter=st.integers(0, 15),
    valid=st.tuples(st.booleans(), st.booleans(), st.booleans()),
    neutral=st.booleans(),
)
def test_sensor_round_trip_full_range(
    codec: Codec, data: st.DataObject, counter: int, valid: tuple[bool, bool, bool], neutral: bool
) -> None:
    x = data.draw(_positions(codec))
    out = codec.decode_sensor(codec.encode_sensor(x, counter, valid=valid, outputs_neutral=neutral))
    assert isinstance(out, SensorSample)
    assert out.valid == valid and out.outputs_neutral is neutral and out.counter == counter
    for a, b, res in zip(x, out.position, codec.position_resolution, strict=True):
        assert abs(a - b) <= res / 2 + 1e-9


def test_sensor_scaling_offsets_to_actuator_space(codec: Codec) -> None:
    # Stroke 0.2 m from retracted = pin-to-pin 1.30 + 0.2 = 1.50 m on the main cylinder.
    msg = codec.encode_sensor((0.1, 1.5, 1.4), 0)
    raw = codec.sensor.msg.decode(msg.data, scaling=False)
    assert raw["SlewAngle"] == 1000 and raw["MainStroke"] == 20000 and raw["KnuckleStroke"] == 20000


def test_sensor_saturates_outside_the_dbc_range(codec: Codec) -> None:
    out = codec.decode_sensor(codec.encode_sensor((10.0, 0.0, 5.0), 0))
    assert isinstance(out, SensorSample)
    assert out.position[0] == pytest.approx(3.2767)
    assert out.position[1] == pytest.approx(1.30)  # stroke clipped at 0
    assert out.position[2] == pytest.approx(1.20 + 0.65535)


def test_bad_checksum_length_id_and_counter(codec: Codec) -> None:
    msg = codec.encode_sensor((0.0, 1.5, 1.4), 3)
    for i in range(8):  # any single corrupted byte is caught
        bad = can.Message(arbitration_id=msg.arbitration_id, data=bytearray(msg.data), is_extended_id=False)
        bad.data[i] ^= 0x01
        assert codec.decode_sensor(bad) is Status.BAD_CHECKSUM
    moved = can.Message(arbitration_id=0x181, data=msg.data, is_extended_id=False)
    assert codec.decode_sensor(moved) is Status.UNKNOWN_ID
    assert codec.decode(moved) is Status.UNKNOWN_ID
    # The data ID in the CRC: the same payload under the command ID does not pass.
    assert (
        codec.decode_command(can.Message(arbitration_id=0x100, data=msg.data, is_extended_id=False))
        is Status.BAD_CHECKSUM
    )
    short = can.Message(arbitration_id=0x180, data=msg.data[:7], is_extended_id=False)
    assert codec.decode_sensor(short) is Status.BAD_LENGTH
    err = can.Message(arbitration_id=0x180, data=msg.data, is_error_frame=True)
    assert codec.decode_sensor(err) is Status.NOT_DATA
    assert isinstance(codec.decode_sensor(msg, last_counter=2), SensorSample)
    assert codec.decode_sensor(msg, last_counter=3) is Status.WRONG_COUNTER  # repeated
    assert codec.decode_sensor(msg, last_counter=3 - 11) is Status.WRONG_COUNTER  # jump 11 > 10


@pytest.mark.parametrize(
    ("last", "now", "ok"),
    [
        (None, 7, True),
        (0, 1, True),
        (15, 0, True),
        (14, 3, True),
        (3, 3, False),
        (0, 6, False),
        (0, 5, True),
        (5, 4, False),
    ],
)
def test_counter_rule(last: int | None, now: int, ok: bool) -> None:
    assert counter_ok(last, now, 16, 5) is ok


def test_status_and_fault_frames(codec: Codec) -> None:
    st_ = codec.decode(codec.encode_status(1, 0x05, 300, 9, supply_voltage=27.6, cmd_timeout_ms=100))
    assert isinstance(st_, IoStatusSample)
    assert (st_.state, st_.faults, st_.cmd_error_count, st_.cmd_timeout_ms, st_.counter) == (1, 5, 300 % 256, 100, 9)
    assert st_.supply_voltage == pytest.approx(27.6)
    f = codec.decode(codec.encode_fault(FaultKind.BAD_CHECKSUM, 0.25))
    assert isinstance(f, FaultRequest) and f.kind is FaultKind.BAD_CHECKSUM and f.duration == pytest.approx(0.25)


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"position_offset": (0.0, 1.3)}, "position_offset has 2 values"),
        ({"position_sign": (1.0, 2.0, 1.0)}, "position_sign must be 1 or -1"),
        ({"command_signals": ("ValveSlew", "ValveMain", "Nope")}, "no signal 'Nope'"),
        ({"dbc_path": "/nonexistent.dbc"}, "cannot load DBC"),
        ({"sensor_frame": "NOPE"}, "no message 'NOPE'"),
        ({"sensor_id": 0x100}, "distinct IDs"),
        ({"max_counter_jump": 0}, "max_counter_jump"),
        (
            {"position_offset": (0.0, 1.0, 1.2), "position_min": (-1.5, 1.32, 1.22), "position_max": (1.5, 1.68, 1.58)},
            "main: position range",
        ),
    ],
)
def test_bad_configuration_names_the_problem(change: dict, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        Codec(replace(CodecConfig(), **change))


def test_from_params_rejects_bad_types() -> None:
    with pytest.raises(ConfigError, match="position_offset"):
        CodecConfig.from_params({"position_offset": "abc"})
    with pytest.raises(ConfigError, match="command_id"):
        CodecConfig.from_params({"command_id": 1.5})
    assert CodecConfig.from_params({"dbc_path": "config/kbcrane_io.dbc"}).dbc_path == str(default_dbc_file())
    assert CodecConfig.from_params({"dbc_path": ""}).dbc_path == str(default_dbc_file())


def test_frame_ids_from_parameters(codec: Codec) -> None:
    c = Codec(replace(codec.config, command_id=0x210, sensor_id=0x290))
    msg = c.encode_command((0.5, 0, 0), 1)
    assert msg.arbitration_id == 0x210 and isinstance(c.decode_command(msg), CommandSample)
    assert codec.decode_command(msg) is Status.UNKNOWN_ID

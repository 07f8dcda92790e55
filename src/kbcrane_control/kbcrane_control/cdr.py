"""Decode the two 1 kHz input messages straight from their serialized (CDR) bytes.

Why: rclpy builds a Python message object on every take, field by field with Python-level
checks. Measured on this machine: ``take_message`` of a 3-joint sensor_msgs/JointState costs
~90 us as an object and ~18 us as raw bytes; decoding the few fields the controller needs from
the bytes costs a few us. At 1 kHz with two inputs that is ~13 % of a core saved, on a graph
that must fit on 2 cores (docs ros-from-pypi).

Format: OMG CDR (XCDR1, what Fast DDS and rmw_fastrtps_cpp write for ROS 2 types): a 4-byte
encapsulation header (0x00 0x01 little endian, 0x00 0x00 big endian), then the fields in .msg
order; primitives aligned to their size relative to the end of the header; strings as uint32
length (including the NUL) + bytes; sequences as uint32 count + elements.

Only the fields the controller uses are returned. Any malformed buffer raises
:class:`CdrError` (the node counts it and ignores the message). Pure Python; no rclpy.
"""

from __future__ import annotations

import struct

_U32 = {"<": struct.Struct("<I"), ">": struct.Struct(">I")}
_STAMP = {"<": struct.Struct("<iI"), ">": struct.Struct(">iI")}


class CdrError(ValueError):
    """The bytes are not a CDR encoding of the expected message."""


def _endian(buf: bytes) -> str:
    if len(buf) < 4 or buf[0] != 0:
        raise CdrError("not a CDR buffer (bad encapsulation header)")
    if buf[1] == 1:
        return "<"
    if buf[1] == 0:
        return ">"
    raise CdrError(f"unsupported CDR encapsulation {buf[1]}")


def _align(off: int, size: int) -> int:
    # Alignment is relative to the first byte after the 4-byte encapsulation header.
    rel = off - 4
    return off + (-rel) % size


def _header(buf: bytes, e: str) -> tuple[int, int]:
    """std_msgs/Header at the start: returns (stamp in ns, offset after it)."""
    sec, nsec = _STAMP[e].unpack_from(buf, 4)
    (slen,) = _U32[e].unpack_from(buf, 12)
    return sec * 1_000_000_000 + nsec, 16 + slen


def _doubles(buf: bytes, off: int, e: str) -> tuple[tuple[float, ...], int]:
    off = _align(off, 4)
    (count,) = _U32[e].unpack_from(buf, off)
    off += 4
    if count:
        off = _align(off, 8)
    end = off + 8 * count
    if end > len(buf):
        raise CdrError("sequence runs past the end of the buffer")
    return struct.unpack_from(f"{e}{count}d", buf, off), end


def decode_joint_state(buf: bytes) -> tuple[int, list[str], tuple[float, ...]]:
    """sensor_msgs/JointState -> (header stamp [ns], name, position). Velocity/effort unread.

    :raises CdrError: on a malformed buffer.
    """
    try:
        e = _endian(buf)
        stamp, off = _header(buf, e)
        off = _align(off, 4)
        (count,) = _U32[e].unpack_from(buf, off)
        off += 4
        if count > 1024:
            raise CdrError(f"implausible name count {count}")
        names = []
        u32 = _U32[e]
        for _ in range(count):
            off = _align(off, 4)
            (slen,) = u32.unpack_from(buf, off)
            off += 4
            if slen == 0 or off + slen > len(buf):
                raise CdrError("bad string in name")
            names.append(buf[off:off + slen - 1].decode())
            off += slen
        position, _ = _doubles(buf, off, e)
        return stamp, names, position
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f"malformed JointState: {exc}") from exc


def decode_actuator_setpoint(buf: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...]]:
    """kbcrane_msgs/ActuatorSetpoint -> (header stamp [ns], position, velocity).

    :raises CdrError: on a malformed buffer.
    """
    try:
        e = _endian(buf)
        stamp, off = _header(buf, e)
        position, off = _doubles(buf, off, e)
        velocity, off = _doubles(buf, off, e)
        return stamp, position, velocity
    except struct.error as exc:
        raise CdrError(f"malformed ActuatorSetpoint: {exc}") from exc

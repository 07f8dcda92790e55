"""Read fields straight from serialized (CDR) ROS 2 message bytes: the primitives.

Why: building a Python message object from bytes costs far more than reading the few fields a
caller needs (figures in ``bench/results.md``). The controller's 1 kHz
inputs and the recording reader (:mod:`kbcrane_cli.recording_decode`) decode with the message
decoders at the end of this module: one set for both.

Format: OMG CDR (XCDR1, what Fast DDS and rmw_fastrtps_cpp write for ROS 2 types, and what MCAP
files with ``message_encoding: cdr`` hold): a 4-byte encapsulation header (0x00 0x01 little
endian, 0x00 0x00 big endian), then the fields in .msg order; primitives aligned to their size
relative to the end of the header; strings as uint32 length (including the NUL) + bytes;
sequences as uint32 count + elements.

Each reader takes ``(buf, off, e)`` and returns ``(value, offset after it)``; ``e`` is the
``struct`` byte-order character from :func:`endian`. Out-of-range reads raise ``struct.error``
or :class:`CdrError`; callers turn both into :class:`CdrError`. Pure Python; no rclpy.
"""

from __future__ import annotations

import struct

U32 = {"<": struct.Struct("<I"), ">": struct.Struct(">I")}
_STAMP = {"<": struct.Struct("<iI"), ">": struct.Struct(">iI")}

#: Longest string sequence accepted (names of a JointState): a guard against garbage counts.
MAX_STRINGS = 1024


class CdrError(ValueError):
    """The bytes are not a CDR encoding of the expected message."""


def endian(buf: bytes) -> str:
    """The byte order of ``buf`` from its encapsulation header: ``"<"`` or ``">"``.

    :raises CdrError: not a plain-CDR header.
    """
    if len(buf) < 4 or buf[0] != 0:
        raise CdrError("not a CDR buffer (bad encapsulation header)")
    if buf[1] == 1:
        return "<"
    if buf[1] == 0:
        return ">"
    raise CdrError(f"unsupported CDR encapsulation {buf[1]}")


def align(off: int, size: int) -> int:
    """``off`` rounded up to a multiple of ``size`` counted from the end of the 4-byte header."""
    rel = off - 4
    return off + (-rel) % size


def header(buf: bytes, e: str) -> tuple[int, int]:
    """std_msgs/Header at the start of the message: (stamp [ns], offset after frame_id)."""
    sec, nsec = _STAMP[e].unpack_from(buf, 4)
    (slen,) = U32[e].unpack_from(buf, 12)
    end = 16 + slen
    if end > len(buf):
        raise CdrError("frame_id runs past the end of the buffer")
    return sec * 1_000_000_000 + nsec, end


def doubles(buf: bytes, off: int, e: str) -> tuple[tuple[float, ...], int]:
    """A float64[] sequence at ``off``."""
    off = align(off, 4)
    (count,) = U32[e].unpack_from(buf, off)
    off += 4
    if count:
        off = align(off, 8)
    end = off + 8 * count
    if end > len(buf):
        raise CdrError("sequence runs past the end of the buffer")
    return struct.unpack_from(f"{e}{count}d", buf, off), end


def strings(buf: bytes, off: int, e: str) -> tuple[list[str], int]:
    """A string[] sequence at ``off`` (UTF-8)."""
    off = align(off, 4)
    u32 = U32[e]
    (count,) = u32.unpack_from(buf, off)
    off += 4
    if count > MAX_STRINGS:
        raise CdrError(f"implausible string count {count}")
    out = []
    for _ in range(count):
        off = align(off, 4)
        (slen,) = u32.unpack_from(buf, off)
        off += 4
        if slen == 0 or off + slen > len(buf):
            raise CdrError("bad string in sequence")
        out.append(buf[off:off + slen - 1].decode())
        off += slen
    return out, off


def uint32(buf: bytes, off: int, e: str) -> tuple[int, int]:
    """A uint32 at ``off``."""
    off = align(off, 4)
    return U32[e].unpack_from(buf, off)[0], off + 4


def uint8(buf: bytes, off: int) -> tuple[int, int]:
    """A uint8 (or bool) at ``off``."""
    if off >= len(buf):
        raise CdrError("uint8 past the end of the buffer")
    return buf[off], off + 1


def _malformed(what: str, exc: Exception) -> CdrError:
    return CdrError(f"malformed {what}: {exc}")


def decode_joint_state(buf: bytes) -> tuple[int, list[str], tuple[float, ...], tuple[float, ...]]:
    """sensor_msgs/JointState -> (stamp [ns], name, position, velocity). Effort unread.

    :raises CdrError: on a malformed buffer.
    """
    try:
        e = endian(buf)
        stamp, off = header(buf, e)
        names, off = strings(buf, off, e)
        position, off = doubles(buf, off, e)
        velocity, _ = doubles(buf, off, e)
        return stamp, names, position, velocity
    except (struct.error, UnicodeDecodeError) as exc:
        raise _malformed("JointState", exc) from exc


def decode_actuator_setpoint(buf: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...], bool, int]:
    """kbcrane_msgs/ActuatorSetpoint -> (stamp [ns], position, velocity, moving, goal_id).

    :raises CdrError: on a malformed buffer.
    """
    try:
        e = endian(buf)
        stamp, off = header(buf, e)
        position, off = doubles(buf, off, e)
        velocity, off = doubles(buf, off, e)
        goal_id, off = uint32(buf, off, e)
        _segment, off = uint32(buf, off, e)
        moving, _ = uint8(buf, off)
        return stamp, position, velocity, bool(moving), goal_id
    except struct.error as exc:
        raise _malformed("ActuatorSetpoint", exc) from exc


def _valve_command_head(buf: bytes, e: str) -> tuple[int, tuple[float, ...], tuple[float, ...], int, int]:
    stamp, off = header(buf, e)
    u, off = doubles(buf, off, e)
    u_raw, off = doubles(buf, off, e)
    state, off = uint8(buf, off)
    return stamp, u, u_raw, state, off


def decode_valve_command(buf: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...], int]:
    """kbcrane_msgs/ValveCommand -> (stamp [ns], u, u_raw, state). The later fields are unread
    (the recorder's and the controller's 1 kHz paths need no more).

    :raises CdrError: on a malformed buffer.
    """
    try:
        stamp, u, u_raw, state, _ = _valve_command_head(buf, endian(buf))
        return stamp, u, u_raw, state
    except struct.error as exc:
        raise _malformed("ValveCommand", exc) from exc


def decode_valve_command_all(buf: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...], int,
                                                  tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """kbcrane_msgs/ValveCommand -> (stamp [ns], u, u_raw, state, position_reference,
    velocity_reference, position_error): every field.

    :raises CdrError: on a malformed buffer.
    """
    try:
        e = endian(buf)
        stamp, u, u_raw, state, off = _valve_command_head(buf, e)
        x_ref, off = doubles(buf, off, e)
        v_ref, off = doubles(buf, off, e)
        error, _ = doubles(buf, off, e)
        return stamp, u, u_raw, state, x_ref, v_ref, error
    except struct.error as exc:
        raise _malformed("ValveCommand", exc) from exc

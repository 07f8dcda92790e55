"""Decode the two 1 kHz input messages straight from their serialized (CDR) bytes.

Why: rclpy builds a Python message object on every take, field by field with Python-level
checks. Measured on this machine: ``take_message`` of a 3-joint sensor_msgs/JointState costs
~90 us as an object and ~18 us as raw bytes; decoding the few fields the controller needs from
the bytes costs a few us. At 1 kHz with two inputs that is ~13 % of a core saved, on a graph
that must fit on 2 cores (docs ros-from-pypi).

Format and primitives: :mod:`kbcrane_path.cdr` (plain CDR, XCDR1, as Fast DDS writes it).

Only the fields the controller uses are returned. Any malformed buffer raises
:class:`CdrError` (the node counts it and ignores the message). Pure Python; no rclpy.
"""

from __future__ import annotations

import struct

from kbcrane_path.cdr import CdrError, doubles, endian, header, strings

__all__ = ["CdrError", "decode_actuator_setpoint", "decode_joint_state"]


def decode_joint_state(buf: bytes) -> tuple[int, list[str], tuple[float, ...]]:
    """sensor_msgs/JointState -> (header stamp [ns], name, position). Velocity/effort unread.

    :raises CdrError: on a malformed buffer.
    """
    try:
        e = endian(buf)
        stamp, off = header(buf, e)
        names, off = strings(buf, off, e)
        position, _ = doubles(buf, off, e)
        return stamp, names, position
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f"malformed JointState: {exc}") from exc


def decode_actuator_setpoint(buf: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...]]:
    """kbcrane_msgs/ActuatorSetpoint -> (header stamp [ns], position, velocity).

    :raises CdrError: on a malformed buffer.
    """
    try:
        e = endian(buf)
        stamp, off = header(buf, e)
        position, off = doubles(buf, off, e)
        velocity, off = doubles(buf, off, e)
        return stamp, position, velocity
    except struct.error as exc:
        raise CdrError(f"malformed ActuatorSetpoint: {exc}") from exc

"""Fast decoders for the three 1 kHz streams of a kbcrane recording, gated by the stored schema.

Why: mcap_ros2's generic decoder builds a Python object per message (figures in ``bench/results.md``). ``kbcrane plot`` of
a long run on the real crane, and every end-to-end test, read such files. These decoders read
only the fields :func:`kbcrane_cli.recording.load_run` keeps, straight from the CDR bytes.

A decoder is used for a channel only when the file's schema says it applies: the schema name
matches and the top-level fields of the stored ``ros2msg`` definition begin with the fields the
decoder reads, in order (kbcrane appends new fields at the end, so a file recorded before a
field was added still qualifies). Anything else falls back to the generic decoder.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from kbcrane_base.cdr import CdrError, decode_actuator_setpoint, decode_joint_state, decode_valve_command

#: What a decoder returns: the values load_run keeps for the role, header stamp [ns] first.
Decoded = tuple[Any, ...]


decode_state = decode_joint_state
decode_setpoint = decode_actuator_setpoint
decode_command = decode_valve_command


#: schema name -> (the leading top-level fields as (type, name), the decoder).
_HEADER = ("std_msgs/Header", "header")
DECODERS: dict[str, tuple[tuple[tuple[str, str], ...], Callable[[bytes], Decoded]]] = {
    "sensor_msgs/msg/JointState": (
        (_HEADER, ("string[]", "name"), ("float64[]", "position"), ("float64[]", "velocity")), decode_state),
    "kbcrane_msgs/msg/ActuatorSetpoint": (
        (_HEADER, ("float64[]", "position"), ("float64[]", "velocity"), ("uint32", "goal_id"),
         ("uint32", "segment"), ("bool", "moving")), decode_setpoint),
    "kbcrane_msgs/msg/ValveCommand": (
        (_HEADER, ("float64[]", "u"), ("float64[]", "u_raw"), ("uint8", "state")), decode_command),
}


def _canonical_type(t: str) -> str:
    # ros2msg text may name a type with or without the "msg" part, or bare for Header
    # (rosidl accepts "Header" and "std_msgs/Header"; mcap writers store the .msg as written).
    if t == "Header":
        return "std_msgs/Header"
    parts = t.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return f"{parts[0]}/{parts[2]}"
    return t


def top_level_fields(schema_text: str) -> list[tuple[str, str]]:
    """The (type, name) fields of the top-level message of a ``ros2msg`` schema.

    Stops at the first ``====`` separator (the nested definitions follow it); skips comments,
    blank lines and constants (``type NAME=value``); drops default values (``type name value``).
    """
    fields = []
    for raw in schema_text.splitlines():
        if raw.startswith("==="):
            break
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) < 2 or "=" in line:
            continue  # a constant (type NAME=value), or not a field line
        fields.append((_canonical_type(parts[0]), parts[1]))
    return fields


def decoder_for(schema_name: str, schema_encoding: str, schema_text: str) -> Callable[[bytes], Decoded] | None:
    """The fast decoder for a channel with this schema, or None to use the generic one."""
    entry = DECODERS.get(schema_name)
    if entry is None or schema_encoding != "ros2msg":
        return None
    expected, decode = entry
    fields = top_level_fields(schema_text)
    if tuple(fields[: len(expected)]) != expected:
        return None
    return decode


def safe_decode(decode: Callable[[bytes], Decoded], buf: bytes) -> Decoded:
    """``decode(buf)`` with every malformed-buffer error as :class:`CdrError`."""
    try:
        return decode(buf)
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f"malformed message: {exc}") from exc

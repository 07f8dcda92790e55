"""Read a kbcrane MCAP recording (``kbcrane record``, the sim's or the real crane's) into arrays.

Decoding needs no ROS message packages: the three 1 kHz streams go through the CDR decoders of
:mod:`kbcrane_cli.recording_decode` when the file's schema qualifies (checked once per channel
against the generic decoder), everything else through ``mcap_ros2``'s decoder with the schemas
stored in the file. Imports neither rclpy nor message packages.

Times: each sample's ``header.stamp`` (the time the value refers to; the path node stamps the
setpoint with the time it is for, the sim/hw node the measurement time), or the log (receive)
time when a publisher left the stamp zero. All times are returned in seconds from ``t0_ns``.
"""

from __future__ import annotations

import math
import struct
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kbcrane_base.cdr import CdrError

from .recording_decode import decoder_for, safe_decode

#: Topic names relative to the crane namespace, by role.
TOPICS = {
    "state": "actuator_state",
    "setpoint": "setpoint",
    "command": "valve_command",
    "status": "path_status",
    "payload": "payload_state",
}

#: payload_state's entries: the rope's angle from vertical, slew-fixed frame [rad].
SWAY_NAMES = ("sway_radial", "sway_tangential")


class RecordingError(ValueError):
    """The file is missing, not MCAP, or has none of the kbcrane topics (message says which)."""


@dataclass
class RunData:
    """Arrays from one recording; columns in the configured actuator order.

    Times ``*_t`` [s] since ``t0_ns``; positions [rad or m]; velocities [rad/s or m/s];
    valve inputs -1..1. Velocity arrays are NaN where the publisher sent none.
    """

    path: str
    namespace: str
    t0_ns: int
    names: tuple[str, ...]
    state_t: np.ndarray
    state_x: np.ndarray
    state_v: np.ndarray
    sp_t: np.ndarray
    sp_x: np.ndarray
    sp_v: np.ndarray
    sp_moving: np.ndarray
    sp_goal: np.ndarray
    cmd_t: np.ndarray
    cmd_u: np.ndarray
    cmd_u_raw: np.ndarray
    cmd_state: np.ndarray
    #: (t [s], state, goal_id, message) per path_status message.
    status: list[tuple[float, int, int, str]] = field(default_factory=list)
    #: messages per topic in the file (all topics, also unused ones).
    counts: dict[str, int] = field(default_factory=dict)
    #: messages skipped because their arrays did not have one value per actuator.
    malformed: int = 0
    #: payload_state when recorded (a payload on a rope): times [s], angles and rates (S, 2)
    #: [rad, rad/s] in SWAY_NAMES order; empty otherwise.
    payload_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    payload_x: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    payload_v: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def n(self) -> int:
        return len(self.names)


def find_namespace(topics: list[str], ns: str | None = None) -> str:
    """The crane namespace of a recording: given, or the one prefix of ``*/actuator_state`` etc.

    :raises RecordingError: when none, or several without ``ns``.
    """
    if ns is not None:
        ns = "/" + ns.strip("/") if ns.strip("/") else ""
        return ns
    found = set()
    for t in topics:
        for rel in ("actuator_state", "setpoint", "valve_command"):
            if t.endswith("/" + rel):
                found.add(t[: -len(rel) - 1])
    if not found:
        raise RecordingError("no kbcrane topics (*/actuator_state, */setpoint, */valve_command) in the file")
    if len(found) > 1:
        raise RecordingError(f"several crane namespaces in the file: {sorted(found)}; pick one with --ns")
    return found.pop()


def _stamp_ns(msg: object) -> int:
    """The header stamp of a decoded message [ns], 0 when it has none."""
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    sec, nanosec = getattr(stamp, "sec", None), getattr(stamp, "nanosec", None)
    if not isinstance(sec, int) or not isinstance(nanosec, int):
        return 0  # no header, or not the standard one: the caller uses the log time
    return sec * 1_000_000_000 + nanosec


def _generic_values(role: str, msg: Any) -> tuple[Any, ...]:
    """The values load_run keeps, from a message object: the same tuple the fast decoders give."""
    stamp = _stamp_ns(msg)
    if role in ("state", "payload"):
        return stamp, list(msg.name), tuple(msg.position), tuple(msg.velocity)
    if role == "setpoint":
        return stamp, tuple(msg.position), tuple(msg.velocity), bool(msg.moving), int(msg.goal_id)
    if role == "command":
        return stamp, tuple(msg.u), tuple(msg.u_raw), int(msg.state)
    return stamp, int(msg.state), int(msg.goal_id), str(msg.message)


def _same(a: Any, b: Any) -> bool:
    """Equal, with NaN equal to NaN (valve_command and setpoints carry NaN on purpose)."""
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


class _ChannelDecoder:
    """Bytes of one channel -> the tuple load_run keeps (stamp [ns] first, 0 when unstamped).

    The fast CDR decoder of :mod:`kbcrane_cli.recording_decode` where the schema qualifies,
    checked once against the generic decoder on the channel's first message; mcap_ros2's
    generic decoder otherwise, and for any message the fast one cannot read.
    """

    def __init__(self, role: str, schema: Any, channel: Any) -> None:
        from mcap_ros2.decoder import DecoderFactory

        self.role = role
        self._topic = channel.topic
        self._generic = DecoderFactory().decoder_for(channel.message_encoding, schema)
        self._fast = None
        if schema is not None and channel.message_encoding == "cdr":
            self._fast = decoder_for(schema.name, schema.encoding, schema.data.decode(errors="replace"))
        self._checked = False

    def _slow(self, data: bytes) -> tuple[Any, ...]:
        if self._generic is None:
            raise RecordingError(f"{self._topic}: no ros2msg schema to decode it with")
        return _generic_values(self.role, self._generic(data))

    def __call__(self, data: bytes) -> tuple[Any, ...]:
        if self._fast is not None:
            try:
                fast = safe_decode(self._fast, data)
            except CdrError:
                return self._slow(data)
            if self._checked:
                return fast
            self._checked = True
            slow = self._slow(data)
            if _same(fast, slow):
                return fast
            self._fast = None  # the schema said yes, the bytes say no: trust the generic decoder
            return slow
        return self._slow(data)


def load_run(path: str | Path, ns: str | None = None) -> RunData:
    """Read a recording into :class:`RunData`.

    :param ns: crane namespace (default: detected from the topic names).
    :raises RecordingError: unreadable file, no kbcrane topics, or no actuator_state and setpoint.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    p = Path(path)
    try:
        f = p.open("rb")
    except OSError as exc:
        raise RecordingError(f"{p}: cannot open ({exc.strerror or exc})") from None
    with f:
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                raise RecordingError(f"{p}: no summary section (an unfinished recording?)")
            counts = {
                ch.topic: int((summary.statistics.channel_message_counts if summary.statistics else {}).get(cid, 0))
                for cid, ch in summary.channels.items()
            }
            namespace = find_namespace(list(counts), ns)
            want = {f"{namespace}/{rel}": role for role, rel in TOPICS.items()}
            rows: dict[str, list] = defaultdict(list)
            names: tuple[str, ...] = ()
            decoders: dict[int, _ChannelDecoder] = {}
            # File order, not log-time order: the rows are sorted by stamp below anyway, and the
            # reader's time-ordered merge is a sizeable part of the load time (figures:
            # docs/measurements.md, 'Recording').
            for schema, channel, message in reader.iter_messages(topics=list(want), log_time_order=False):
                dec = decoders.get(channel.id)
                if dec is None:
                    dec = decoders[channel.id] = _ChannelDecoder(want[channel.topic], schema, channel)
                values = dec(message.data)
                t = values[0] if values[0] > 0 else message.log_time
                if dec.role == "state":
                    if not names and values[1]:
                        names = tuple(values[1])
                    rows["state"].append((t, values[2], values[3]))
                elif dec.role == "payload":
                    rows["payload"].append((t, values[2], values[3]))
                else:
                    rows[dec.role].append((t, *values[1:]))
        except McapError as exc:
            raise RecordingError(f"{p}: not a readable MCAP file ({exc})") from None
        except (ValueError, EOFError, OSError, struct.error, KeyError, IndexError) as exc:
            if isinstance(exc, RecordingError):
                raise
            raise RecordingError(f"{p}: not a readable MCAP file ({exc})") from None
    if not rows["state"] or not rows["setpoint"]:
        missing = [f"{namespace}/{TOPICS[r]}" for r in ("state", "setpoint") if not rows[r]]
        raise RecordingError(f"{p}: no messages on {', '.join(missing)}")
    n = len(rows["setpoint"][0][1]) or len(rows["state"][0][1])
    if not names or len(names) != n:
        names = tuple(f"actuator{i}" for i in range(n))
    firsts = [rows[r][0][0] for r in ("state", "setpoint", "command") if rows[r]]
    t0 = min(firsts)
    malformed = 0

    def arr(role: str, idx: int, width: int | None) -> np.ndarray:
        data = rows[role]
        if width is None:
            return np.array([r[idx] for r in data])
        column = [r[idx] for r in data]
        if all(len(c) == width for c in column):
            return np.array(column, dtype=float).reshape(len(data), width)
        out = np.full((len(data), width), np.nan)  # some rows left an optional field empty
        for i, r in enumerate(data):
            if len(r[idx]) == width:
                out[i] = r[idx]
        return out

    def keep(role: str, fields: tuple[int, ...], optional: tuple[int, ...] = ()) -> None:
        nonlocal malformed
        good = [
            r for r in rows[role] if all(len(r[i]) == n for i in fields) and all(len(r[i]) in (0, n) for i in optional)
        ]
        malformed += len(rows[role]) - len(good)
        good.sort(key=lambda r: r[0])
        rows[role] = good

    keep("state", (1,), (2,))
    keep("setpoint", (1,), (2,))
    keep("command", (1,), (2,))
    payload = sorted((r for r in rows["payload"] if len(r[1]) == 2 and len(r[2]) in (0, 2)), key=lambda r: r[0])
    malformed += len(rows["payload"]) - len(payload)
    rows["payload"] = [(r[0], r[1], r[2] if len(r[2]) == 2 else (math.nan, math.nan)) for r in payload]

    def times(role: str) -> np.ndarray:
        return (np.array([r[0] for r in rows[role]], dtype=np.int64) - t0) / 1e9

    return RunData(
        path=str(p),
        namespace=namespace,
        t0_ns=int(t0),
        names=names,
        state_t=times("state"),
        state_x=arr("state", 1, n),
        state_v=arr("state", 2, n),
        sp_t=times("setpoint"),
        sp_x=arr("setpoint", 1, n),
        sp_v=arr("setpoint", 2, n),
        sp_moving=np.array([r[3] for r in rows["setpoint"]], dtype=bool),
        sp_goal=np.array([r[4] for r in rows["setpoint"]], dtype=np.int64),
        cmd_t=times("command"),
        cmd_u=arr("command", 1, n),
        cmd_u_raw=arr("command", 2, n),
        cmd_state=np.array([r[3] for r in rows["command"]], dtype=np.int64),
        status=[((r[0] - t0) / 1e9, r[1], r[2], r[3]) for r in sorted(rows["status"], key=lambda r: r[0])],
        counts=counts,
        malformed=malformed,
        payload_t=times("payload"),
        payload_x=np.array([r[1] for r in rows["payload"]], dtype=float).reshape(-1, 2),
        payload_v=np.array([r[2] for r in rows["payload"]], dtype=float).reshape(-1, 2),
    )

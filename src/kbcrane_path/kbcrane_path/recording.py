"""Read a kbcrane MCAP recording (``kbcrane record``, the sim's or the real crane's) into arrays.

Decoding uses ``mcap_ros2``'s decoder with the schemas stored in the file, so no ROS message
packages are needed (measured here: about 28 us per 1 kHz-stream message, as fast as
``rclpy.serialization.deserialize_message``). Imports neither rclpy nor message packages.

Times: each sample's ``header.stamp`` (the time the value refers to; the path node stamps the
setpoint with the time it is for, the sim/hw node the measurement time), or the log (receive)
time when a publisher left the stamp zero. All times are returned in seconds from ``t0_ns``.
"""

from __future__ import annotations

import struct
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Topic names relative to the crane namespace, by role.
TOPICS = {
    "state": "actuator_state",
    "setpoint": "setpoint",
    "command": "valve_command",
    "status": "path_status",
}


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


def _stamp_ns(msg: object, log_time: int) -> int:
    header = getattr(msg, "header", None)
    if header is not None:
        ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
        if ns > 0:
            return ns
    return log_time


def load_run(path: str | Path, ns: str | None = None) -> RunData:
    """Read a recording into :class:`RunData`.

    :param ns: crane namespace (default: detected from the topic names).
    :raises RecordingError: unreadable file, no kbcrane topics, or no actuator_state and setpoint.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    p = Path(path)
    try:
        f = p.open("rb")
    except OSError as exc:
        raise RecordingError(f"{p}: cannot open ({exc.strerror or exc})") from None
    with f:
        try:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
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
            for _schema, channel, message, msg in reader.iter_decoded_messages(topics=list(want)):
                role = want[channel.topic]
                t = _stamp_ns(msg, message.log_time)
                if role == "state":
                    if not names and msg.name:
                        names = tuple(msg.name)
                    rows[role].append((t, tuple(msg.position), tuple(msg.velocity)))
                elif role == "setpoint":
                    rows[role].append((t, tuple(msg.position), tuple(msg.velocity), bool(msg.moving), int(msg.goal_id)))
                elif role == "command":
                    rows[role].append((t, tuple(msg.u), tuple(msg.u_raw), int(msg.state)))
                else:
                    rows[role].append((t, int(msg.state), int(msg.goal_id), str(msg.message)))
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
        out = np.full((len(data), width), np.nan)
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
    )

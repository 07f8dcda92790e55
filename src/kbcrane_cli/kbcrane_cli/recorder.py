"""Record kbcrane topics to MCAP: raw CDR from the middleware straight to a writer thread.

Why this shape (the 1 kHz streams are three of the five topics):

- Subscriptions are ``raw=True``: rclpy hands the callback the CDR bytes as received, with no
  deserialization to a Python message and no re-serialization (``mcap_ros2``'s ``Writer``
  only encodes Python objects: a decode plus a serialize per message, each costing far more
  than the one ``deque.append`` for raw bytes; figures: docs/measurements.md, 'Recording').
- :meth:`Recorder.poll` (the CLI's main loop, every ~2 ms) takes every waiting message from
  the subscriptions itself, bypassing the executor, and appends ``(channel, log_time,
  publish_time, bytes)`` to a deque; a writer thread drains it, compresses chunks (zstd) and writes the file, so the executor is
  never blocked on disk I/O or compression.
- The file follows the MCAP ``ros2`` profile, as rosbag2's MCAP plugin writes it: profile
  ``ros2``, schema encoding ``ros2msg`` with the complete .msg definition
  (:mod:`kbcrane_cli.msg_defs`), message encoding ``cdr``, channel metadata
  ``offered_qos_profiles`` (the publishers' QoS as rosbag2 YAML). ``log_time`` is the receive
  time, ``publish_time`` the publisher's source timestamp (both system clock, ns).

The writer is ``mcap.writer.Writer`` (the library ``mcap_ros2``'s own writer is built on):
the ``mcap_ros2`` one cannot take already-serialized bytes.
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kbcrane_cli.msg_defs import complete_definition

#: Pending messages the writer may fall behind by before new ones are dropped (and counted):
#: about 60 MB of 1 kHz-stream messages; bounds memory if the disk stalls.
MAX_PENDING = 400_000


@dataclass
class SinkStats:
    """Per-topic message counts written, plus messages dropped on overflow."""

    counts: dict[str, int]
    dropped: int
    max_pending: int


class McapSink:
    """An MCAP file in the ``ros2`` profile fed with serialized (CDR) messages.

    Thread-safe :meth:`put` for a producer (the executor), one writer thread doing all file
    I/O. With ``threaded=False`` :meth:`put` writes synchronously (tests, converters).

    :param path: output file (created/overwritten).
    :param compression: ``"zstd"``, ``"lz4"`` or ``"none"`` (chunk compression).
    """

    def __init__(
        self, path: str | Path, compression: str = "zstd", threaded: bool = True, metadata: dict[str, str] | None = None
    ) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self._file = self.path.open("wb")
        self._writer = Writer(
            self._file,
            compression={"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[
                compression
            ],
        )
        self._writer.start(profile="ros2", library="kbcrane record (mcap-python)")
        if metadata:
            self._writer.add_metadata("kbcrane", dict(metadata))
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, int] = {}  # slot -> mcap channel id
        self._topics: dict[int, str] = {}
        self._seq: dict[int, int] = {}
        self._counts: dict[str, int] = {}
        self._next_slot = 0
        self._slot_lock = threading.Lock()
        self._queue: collections.deque[tuple[int, int, int, Any]] = collections.deque()
        self._dropped = 0
        self._max_pending = 0
        self._closed = False
        self._error: BaseException | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if threaded:
            self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
            self._thread.start()

    # -- producer side -------------------------------------------------------------------
    def add_channel(self, topic: str, type_name: str, qos_yaml: str = "", type_hash: str = "") -> int:
        """Declare a channel; returns the slot to :meth:`put` its messages with.

        :param type_name: ``"pkg/msg/Type"``; its complete .msg definition becomes the schema.
        """
        definition = complete_definition(type_name)  # fail here, in the caller, if missing
        with self._slot_lock:
            slot = self._next_slot
            self._next_slot += 1
        meta = {"offered_qos_profiles": qos_yaml}
        if type_hash:
            meta["topic_type_hash"] = type_hash
        self._enqueue((slot, -1, -1, (topic, type_name, definition, meta)))
        return slot

    def put(self, slot: int, log_time_ns: int, publish_time_ns: int, data: bytes) -> None:
        """Queue one serialized message (cheap: a deque append; the writer thread writes it)."""
        if self._thread is not None and len(self._queue) >= MAX_PENDING:
            self._dropped += 1
            return
        self._enqueue((slot, log_time_ns, publish_time_ns, data))

    def _enqueue(self, item: tuple[int, int, int, Any]) -> None:
        if self._closed:
            return
        self._queue.append(item)
        if self._thread is None:
            self._drain()

    # -- writer side ---------------------------------------------------------------------
    def _write(self, item: tuple[int, int, int, Any]) -> None:
        slot, log_time, publish_time, data = item
        if log_time < 0:
            topic, type_name, definition, meta = data
            schema_id = self._schemas.get(type_name)
            if schema_id is None:
                schema_id = self._writer.register_schema(type_name, "ros2msg", definition.encode())
                self._schemas[type_name] = schema_id
            self._channels[slot] = self._writer.register_channel(topic, "cdr", schema_id, meta)
            self._topics[slot] = topic
            self._seq[slot] = 0
            self._counts.setdefault(topic, 0)
            return
        seq = self._seq[slot] + 1
        self._seq[slot] = seq
        self._writer.add_message(self._channels[slot], log_time, data, publish_time, seq)
        topic = self._topics[slot]
        self._counts[topic] += 1

    def _drain(self) -> None:
        q = self._queue
        self._max_pending = max(self._max_pending, len(q))
        while True:
            try:
                item = q.popleft()
            except IndexError:
                return
            self._write(item)

    def _run(self) -> None:
        try:
            while not self._stop.wait(0.02):
                self._drain()
            self._drain()
        except BaseException as exc:  # noqa: BLE001 - reported by close()
            self._error = exc

    def close(self) -> SinkStats:
        """Write what is queued, finish the file (summary, index) and close it.

        :raises OSError: a write error the writer thread met (disk full, ...).
        """
        if not self._closed:
            if self._thread is not None:
                self._stop.set()
                self._thread.join()
            self._closed = True
            try:
                if self._error is None:
                    self._drain()
                    self._writer.finish()
            finally:
                self._file.close()
            if self._error is not None:
                raise OSError(f"writing {self.path} failed: {self._error}") from self._error
        return SinkStats(dict(self._counts), self._dropped, self._max_pending)

    def pending(self) -> int:
        return len(self._queue)


# -- QoS as rosbag2 writes it ---------------------------------------------------------------
def _duration_yaml(ns: int) -> str:
    return f"\n    sec: {ns // 1_000_000_000}\n    nsec: {ns % 1_000_000_000}"


def qos_profiles_yaml(profiles: Iterable[Any]) -> str:
    """rclpy QoS profiles -> the ``offered_qos_profiles`` YAML of rosbag2 (a list, one per
    publisher; rosbag2 play picks its QoS from it)."""
    out = []
    for q in profiles:

        def name(policy: Any) -> str:
            return policy.name.lower()

        out.append(
            f"- history: {name(q.history)}\n"
            f"  depth: {int(q.depth)}\n"
            f"  reliability: {name(q.reliability)}\n"
            f"  durability: {name(q.durability)}\n"
            f"  deadline:{_duration_yaml(q.deadline.nanoseconds)}\n"
            f"  lifespan:{_duration_yaml(q.lifespan.nanoseconds)}\n"
            f"  liveliness: {name(q.liveliness)}\n"
            f"  liveliness_lease_duration:{_duration_yaml(q.liveliness_lease_duration.nanoseconds)}\n"
            f"  avoid_ros_namespace_conventions: {'true' if q.avoid_ros_namespace_conventions else 'false'}"
        )
    return "\n".join(out) + ("\n" if out else "")


# -- the rclpy side -------------------------------------------------------------------------
@dataclass(frozen=True)
class RecordTopic:
    """A topic to record: absolute name, message class, subscription QoS."""

    name: str
    msg_type: type
    qos: Any


class Recorder:
    """Raw subscriptions on ``node`` for each topic; :meth:`poll` moves what arrived to ``sink``.

    Why polled, not executor callbacks: rclpy's executor costs far more per message than the
    take itself, so recording three 1 kHz streams with raw executor callbacks takes several
    times the CPU of polling, with no message lost in either; under heavy load from other
    processes the gap narrows (``bench/bench_record.py``; figures: docs/measurements.md,
    'Recording'). Depth-100 queues hold 0.1 s of a 1 kHz stream between polls.

    Call :meth:`poll` often (every 1-5 ms), and :meth:`close` before ``sink.close()``.
    """

    def __init__(
        self,
        node: Any,
        sink: McapSink,
        topics: Sequence[RecordTopic],
        on_first_message: Callable[[str], None] | None = None,
    ) -> None:
        from kbcrane_base.polled import PolledSubscription
        from kbcrane_cli.msg_defs import type_name_of

        self.node = node
        self.sink = sink
        self._on_first = on_first_message
        self._entries: list[list[Any]] = []  # [topic, subscription, slot, count]
        for t in topics:
            complete_definition(type_name_of(t.msg_type))  # a missing .msg fails now, before recording
            self._entries.append([t, PolledSubscription(node, t.msg_type, t.name, t.qos, raw=True), -1, 0])

    def _register(self, topic: RecordTopic) -> int:
        from kbcrane_cli.msg_defs import type_name_of

        type_hash = ""
        try:
            # Lazily, at the first message, so the channel carries the QoS of the publishers heard.
            infos = self.node.get_publishers_info_by_topic(topic.name)
            qos_yaml = qos_profiles_yaml(i.qos_profile for i in infos)
            if infos:
                type_hash = str(getattr(infos[0], "topic_type_hash", "") or "")
        except Exception:  # noqa: BLE001 - QoS metadata is best effort; never lose the data for it
            qos_yaml = ""
        if not type_hash.startswith("RIHS"):
            type_hash = ""
        slot = self.sink.add_channel(topic.name, type_name_of(topic.msg_type), qos_yaml, type_hash)
        if self._on_first is not None:
            self._on_first(topic.name)
        return slot

    def poll(self, max_per_topic: int = 10_000) -> int:
        """Take every message waiting on every subscription; returns how many were taken."""
        taken = 0
        put = self.sink.put
        for entry in self._entries:
            topic, sub, slot, count = entry
            got = sub.take_all(max_per_topic)
            if got and slot < 0:
                slot = entry[2] = self._register(topic)
            for data, received, source in got:
                put(slot, received, source, data)
            entry[3] = count + len(got)
            taken += len(got)
        return taken

    @property
    def counts(self) -> dict[str, int]:
        """Messages taken per topic so far."""
        return {e[0].name: e[3] for e in self._entries}

    def close(self) -> None:
        """Take what is left, then destroy the subscriptions (nothing more is queued)."""
        self.poll()
        for entry in self._entries:
            entry[1].destroy()
        self._entries = []

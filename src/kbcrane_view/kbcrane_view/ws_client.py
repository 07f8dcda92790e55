"""A small Foxglove WebSocket client: what a Foxglove app does to ``kbcrane view``'s server, for the
tests and the benchmark (``websocket-client`` from PyPI; protobuf decoding with ``protobuf``).

Protocol (Foxglove WebSocket, subprotocol ``foxglove.sdk.v1`` or ``foxglove.websocket.v1``): the
server sends JSON text ops (``serverInfo``, ``advertise`` with each channel's id, topic,
encoding, schema name and schema); the client sends ``subscribe`` with its own subscription ids;
message data comes as binary frames: uint8 opcode 1, uint32 subscription id, uint64 log time
(little endian), payload.
"""

from __future__ import annotations

import base64
import json
import struct
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


@dataclass(frozen=True)
class Message:
    """One message data frame: the channel's topic, its log time [ns] and the payload."""

    topic: str
    log_time: int
    payload: bytes
    channel: dict[str, Any]

    def json(self) -> Any:
        return json.loads(self.payload)


class FoxgloveClient:
    """Connects, collects advertised channels, subscribes by topic, yields message frames.

    :param url: ``ws://127.0.0.1:8765``.
    :param timeout: seconds for the connection and each receive.
    """

    def __init__(self, url: str, timeout: float = 5.0) -> None:
        import websocket

        self.ws = websocket.create_connection(url, subprotocols=SUBPROTOCOLS, timeout=timeout)
        self.subprotocol = self.ws.getsubprotocol()
        self.server_info: dict[str, Any] | None = None
        self.channels: dict[int, dict[str, Any]] = {}  # channel id -> advertised channel
        self.subscriptions: dict[int, int] = {}  # subscription id -> channel id
        self.services: dict[str, dict[str, Any]] = {}  # name -> advertised service
        self.service_responses: list[tuple[int, bytes]] = []
        self._next_sub = 1

    def _receive(self) -> Message | None:
        import websocket

        try:
            data = self.ws.recv()
        except websocket.WebSocketTimeoutException:
            return None
        if isinstance(data, str):
            op = json.loads(data)
            if op.get("op") == "serverInfo":
                self.server_info = op
            elif op.get("op") == "advertise":
                for ch in op["channels"]:
                    self.channels[int(ch["id"])] = ch
            elif op.get("op") == "advertiseServices":
                for svc in op["services"]:
                    self.services[svc["name"]] = svc
            elif op.get("op") == "unadvertise":
                for cid in op["channelIds"]:
                    self.channels.pop(int(cid), None)
            return None
        if not data:
            return None
        if data[0] == 1:
            sub, log_time = struct.unpack_from("<IQ", data, 1)
            cid = self.subscriptions.get(sub)
            if cid is None or cid not in self.channels:
                return None
            ch = self.channels[cid]
            return Message(ch["topic"], log_time, bytes(data[13:]), ch)
        if data[0] == 3:  # service call response: op, service id, call id, encoding length, ...
            _service, call_id, n = struct.unpack_from("<III", data, 1)
            self.service_responses.append((call_id, bytes(data[13 + n:])))
        return None

    def topics(self) -> set[str]:
        return {ch["topic"] for ch in self.channels.values()}

    def wait_channels(self, topics: Iterable[str], timeout: float = 5.0) -> bool:
        """Receive until every topic in ``topics`` is advertised (True) or ``timeout`` passes."""
        want = set(topics)
        end = time.monotonic() + timeout
        while not want <= self.topics() and time.monotonic() < end:
            self._receive()
        return want <= self.topics()

    def subscribe(self, topics: Iterable[str]) -> None:
        """Subscribe to every advertised channel of ``topics``."""
        subs = []
        for cid, ch in self.channels.items():
            if ch["topic"] in set(topics) and cid not in self.subscriptions.values():
                self.subscriptions[self._next_sub] = cid
                subs.append({"id": self._next_sub, "channelId": cid})
                self._next_sub += 1
        if subs:
            self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def messages(self, timeout: float) -> Iterator[Message]:
        """Message frames for ``timeout`` s."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = self._receive()
            if msg is not None:
                yield msg

    def next_message(self, topic: str, timeout: float = 5.0) -> Message | None:
        for msg in self.messages(timeout):
            if msg.topic == topic:
                return msg
        return None

    def call_service(self, name: str, payload: bytes = b"{}", timeout: float = 5.0, call_id: int = 1) -> bytes | None:
        """Call an advertised service (JSON encoding); returns the response payload or None."""
        end = time.monotonic() + timeout
        while name not in self.services and time.monotonic() < end:
            self._receive()
        service = self.services.get(name)
        if service is None:
            return None
        enc = b"json"
        self.ws.send_binary(struct.pack("<BIII", 2, int(service["id"]), call_id, len(enc)) + enc + payload)
        while time.monotonic() < end:
            self._receive()
            for cid, body in self.service_responses:
                if cid == call_id:
                    return body
        return None

    def close(self) -> None:
        self.ws.close()

    def __enter__(self) -> FoxgloveClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def decode_protobuf(channel: dict[str, Any], payload: bytes) -> Any:
    """Decode a protobuf channel's message with the schema the server advertised (a base64
    FileDescriptorSet, as the Foxglove app decodes it). Needs the ``protobuf`` package."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    if channel.get("encoding") != "protobuf":
        raise ValueError(f"{channel.get('topic')}: encoding {channel.get('encoding')!r}, not protobuf")
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
    return cls.FromString(payload)

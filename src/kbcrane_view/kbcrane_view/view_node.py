"""The ROS side of ``kbcrane view``: a client of the graph (like ``kbcrane record``), not a loop node.

One rclpy node (``kbcrane_view_<pid>``, through :class:`kbcrane_cli.client.CraneClient`) takes
the newest sample of each 1 kHz / 500 Hz stream at the frame rate (about 30 Hz) and hands plain
data to :class:`kbcrane_view.model.ViewModel`; :class:`kbcrane_view.server.ViewServer` sends
the frame. Why it costs little:

- the streams are read with :class:`kbcrane_base.PolledSubscription` on best-effort, keep-last-1
  subscriptions: the middleware keeps only the newest sample, so a frame takes one message per
  topic, and the executor runs no callback per message;
- the streams are taken as serialized bytes (``raw``): the model reads the few fields it needs
  with :mod:`kbcrane_base.cdr`, and the Foxglove channels forward the bytes as they came (CDR with
  the ``ros2msg`` schema, as foxglove_bridge does), so no Python message is built (a raw take
  costs about a seventh of a message take: docs/measurements.md);
- path_status (10 Hz) and /diagnostics (1 Hz) are taken at about 10 Hz on the frame as well, so no
  executor runs at all between frames (the loop sleeps; rclpy's ``spin_once`` costs more than
  the takes);
- a frame is built only for what a client watches, and ``setpoint`` (500 Hz) is subscribed only
  while a client watches its channel (the page and the planned path take x_ref from
  valve_command);
- the process runs as a background observer (:mod:`kbcrane_base.background`: in a session of
  its own, run again as a child when it shares one, with that session's scheduling group at nice
  19 and every thread at SCHED_IDLE and nice 19, its frame cut into pieces with a yield between
  them), so on a loaded machine it waits, not the 1 kHz loops, whatever terminal or script it was
  started from.

Commands (``--allow-commands``): the HTTP and Foxglove threads queue ``stop`` / ``estop``; this
thread calls the service (rclpy entities are used from this one thread only) and hands the reply
back.
"""

from __future__ import annotations

import os
import queue
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

from kbcrane_base.background import apply_background, rerun_in_own_session, yield_cpu
from kbcrane_base.cdr import CdrError, decode_joint_state, decode_valve_command_all
from kbcrane_view.model import StatusInfo, ViewModel
from kbcrane_view.scene import CraneGeometry
from kbcrane_view.server import ViewServer

#: Niceness the view gives itself besides SCHED_IDLE: the lowest, an observer waits for everything else.
NICE = 19


def diagnostic_statuses(msg: Any) -> list[dict[str, Any]]:
    """diagnostic_msgs/DiagnosticArray's statuses as the model takes them."""
    return [{"level": int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level),
             "name": s.name, "message": s.message} for s in msg.status]


class ViewNode:
    """The view's graph side: subscriptions, the frame loop, the command hand-off.

    :param crane: a :class:`kbcrane_cli.client.CraneClient` (owns the node and executor).
    :param server_factory: builds the :class:`ViewServer` given the model and topic names.
    """

    def __init__(self, crane: Any, model: ViewModel, rate_hz: float = 30.0) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.serialization import serialize_message
        from sensor_msgs.msg import JointState

        from kbcrane_base.polled import PolledSubscription
        from kbcrane_base.qos import LISTEN_QOS, STATUS_QOS
        from kbcrane_cli.client import join_name
        from kbcrane_msgs.msg import ActuatorSetpoint, PathStatus, ValveCommand

        self.crane = crane
        self.model = model
        self.rate_hz = rate_hz
        node = crane.node
        ns = crane.namespace
        # Best effort matches the reliable writers and sends no acknowledgements; keep-last 1:
        # the reader holds only the newest sample, which is all a frame needs, so a frame takes
        # once per stream (max_drain=1): a take that finds nothing costs as much as one that does.
        newest = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                            durability=DurabilityPolicy.VOLATILE)
        self.topic_names = {
            "state": join_name(ns, "actuator_state"),
            "setpoint": join_name(ns, "setpoint"),
            "command": join_name(ns, "valve_command"),
            "status": join_name(ns, "path_status"),
            "payload": join_name(ns, "payload_state"),
            "diagnostics": "/diagnostics",
        }
        self._newest_qos = newest
        self._polled_cls = PolledSubscription
        self._setpoint_type = ActuatorSetpoint
        #: ROS type of each topic (the Foxglove channels' schemas)
        self.topic_types = {
            self.topic_names["state"]: "sensor_msgs/msg/JointState",
            self.topic_names["setpoint"]: "kbcrane_msgs/msg/ActuatorSetpoint",
            self.topic_names["command"]: "kbcrane_msgs/msg/ValveCommand",
            self.topic_names["status"]: "kbcrane_msgs/msg/PathStatus",
            self.topic_names["payload"]: "sensor_msgs/msg/JointState",
            "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
        }
        self._state = PolledSubscription(node, JointState, self.topic_names["state"], newest, raw=True)
        self._command = PolledSubscription(node, ValveCommand, self.topic_names["command"], newest, raw=True)
        # the rope's angles (100 Hz from the sim with a rope; optional on the hw): where the
        # payload hangs
        self._payload = PolledSubscription(node, JointState, self.topic_names["payload"], newest, raw=True)
        # setpoint (500 Hz) only while a client watches its channel: the page and the planned path
        # take x_ref from valve_command, and every stream received costs the middleware CPU
        self._setpoint: Any = None
        #: does a client watch this topic? (the server's; until then: nobody)
        self.watched: Callable[[str], bool] = lambda _topic: False
        self._fresh: dict[str, bytes] = {}  # topic -> CDR of a sample new since the last frame
        self._status_stamp = -1
        # path_status and /diagnostics are taken on the frame too: no executor callbacks at all, so
        # the loop sleeps between frames (rclpy's spin_once costs far more than a take)
        self._slow = [
            (PolledSubscription(node, PathStatus, "path_status", STATUS_QOS), self._on_status),
            (PolledSubscription(node, DiagnosticArray, "/diagnostics", LISTEN_QOS), self._on_diagnostics),
        ]
        self._requests: queue.Queue[tuple[str, Future]] = queue.Queue()
        self._serialize = serialize_message
        self.malformed = 0  #: stream samples that did not decode (skipped)
        #: path_status (10 Hz) and /diagnostics (1 Hz) are taken on every n-th frame only (about
        #: 10 Hz at 30 Hz): a take costs rclpy as much when nothing waits as when a message does
        self.slow_every = max(1, round(rate_hz / 10.0))
        self._frames = 0

    # -- the slow topics, every message (this thread, on the frame) ------------------------------
    def _take_slow(self, limit: int = 100) -> None:
        for sub, handle_msg in self._slow:
            for msg, _received, _source in sub.take_all(limit):
                handle_msg(msg)

    def _on_status(self, msg: Any) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if stamp < self._status_stamp:
            return  # transient local: a late joiner first gets older samples; the newest wins
        self._status_stamp = stamp
        self.model.update_status(StatusInfo(int(msg.state), int(msg.goal_id), int(msg.segment),
                                            int(msg.segment_count), float(msg.elapsed), float(msg.planned),
                                            str(msg.message)))
        if self.watched(self.topic_names["status"]):
            self._fresh[self.topic_names["status"]] = self._serialize(msg)

    def _on_diagnostics(self, msg: Any) -> None:
        self.model.update_diagnostics(diagnostic_statuses(msg))
        if self.watched("/diagnostics"):
            self._fresh["/diagnostics"] = self._serialize(msg)

    # -- commands (any thread) ----------------------------------------------------------------
    def command(self, name: str, timeout: float = 5.0) -> tuple[bool, str]:
        """Run ``stop`` / ``estop`` on this node's thread; blocks the caller until the reply."""
        fut: Future = Future()
        self._requests.put((name, fut))
        return fut.result(timeout=timeout)

    def _serve_commands(self) -> None:
        while True:
            try:
                name, fut = self._requests.get_nowait()
            except queue.Empty:
                return
            try:
                res = self.crane.stop(timeout=2.0) if name == "stop" else self.crane.estop(timeout=2.0)
                fut.set_result((bool(res.success), str(res.message)))
            except Exception as exc:  # noqa: BLE001 - the page shows why
                fut.set_exception(exc)

    # -- the streams (raw CDR, this thread, on the frame) ----------------------------------------
    def _take_stream(self, sub: Any, topic: str, into_model: Callable[[bytes], None] | None) -> None:
        """Take the newest sample of one keep-last-1 stream (one take: at most one waits), hand
        its fields to the model, keep its bytes for a client that watches the topic. A sample
        that does not decode leaves the model as it was and is counted in :attr:`malformed`."""
        got = sub.take_latest(max_drain=1)
        if got is None:
            return
        buf = got[0]
        if into_model is not None:
            try:
                into_model(buf)
            except CdrError:
                self.malformed += 1
        if self.watched(topic):
            self._fresh[topic] = buf

    def _on_payload(self, buf: bytes) -> None:
        self.model.update_sway(decode_joint_state(buf)[2])

    def _on_state(self, buf: bytes) -> None:
        _stamp, _names, position, velocity = decode_joint_state(buf)
        self.model.update_state(position, velocity)

    def _on_command(self, buf: bytes) -> None:
        _stamp, u, _u_raw, state, x_ref, _v_ref, error = decode_valve_command_all(buf)
        self.model.update_command(u, error, state, x_ref)

    # -- the frame ----------------------------------------------------------------------------
    def take_frame(self) -> dict[str, bytes]:
        """Take the newest sample of each stream into the model; returns the serialized (CDR)
        sample of each watched topic with one new since the last frame (path_status and
        /diagnostics only when they came). A sample that does not decode leaves the model as it was
        and is counted in :attr:`malformed`.
        """
        names, watched = self.topic_names, self.watched
        if self._frames % self.slow_every == 0:
            self._take_slow()
        self._frames += 1
        self._take_stream(self._payload, names["payload"], self._on_payload)
        self._take_stream(self._state, names["state"], self._on_state)
        self._take_stream(self._command, names["command"], self._on_command)
        if watched(names["setpoint"]) != (self._setpoint is not None):
            if self._setpoint is None:
                self._setpoint = self._polled_cls(self.crane.node, self._setpoint_type, names["setpoint"],
                                                  self._newest_qos, raw=True)
            else:
                self._setpoint.destroy()
                self._setpoint = None
        if self._setpoint is not None:
            self._take_stream(self._setpoint, names["setpoint"], None)
        fresh, self._fresh = self._fresh, {}
        return fresh

    def run(self, server: ViewServer, interrupt: threading.Event, duration: float = 0.0) -> int:
        """The frame loop until ``interrupt`` (or ``duration`` s); returns frames sent."""
        from kbcrane_view.model import RateLimiter

        limiter = RateLimiter(self.rate_hz)
        end = time.monotonic() + duration if duration > 0 else float("inf")
        frames = 0
        while not interrupt.is_set():
            now = time.monotonic()
            if now >= end:
                break
            self._serve_commands()
            if limiter.due(now):
                values = self.take_frame()
                yield_cpu()
                server.publish(time.time_ns(), values)
                frames += 1
            # every topic is taken on the frame; service replies are spun for in the command call
            time.sleep(min(0.05, max(0.001, limiter.wait_time(time.monotonic()))))
        return frames


def run_view(args: Any, interrupt: threading.Event) -> int:
    """``kbcrane view``: serve until Ctrl-C / SIGTERM (or ``--duration``)."""
    from kbcrane_base.command import EXIT_OK, UsageError
    from kbcrane_base.params_file import load_node_params
    from kbcrane_cli.client import CraneClient

    # An observer in a session of its own, so it can lower the session's scheduling group too
    # (kbcrane_base.background): this process then only waits for that child.
    rc = rerun_in_own_session(sys.orig_argv, interrupt)
    if rc is not None:
        return rc
    print(f"kbcrane view: {apply_background(NICE)}", file=sys.stderr, flush=True)
    try:
        geom = CraneGeometry.load(args.params, rope_length=args.rope_length)
        shared = load_node_params("kbcrane_path_node", args.params)
    except Exception as exc:  # noqa: BLE001 - names the file and key
        raise UsageError(f"crane parameters: {exc}") from None
    names = tuple(shared.get("actuator_names", ("slew", "main", "knuckle")))
    model = ViewModel(geom, names=names, allow_commands=args.allow_commands)
    with CraneClient(args.ns, timeout=args.timeout, interrupt=interrupt,
                     node_name=f"kbcrane_view_{os.getpid()}") as crane:
        view = ViewNode(crane, model, rate_hz=args.rate)
        try:
            server = ViewServer(model, view.topic_types, host=args.bind, port=args.port,
                                http_port=args.http_port, commands=view.command if args.allow_commands else None)
        except OSError as exc:
            raise UsageError(f"cannot listen on {args.bind}: {exc}") from None
        view.watched = server.subs.watched
        try:
            print(f"kbcrane view: Foxglove WebSocket ws://{args.bind}:{server.port} (open connection in Foxglove), "
                  f"page http://{args.bind}:{server.http_port}/"
                  + (" (commands allowed)" if args.allow_commands else ""), file=sys.stderr, flush=True)
            print(f"serving ws_port={server.port} http_port={server.http_port}", flush=True)
            view.run(server, interrupt, args.duration)
        finally:
            server.close()
    return EXIT_OK

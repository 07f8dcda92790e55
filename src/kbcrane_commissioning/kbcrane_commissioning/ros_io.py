"""The ROS side of the identification: a node that publishes ``valve_command`` and takes
``actuator_state``, as a :class:`~kbcrane_commissioning.plant_io.PlantIO`; and the graph checks
made before anything moves (who publishes what).

Thin: converts messages <-> plain data. ``actuator_state`` arrives through the executor in a
background thread into a queue; :meth:`RosPlantIO.read` takes the next sample or raises
:class:`~kbcrane_commissioning.plant_io.StaleState` after ``stale_timeout``. Commands go out on
every ``command`` call that changes the input and at least every ``keepalive`` seconds (the
sim and hw nodes' 50 ms command watchdog must not trip while the input is held).
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from kbcrane_base.dds import context_ok

from .plant_io import PlantFault, Sample, StaleState

#: The node names known to be a simulation: against any other actuator_state publisher (the hw
#: node, a renamed or unknown one, one whose name discovery has not delivered yet) identify
#: needs --confirm-hardware-motion. Fail-safe: an unknown source is taken for the real crane.
SIM_NODE_NAMES = ("kbcrane_sim_node",)
#: What rclpy reports for a publisher whose node's name has not been discovered yet.
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"
NODE_NAME = "kbcrane_identify"


@dataclass(frozen=True)
class GraphFacts:
    """Who is on the crane's topics (node names, namespaces stripped)."""

    state_publishers: tuple[str, ...]
    command_publishers: tuple[str, ...]  #: other than this tool
    fresh_state: bool  #: an actuator_state arrived within the wait

    @property
    def hardware(self) -> bool:
        """True unless every state publisher is known to be the sim (SIM_NODE_NAMES)."""
        return any(n not in SIM_NODE_NAMES for n in self.state_publishers)


class RosPlantIO:
    """A private rclpy context with one node (``kbcrane_identify``) in namespace ``ns``.

    :param ns: the crane's namespace.
    :param stale_timeout: no actuator_state this long while reading: StaleState [s].
    """

    def __init__(self, ns: str = "/kbcrane", stale_timeout: float = 0.05, keepalive: float = 0.01) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState

        from kbcrane_base.dds import use_udp_user_traffic_by_default
        from kbcrane_base.qos import STREAM_QOS
        from kbcrane_msgs.msg import ValveCommand

        self._ValveCommand = ValveCommand
        self.context = Context()
        use_udp_user_traffic_by_default()
        rclpy.init(context=self.context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(NODE_NAME, namespace=ns, context=self.context)
        self._pub = self.node.create_publisher(ValveCommand, "valve_command", STREAM_QOS)
        self._queue: collections.deque[Sample] = collections.deque(maxlen=10_000)
        self._cv = threading.Condition()
        self._last_arrival = 0.0
        self.stale_timeout = stale_timeout
        self.keepalive = keepalive
        self._sub = self.node.create_subscription(JointState, "actuator_state", self._on_state, STREAM_QOS)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._spin = threading.Thread(target=self._spin_loop, name="kbcrane_identify_spin", daemon=True)
        self._running = True
        self._spin.start()
        self._u_sent: np.ndarray | None = None
        self._t_sent = 0.0
        self._t_checked = 0.0
        self.check_period = 0.2

    def _spin_loop(self) -> None:
        while self._running and context_ok(self.context):
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutting down
                break

    def _on_state(self, msg: object) -> None:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9  # type: ignore[attr-defined]
        s = Sample(float(t), np.asarray(msg.position, dtype=float))  # type: ignore[attr-defined]
        with self._cv:
            self._queue.append(s)
            self._last_arrival = time.monotonic()
            self._cv.notify()

    # -- PlantIO
    def command(self, u: Sequence[float]) -> None:
        ua = np.clip(np.asarray(u, dtype=float), -1.0, 1.0)
        now = time.monotonic()
        if self._u_sent is not None and np.array_equal(ua, self._u_sent) and now - self._t_sent < self.keepalive:
            return
        msg = self._ValveCommand()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.u = [float(v) for v in ua]
        msg.u_raw = list(msg.u)
        msg.state = self._ValveCommand.STATE_RUN if np.any(ua != 0) else self._ValveCommand.STATE_NEUTRAL
        nan = [float("nan")] * ua.size
        msg.position_reference = nan
        msg.velocity_reference = [0.0] * ua.size
        msg.position_error = nan
        self._pub.publish(msg)
        self._u_sent = ua
        self._t_sent = now

    def read(self) -> Sample:
        now = time.monotonic()
        if now - self._t_checked > self.check_period:
            # A second commander makes the sim / hw node go neutral (multiple_publishers); stop first.
            self._t_checked = now
            others = self.other_command_publishers()
            if others:
                raise PlantFault(f"another node publishes valve_command: {', '.join(others)}")
        deadline = now + self.stale_timeout
        with self._cv:
            while not self._queue:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise StaleState(f"no actuator_state for {self.stale_timeout * 1000:.0f} ms")
                self._cv.wait(left)
            return self._queue.popleft()

    def drain(self) -> None:
        """Forget queued samples (before an experiment: read() then returns fresh ones)."""
        with self._cv:
            self._queue.clear()

    # -- graph
    def graph_facts(self, wait: float = 2.0) -> GraphFacts:
        """Wait up to ``wait`` s for discovery and a fresh actuator_state; who publishes what."""
        end = time.monotonic() + wait
        state_topic = self.node.resolve_topic_name("actuator_state")
        cmd_topic = self.node.resolve_topic_name("valve_command")
        me = self.node.get_name()
        fresh = False
        while True:
            fresh = time.monotonic() - self._last_arrival < 0.2
            states = tuple(i.node_name for i in self.node.get_publishers_info_by_topic(state_topic))
            commands = tuple(i.node_name for i in self.node.get_publishers_info_by_topic(cmd_topic) if i.node_name != me)
            named = UNKNOWN_NODE_NAME not in states + commands  # the node names arrive after the endpoints
            if time.monotonic() >= end or (fresh and named and time.monotonic() > end - wait / 2):
                return GraphFacts(states, commands, fresh)
            time.sleep(0.05)

    def other_command_publishers(self) -> tuple[str, ...]:
        """Publishers on valve_command other than this tool (graph query)."""
        topic = self.node.resolve_topic_name("valve_command")
        me = self.node.get_name()
        return tuple(i.node_name for i in self.node.get_publishers_info_by_topic(topic) if i.node_name != me)

    def neutral(self, n: int, duration: float = 0.2) -> None:
        """Explicit zero commands to ``n`` valves for ``duration`` [s] (every exit path)."""
        end = time.monotonic() + duration
        while time.monotonic() < end:
            self._u_sent = None
            self.command([0.0] * n)
            time.sleep(0.005)

    def close(self) -> None:
        self._running = False
        self._spin.join(timeout=1.0)
        try:
            self._executor.shutdown(timeout_sec=0.5)
            self.node.destroy_node()
        finally:
            from kbcrane_base.dds import close_context

            close_context(self.context)

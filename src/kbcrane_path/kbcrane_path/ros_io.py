"""rclpy plumbing shared by every kbcrane node: the imperative shell's toolbox.

- :class:`PolledSubscription`: the 1 kHz loop thread takes the newest message itself on its
  tick. The executor never sees the subscription (its callback group refuses execution), so
  no executor callback runs per message. Measured on this machine (docs ros-from-pypi): with
  1 kHz inputs as executor callbacks a three-node graph used ~196 % of two cores and the
  controller saw stale state on ~4 % of ticks; taking the newest sample in the loop cut node
  CPU by 55-70 % and kept commands at 993-1000/s. It uses ``Subscription.handle.take_message``,
  a semi-internal rclpy API (the same call rclpy's own executor and wait_for_message make).
- :class:`LatestSlot`: one-slot hand-off between callbacks and the loop; never a queue.
- QoS profiles of the 1 kHz streams and the status topics.
- :func:`declare_params`: declare parameters with descriptions, read them into a dict for
  the core's ``from_params`` (the cores hold the defaults and the validation).
- Diagnostics helpers, and :func:`run_node` (init, spin, clean shutdown, clear exit on bad config).
- :func:`use_udp_user_traffic_by_default`: Fast DDS user data over UDP, not shared memory (why:
  a peer killed with SIGKILL can stall a survivor's publish for seconds over shared memory).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Generic, Iterable, Mapping, TypeVar

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import CallbackGroup
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from kbcrane_path.limits import ConfigError

T = TypeVar("T")

#: The 1 kHz streams (actuator_state, setpoint, valve_command). Reliable keep-last-1: only the
#: newest sample matters (the loops take the newest), a reliable writer with keep-last history
#: never blocks, and best-effort subscribers (echo, record tools) still match a reliable writer.
#: Measured (docs ros-from-pypi): at 1 kHz best effort lost ~35 %, reliable ~7 % of samples.
STREAM_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: For tools that listen to the streams (echo, record): matches reliable and best-effort writers.
LISTEN_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

#: path_status: reliable, and the latest one is kept for late joiners.
STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: Every kbcrane service and its clients (move_waypoints, stop, estop, ...): ROS's default
#: (KEEP_LAST 10) keeps only the newest 10 requests of a burst in the server's reader and the
#: client's writer, so a goal storm or a stalled server loses requests and their callers wait in
#: vain. 100 holds two seconds of a 50 goals/s storm; replies are small.
SERVICE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


class _LoopOwnedGroup(CallbackGroup):
    """A callback group whose entities the executor never waits on nor executes."""

    def can_execute(self, entity: Any) -> bool:  # noqa: D401 - rclpy API
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


class PolledSubscription(Generic[T]):
    """A subscription the loop thread reads itself: :meth:`take_latest` drains and returns the newest.

    :param node: owning node.
    :param msg_type: message class.
    :param topic: topic name (relative names follow the node's namespace).
    :param qos: QoS profile (default :data:`STREAM_QOS`).
    """

    def __init__(self, node: Node, msg_type: type[T], topic: str, qos: QoSProfile = STREAM_QOS) -> None:
        self._group = _LoopOwnedGroup()
        self._sub = node.create_subscription(msg_type, topic, lambda _msg: None, qos, callback_group=self._group)
        self._msg_type = msg_type
        self.taken = 0  #: messages taken since start (including drained older ones)

    @property
    def topic_name(self) -> str:
        return self._sub.topic_name

    def take_latest(self, max_drain: int = 64) -> tuple[T, int] | None:
        """Take every waiting message and return the newest with its receive time.

        :returns: ``(msg, received_ns)`` or None when nothing new arrived. ``received_ns`` is
            the middleware's receive timestamp (system clock, ns) when available, else now.
        """
        newest = None
        handle = self._sub.handle
        try:
            with handle:
                for _ in range(max_drain):
                    got = handle.take_message(self._msg_type, False)
                    if got is None:
                        break
                    newest = got
                    self.taken += 1
        except Exception:  # noqa: BLE001 - handle destroyed at shutdown: report nothing new
            return None
        if newest is None:
            return None
        msg, info = newest
        received = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
        return msg, int(received) if received else time.time_ns()

    def publisher_count(self) -> int:
        """Number of publishers matched on this topic (graph query; call it off the 1 kHz path)."""
        return self._sub.get_publisher_count()


class LatestSlot(Generic[T]):
    """One-slot hand-off: writers replace the value, the reader takes the newest (never a queue)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._value: T | None = None

    def put(self, value: T) -> None:
        with self._lock:
            self._value = value

    def take(self) -> T | None:
        """Return the value and empty the slot (None when empty)."""
        with self._lock:
            value, self._value = self._value, None
        return value

    def peek(self) -> T | None:
        with self._lock:
            return self._value


def declare_params(node: Node, descriptions: Mapping[str, str]) -> dict[str, Any]:
    """Declare parameters (dynamically typed, no default) and return the ones that are set.

    Defaults and validation live in the core's ``from_params`` so the ROS-free code (tests,
    tuner) and the node behave the same. Dynamic typing lets a user write ``1000`` for a float
    without a type error from rcl; the core converts and checks the value and names it.
    """
    values: dict[str, Any] = {}
    for name, text in descriptions.items():
        param = node.declare_parameter(
            name, None, ParameterDescriptor(name=name, description=text, dynamic_typing=True)
        )
        if param.type_ != param.Type.NOT_SET:
            values[name] = param.value
    return values


def fixed_parameter_refusal(params: Iterable[Any], fixed: frozenset[str]) -> SetParametersResult | None:
    """The refusal of a parameter change that touches a name in ``fixed`` (read at start only),
    naming it; None when none does. Call it first in an on-set callback, before applying
    anything, so an atomic set that mixes a fixed and a changeable name changes nothing."""
    for p in params:
        if p.name in fixed:
            return SetParametersResult(
                successful=False, reason=f"'{p.name}' is read at start only; restart the node to change it"
            )
    return None


def refuse_parameter_changes(node: Node, names: Iterable[str]) -> None:
    """Refuse a change to any of ``names`` while the node runs, naming the parameter.

    For nodes that read their parameters once at start (path, hw): without this rcl would
    accept ``kbcrane param set`` / ``ros2 param set`` and report success for a value the node
    never uses, which on a crane is worse than a refusal.
    """
    fixed = frozenset(names)
    node.add_on_set_parameters_callback(lambda params: fixed_parameter_refusal(params, fixed)
                                        or SetParametersResult(successful=True))


def add_estop_services(node: Node, estop: Callable[[], str], reset_estop: Callable[[], str]) -> None:
    """Services ``estop`` and ``reset_estop`` (std_srvs/Trigger) of a node that drives valves.

    ``estop()`` must put the valves to neutral at once and latch; ``reset_estop()`` unlatches.
    Each returns the text for the reply and the log (ERROR for estop, WARN for the reset).
    """
    from std_srvs.srv import Trigger

    logger = node.get_logger()

    # Two functions, not one closure factory: rclpy keys a log call by its source line and
    # refuses a second severity at the same line ("Logger severity cannot be changed").
    def on_estop(_req: Any, resp: Any) -> Any:
        resp.message = estop()
        resp.success = True
        logger.error(f"ESTOP: {resp.message}")
        return resp

    def on_reset(_req: Any, resp: Any) -> Any:
        resp.message = reset_estop()
        resp.success = True
        logger.warn(f"reset_estop: {resp.message}")
        return resp

    node.create_service(Trigger, "estop", on_estop, qos_profile=SERVICE_QOS)
    node.create_service(Trigger, "reset_estop", on_reset, qos_profile=SERVICE_QOS)


def stamp_from_ns(ns: int) -> tuple[int, int]:
    """Split a time in ns into (sec, nanosec) for a builtin_interfaces/Time."""
    return ns // 1_000_000_000, ns % 1_000_000_000


def stamp_to_ns(stamp: Any) -> int:
    """builtin_interfaces/Time -> ns."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


#: Diagnostic levels as ints (the message field is a byte).
OK = 0
WARN = 1
ERROR = 2
STALE = 3


def diagnostic_status(name: str, hardware_id: str, level: int, message: str, values: Mapping[str, Any]) -> DiagnosticStatus:
    """Build a DiagnosticStatus; values are formatted (floats with 4 significant digits)."""
    status = DiagnosticStatus()
    status.name = name
    status.hardware_id = hardware_id
    status.level = bytes([level])
    status.message = message
    status.values = [KeyValue(key=str(k), value=(f"{v:.4g}" if isinstance(v, float) else str(v))) for k, v in values.items()]
    return status


class DiagnosticsPublisher:
    """Publishes a node's statuses on the absolute ``/diagnostics`` topic at a fixed period.

    :param collect: returns the statuses to publish; called from an executor timer.
    """

    def __init__(self, node: Node, collect: Callable[[], list[DiagnosticStatus]], period_s: float = 1.0) -> None:
        self._node = node
        self._collect = collect
        self._pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._timer = node.create_timer(period_s, self.publish)

    def publish(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = self._collect()
        self._pub.publish(msg)


#: Fast DDS reads its default XML profile from the file this environment variable names.
PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: kbcrane's profile: user data over UDP only (see :func:`use_udp_user_traffic_by_default`).
UDP_PROFILE = Path(__file__).with_name("fastdds_udp.xml")
#: A profile file that sets nothing (Fast DDS's and rmw_fastrtps's own choice: shared memory
#: between processes on one host); to measure against :data:`UDP_PROFILE`.
FASTDDS_DEFAULTS_PROFILE_XML = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>'
    '<participant profile_name="fastdds_defaults" is_default_profile="true"><rtps/></participant>'
    "</profiles></dds>\n"
)


def use_udp_user_traffic_by_default() -> str:
    """Make this process's DDS participant carry user data over UDP, never shared memory,
    unless the user chose a Fast DDS profile file.

    Why: over Fast DDS shared memory, a peer process killed (SIGKILL, a crash) while it holds
    the inter-process mutex of its receive port leaves that mutex locked. Every writer that then
    publishes to the dead peer blocks inside ``publish()`` on that lock, about 1 s per attempt
    and 1-3 s in all. Caught here with py-spy: the sim's loop thread stood 1.9 s in
    ``SharedMemManager::Port::try_push -> interprocess_mutex::lock`` after the path node was
    killed. rclpy's ``publish()`` holds the GIL, so the whole survivor stalls, its watchdogs
    too. Over UDP a dead peer only means datagrams nobody reads (``bench/bench_kill.py``).

    How: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` makes rmw_fastrtps register a shared
    memory and a UDP transport itself (so ``FASTDDS_BUILTIN_TRANSPORTS`` has no effect there);
    the profile instead sets the participant's default unicast locators to UDPv4 on every
    interface, so no kbcrane reader announces a shared-memory locator and no kbcrane writer
    pushes into a kbcrane peer's. A third-party node that announces one (a stock ``ros2`` tool)
    is still reached over shared memory: give it the same profile.
    Must run before ``rclpy.init`` (the participant is made then). A profile file of your own
    (``FASTRTPS_DEFAULT_PROFILES_FILE``) wins; copy the locator list of ``fastdds_udp.xml``.

    :returns: the profile file in effect.
    """
    return os.environ.setdefault(PROFILES_ENV, str(UDP_PROFILE))


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Init rclpy, build the node, spin a SingleThreadedExecutor, shut down cleanly.

    Why SingleThreadedExecutor: Jazzy's MultiThreadedExecutor busy-loops on queued tasks
    (rclpy 1452), measured here to burn a core. SIGTERM ends the spin like Ctrl-C. A bad
    configuration ends the process with exit code 2 and one clear line naming the problem.

    :returns: process exit code (0 clean, 2 configuration error).
    """
    use_udp_user_traffic_by_default()
    rclpy.init(args=args)
    node: Node | None = None
    code = 0

    def _on_sigterm(_signum: int, _frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except ConfigError as exc:
        print(f"[FATAL] configuration error: {exc}", file=sys.stderr, flush=True)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code

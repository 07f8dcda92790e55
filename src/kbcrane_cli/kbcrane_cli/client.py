"""``CraneClient``: a blocking facade over the kbcrane graph, for command lines and scripts.

Like nav2_simple_commander's ``BasicNavigator``: it owns one node and one
SingleThreadedExecutor in a private rclpy context, and blocks the calling thread, spinning
its executor in short steps until a reply arrives or a timeout passes. So it must only be
used from a thread that owns the program (the ``kbcrane`` CLI, the demo, tests), **never from
inside a node callback** (a blocking wait there deadlocks that executor).

Graph (names relative to the crane namespace, default ``/kbcrane``):
``move_waypoints`` (kbcrane_msgs/srv/MoveWaypoints) and ``stop`` (std_srvs/Trigger) on the path
node; ``estop`` / ``reset_estop`` (std_srvs/Trigger) on the sim or hw node; ``path_status``
(kbcrane_msgs/PathStatus, 10 Hz and on change) for progress.

Errors: :class:`GraphUnavailable` (a service did not appear or answer within the timeout,
or path_status went silent), :class:`WaitTimeout` (a goal not finished in time),
:class:`Interrupted` (the ``interrupt`` event was set, e.g. by the CLI's SIGINT handler).

Example::

    with CraneClient("/kbcrane") as crane:
        accepted, message, goal_id, duration = crane.move([[0.5, 1.5, 1.4], [-0.5, 1.6, 1.3]])
        final = crane.wait_done(goal_id, timeout=duration + 10)
        assert final.state_name == "DONE"
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, NamedTuple, Self

#: PathStatus.state values (kbcrane_msgs/msg/PathStatus.msg).
STATE_NAMES = {0: "IDLE", 1: "MOVING", 2: "STOPPING", 3: "DONE", 4: "ABORTED", 5: "REJECTED"}
IDLE, MOVING, STOPPING, DONE, ABORTED, REJECTED = range(6)
#: States in which a goal is over.
TERMINAL_STATES = frozenset({IDLE, DONE, ABORTED, REJECTED})


class CraneClientError(RuntimeError):
    """Base of the facade's errors."""


class GraphUnavailable(CraneClientError):
    """A service of the graph is not available / did not answer, or a topic is silent."""


class WaitTimeout(CraneClientError):
    """A goal did not finish within the timeout; ``last`` is the latest status seen for it."""

    def __init__(self, message: str, last: PathStatusInfo | None) -> None:
        super().__init__(message)
        self.last = last


class Interrupted(CraneClientError):
    """The interrupt event was set while waiting."""


class MoveResult(NamedTuple):
    """Reply of ``move_waypoints``; unpacks as ``accepted, message, goal_id, duration``."""

    accepted: bool
    message: str
    goal_id: int
    duration: float  #: planned total duration [s]


class TriggerResult(NamedTuple):
    """Reply of a std_srvs/Trigger service."""

    success: bool
    message: str


@dataclass(frozen=True)
class PathStatusInfo:
    """A kbcrane_msgs/PathStatus as plain data.

    ``elapsed`` and ``planned`` in s; ``segment`` zero-based; ``stamp_ns`` the header stamp;
    ``received`` the monotonic time [s] it arrived. ``preempted_by`` is set by
    :meth:`CraneClient.wait_done` when a newer goal replaced the awaited one.
    """

    state: int
    goal_id: int
    segment: int
    segment_count: int
    elapsed: float
    planned: float
    message: str
    stamp_ns: int = 0
    received: float = 0.0
    preempted_by: int = 0

    @property
    def state_name(self) -> str:
        return STATE_NAMES.get(self.state, f"STATE_{self.state}")

    @property
    def done(self) -> bool:
        """True when the goal reached its last waypoint (DONE)."""
        return self.state == DONE and not self.preempted_by

    @classmethod
    def from_msg(cls, msg: Any, received: float | None = None) -> PathStatusInfo:
        return cls(
            state=int(msg.state),
            goal_id=int(msg.goal_id),
            segment=int(msg.segment),
            segment_count=int(msg.segment_count),
            elapsed=float(msg.elapsed),
            planned=float(msg.planned),
            message=str(msg.message),
            stamp_ns=int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec),
            received=time.monotonic() if received is None else received,
        )

    def describe(self, with_message: bool = True) -> str:
        """One line: ``goal 3 MOVING segment 2/4 elapsed 3.2/12.3 s: message``."""
        seg = f" segment {self.segment + 1}/{self.segment_count}" if self.segment_count else ""
        text = f"goal {self.goal_id} {self.state_name}{seg} elapsed {self.elapsed:.1f}/{self.planned:.1f} s"
        if self.preempted_by:
            text += f" (preempted by goal {self.preempted_by})"
        return text + (f": {self.message}" if self.message and with_message else "")


#: Short names of the graph's nodes, for ``kbcrane param``.
NODE_SHORT_NAMES = {
    "control": "kbcrane_control_node",
    "path": "kbcrane_path_node",
    "sim": "kbcrane_sim_node",
    "hw": "kbcrane_hw_node",
}


def node_path(namespace: str, node: str) -> str:
    """The full name of a graph node: a short name (``control``) or a node name, relative to
    the crane namespace unless it starts with ``/``."""
    return join_name(namespace, NODE_SHORT_NAMES.get(node, node))


def join_name(namespace: str, name: str) -> str:
    """``("/kbcrane", "stop")`` -> ``"/kbcrane/stop"``; absolute names stay as they are."""
    if name.startswith("/"):
        return name
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{name}"


class CraneClient:
    """Blocking facade: one node (``kbcrane_cli_<pid>`` by default) with clients made once.

    :param namespace: crane namespace, e.g. ``"/kbcrane"``.
    :param timeout: default seconds to wait for a service to appear and to answer.
    :param interrupt: when set while a call waits, the call raises :class:`Interrupted`
        (the CLI sets it from SIGINT/SIGTERM, so rclpy never sees the signal and the
        context stays usable to send ``stop``).
    :param node_name: default ``kbcrane_cli_<pid>``.
    """

    def __init__(
        self,
        namespace: str = "/kbcrane",
        timeout: float = 5.0,
        interrupt: threading.Event | None = None,
        node_name: str | None = None,
    ) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from std_srvs.srv import Trigger

        from kbcrane_base.dds import close_context, use_udp_user_traffic_by_default
        from kbcrane_base.qos import SERVICE_QOS, STATUS_QOS
        from kbcrane_msgs.msg import PathStatus
        from kbcrane_msgs.srv import MoveWaypoints

        self.namespace = "/" + namespace.strip("/") if namespace.strip("/") else "/"
        self.timeout = timeout
        self.interrupt = interrupt or threading.Event()
        self._context = Context()
        use_udp_user_traffic_by_default()  # like the nodes: no shared-memory lock with any peer (ros_io)
        # No rclpy signal handlers: Ctrl-C must not shut the context down before we call stop.
        rclpy.init(context=self._context, signal_handler_options=SignalHandlerOptions.NO)
        try:
            self.node = rclpy.create_node(
                node_name or f"kbcrane_cli_{os.getpid()}", namespace=self.namespace, context=self._context
            )
            self._executor = SingleThreadedExecutor(context=self._context)
            self._executor.add_node(self.node)
            self._move = self.node.create_client(MoveWaypoints, "move_waypoints", qos_profile=SERVICE_QOS)
            self._triggers = {
                name: self.node.create_client(Trigger, name, qos_profile=SERVICE_QOS)
                for name in ("stop", "estop", "reset_estop")
            }
            self._latest: PathStatusInfo | None = None
            self._by_goal: dict[int, PathStatusInfo] = {}
            self._newest_goal = 0
            self._param_clients: dict[str, Any] = {}
            self._status_sub = self.node.create_subscription(PathStatus, "path_status", self._on_status, STATUS_QOS)
        except BaseException:
            close_context(self._context)
            raise

    # -- plumbing ------------------------------------------------------------------------
    def _on_status(self, msg: Any) -> None:
        info = PathStatusInfo.from_msg(msg)
        # path_status is transient local with a history: a new subscriber first gets a burst
        # of older samples. Keep the newest by stamp, not the last to arrive.
        if self._latest is None or info.stamp_ns >= self._latest.stamp_ns:
            self._latest = info
        else:
            self._latest = replace(self._latest, received=info.received)  # the topic is alive
        known = self._by_goal.get(info.goal_id)
        if known is None or info.stamp_ns >= known.stamp_ns:
            self._by_goal[info.goal_id] = info
        if len(self._by_goal) > 64:  # bounded: only recent goals matter
            for gid in sorted(self._by_goal)[:-32]:
                del self._by_goal[gid]
        self._newest_goal = max(self._newest_goal, info.goal_id)

    def spin_until(self, predicate: Callable[[], bool], timeout: float | None) -> bool:
        """Spin the executor until ``predicate()`` is true or ``timeout`` s pass (None: forever).

        :raises Interrupted: when the interrupt event is set.
        """
        end = math.inf if timeout is None else time.monotonic() + timeout
        while True:
            if self.interrupt.is_set():
                raise Interrupted("interrupted")
            if predicate():
                return True
            now = time.monotonic()
            if now >= end:
                return bool(predicate())
            # Short steps: the interrupt event is checked at least every 50 ms.
            self._executor.spin_once(timeout_sec=min(0.05, end - now))

    def spin_once(self, timeout: float) -> None:
        """Process at most one ready callback, waiting up to ``timeout`` s for one."""
        self._executor.spin_once(timeout_sec=timeout)

    def spin_for(self, seconds: float) -> None:
        """Spin (process callbacks) for ``seconds``."""
        self.spin_until(lambda: False, seconds)

    def _service_name(self, client: Any) -> str:
        return join_name(self.namespace, client.srv_name)

    def _call(self, client: Any, request: Any, timeout: float | None) -> Any:
        timeout = self.timeout if timeout is None else timeout
        name = self._service_name(client)
        # Our own wait (rclpy's wait_for_service sleeps in 0.25 s steps and ignores interrupts).
        if not self.spin_until(client.service_is_ready, timeout):
            raise GraphUnavailable(
                f"service {name} not available within {timeout:g} s (namespace {self.namespace}): is the graph running?"
            )
        future = client.call_async(request)
        if not self.spin_until(future.done, timeout):
            client.remove_pending_request(future)
            raise GraphUnavailable(f"service {name} did not answer within {timeout:g} s")
        exc = future.exception()
        if exc is not None:
            raise GraphUnavailable(f"service {name} failed: {exc}")
        return future.result()

    def _trigger(self, name: str, timeout: float | None) -> TriggerResult:
        from std_srvs.srv import Trigger

        res = self._call(self._triggers[name], Trigger.Request(), timeout)
        return TriggerResult(bool(res.success), str(res.message))

    # -- the API -------------------------------------------------------------------------
    def move(
        self, waypoints: Sequence[Sequence[float]], speed_scale: float = 1.0, timeout: float | None = None
    ) -> MoveResult:
        """Send a goal to ``move_waypoints`` and return its reply (does not wait for the motion).

        :param waypoints: positions per waypoint in actuator order [rad or m]; sent as given
            (the path node validates and names a bad waypoint).
        :param speed_scale: scale of the velocity limits, (0, 1].
        :raises GraphUnavailable: service missing or silent within ``timeout``.
        """
        from kbcrane_msgs.msg import Waypoint
        from kbcrane_msgs.srv import MoveWaypoints

        req = MoveWaypoints.Request()
        req.waypoints = [Waypoint(position=[float(v) for v in wp]) for wp in waypoints]
        req.speed_scale = float(speed_scale)
        res = self._call(self._move, req, timeout)
        return MoveResult(bool(res.accepted), str(res.message), int(res.goal_id), float(res.duration))

    def wait_done(
        self,
        goal_id: int,
        timeout: float | None = None,
        on_progress: Callable[[PathStatusInfo], None] | None = None,
        silence_timeout: float | None = None,
    ) -> PathStatusInfo:
        """Block until goal ``goal_id`` is over (DONE, ABORTED, REJECTED or IDLE) or preempted.

        :param timeout: seconds to wait (None: no limit).
        :param on_progress: called with each new status of this goal.
        :param silence_timeout: path_status silent this long -> :class:`GraphUnavailable`
            (default: the client's timeout; the path node publishes at 10 Hz).
        :returns: the final status; ``preempted_by`` > 0 when a newer goal replaced this one.
        :raises WaitTimeout: not over within ``timeout``.
        """
        silence = self.timeout if silence_timeout is None else silence_timeout
        start = time.monotonic()
        end = math.inf if timeout is None else start + timeout
        last_seen: PathStatusInfo | None = None
        result: list[PathStatusInfo] = []

        def over() -> bool:
            nonlocal last_seen
            info = self._by_goal.get(goal_id)
            if info is not None and info is not last_seen:
                last_seen = info
                if on_progress is not None:
                    on_progress(info)
                if info.state in TERMINAL_STATES:
                    result.append(info)
                    return True
            if self._newest_goal > goal_id:
                base = info or PathStatusInfo(ABORTED, goal_id, 0, 0, 0.0, 0.0, "")
                result.append(_replace(base, preempted_by=self._newest_goal))
                return True
            return False

        while True:
            now = time.monotonic()
            heard = self._latest.received if self._latest is not None else start
            step_end = min(end, max(heard, start) + silence)
            if self.spin_until(over, max(0.0, step_end - now)):
                return result[-1]
            now = time.monotonic()
            if now >= end:
                raise WaitTimeout(
                    f"goal {goal_id} not over after {timeout:g} s"
                    + (f" (last: {last_seen.describe()})" if last_seen else " (no status for it)"),
                    last_seen,
                )
            heard = self._latest.received if self._latest is not None else start
            if now - max(heard, start) >= silence:
                raise GraphUnavailable(
                    f"no {join_name(self.namespace, 'path_status')} for {silence:g} s while waiting for goal {goal_id}"
                )

    def stop(self, timeout: float | None = None) -> TriggerResult:
        """Controlled stop of the current goal (path node ``stop``)."""
        return self._trigger("stop", timeout)

    def estop(self, timeout: float | None = None) -> TriggerResult:
        """Emergency stop (``estop`` on the sim or hw node)."""
        return self._trigger("estop", timeout)

    def reset_estop(self, timeout: float | None = None) -> TriggerResult:
        """Clear the emergency stop (``reset_estop`` on the sim or hw node)."""
        return self._trigger("reset_estop", timeout)

    # -- parameters of the graph's nodes (rclpy's parameter services; no ros2 CLI on PyPI) ---
    def _param_client(self, srv_type: Any, node: str, service: str) -> Any:
        name = f"{node_path(self.namespace, node)}/{service}"
        client = self._param_clients.get(name)
        if client is None:
            client = self._param_clients[name] = self.node.create_client(srv_type, name)
        return client

    def list_parameters(self, node: str, timeout: float | None = None) -> list[str]:
        """Names of every parameter ``node`` declares (``control``, ``path``, ``sim``, ``hw`` or a
        node name), sorted."""
        from rcl_interfaces.srv import ListParameters

        res = self._call(self._param_client(ListParameters, node, "list_parameters"), ListParameters.Request(), timeout)
        return sorted(res.result.names)

    def get_parameters(
        self, node: str, names: Sequence[str], timeout: float | None = None
    ) -> dict[str, tuple[int, Any] | None]:
        """``{name: (type code, value)}`` for ``names`` of ``node``; type 0 (``NOT_SET``, value
        None) = declared but holding no value (the node uses its built-in default); None = the
        node declares no such parameter."""
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        req = GetParameters.Request(names=list(names))
        res = self._call(self._param_client(GetParameters, node, "get_parameters"), req, timeout)
        if len(res.values) != len(names):
            # rclpy answers no values at all when one name is undeclared: ask for the declared ones.
            declared = set(self.list_parameters(node, timeout))
            known = [n for n in names if n in declared]
            got = self.get_parameters(node, known, timeout) if known else {}
            return {n: got.get(n) for n in names}
        return {
            n: (int(v.type), parameter_value_to_python(v) if v.type else None) for n, v in zip(names, res.values)
        }

    def set_parameters(self, node: str, values: dict[str, Any], timeout: float | None = None) -> TriggerResult:
        """Set ``values`` on ``node`` all at once (SetParametersAtomically: all or none).

        Each value is converted to the type the node reports for it now (integers to floats
        for doubles), or for a parameter holding no value yet given the type its YAML implies
        (see :mod:`kbcrane_cli.param_text`); text is parsed as YAML.
        :raises ParamTextError: a value that does not fit, or a name the node does not declare.
        """
        from rcl_interfaces.srv import SetParametersAtomically
        from rclpy.parameter import Parameter

        from kbcrane_cli.param_text import ParamTextError, typed_value

        full = node_path(self.namespace, node)
        current = self.get_parameters(node, list(values), timeout)
        params = []
        for name, value in values.items():
            now = current[name]
            if now is None:
                raise ParamTextError(f"{full} declares no parameter '{name}' (kbcrane param list {node})")
            try:
                kind, typed = typed_value(value, now[0], name)
            except ParamTextError as exc:
                raise ParamTextError(f"{full}: {exc}") from None
            params.append(Parameter(name, Parameter.Type(kind), typed).to_parameter_msg())
        req = SetParametersAtomically.Request(parameters=params)
        res = self._call(self._param_client(SetParametersAtomically, node, "set_parameters_atomically"), req, timeout)
        return TriggerResult(bool(res.result.successful), str(res.result.reason))

    def latest_status(self, timeout: float | None = 0.0) -> PathStatusInfo | None:
        """The newest path_status received, waiting up to ``timeout`` s for a first one.

        path_status is transient-local, so a fresh client receives the latest at once.
        """
        if self.spin_until(lambda: self._latest is not None, timeout):
            self.spin_for(0.05)  # take the rest of the transient-local burst (newest wins)
        return self._latest

    def close(self) -> None:
        """Destroy the node, shut the private context down and free its participant (idempotent)."""
        from kbcrane_base.dds import close_context, context_ok

        if context_ok(self._context):
            self._executor.shutdown()
            self.node.destroy_node()
            close_context(self._context)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _replace(info: PathStatusInfo, **changes: Any) -> PathStatusInfo:
    return replace(info, **changes)

"""The path node's actuator_state input: the newest sample, in configured actuator order, on demand."""

from __future__ import annotations

import math
import threading

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from kbcrane_base.polled import PolledSubscription

_NS = 1_000_000_000


class StateInput:
    """The newest actuator_state in configured actuator order, with its receive time.

    A :class:`~kbcrane_base.polled.PolledSubscription` drained on demand: no executor callback
    runs per 1 kHz message (an executor callback per message costs this node several times the
    CPU; docs/measurements.md). :meth:`update` is called by the executor thread (goal arrival,
    status timer) and by the loop thread (while a goal runs); a lock serializes them, and
    :attr:`latest` is replaced as one tuple so a reader never pairs a position with another
    message's receive time.
    """

    def __init__(self, node: Node, names: list[str], with_velocity: bool = False) -> None:
        self._names = names
        self._n = len(names)
        self._with_velocity = with_velocity  #: convert velocity too (only the standstill check uses it)
        self._lock = threading.Lock()
        self._index: np.ndarray | None = None
        self._index_for: list[str] | None = None
        #: Newest valid (position (N,), receive time [ns, system clock], velocity (N,) or None
        #: when not wanted or the message carries no usable one); None before the first.
        self.latest: tuple[np.ndarray, int, np.ndarray | None] | None = None
        self.problem = "no actuator_state received"  #: why the newest message was unusable
        self.messages = 0
        self._sub: PolledSubscription[JointState] = PolledSubscription(node, JointState, "actuator_state")

    @property
    def position(self) -> np.ndarray | None:
        """Newest valid position (N,) [rad, m] (do not modify it)."""
        latest = self.latest
        return None if latest is None else latest[0]

    @property
    def received_ns(self) -> int:
        """Receive time of :attr:`position` (system clock) [ns], 0 before the first."""
        latest = self.latest
        return 0 if latest is None else latest[1]

    def update(self) -> None:
        """Take the newest message, if any, and convert it (thread-safe)."""
        with self._lock:
            self._update()

    def _update(self) -> None:
        got = self._sub.take_latest()
        if got is None:
            return
        self.messages = self._sub.taken
        msg, received = got
        names = list(msg.name)
        pos = np.asarray(msg.position, dtype=float)
        vel = np.asarray(msg.velocity, dtype=float) if self._with_velocity else None
        if names and names != self._names:
            if names != self._index_for:
                try:
                    self._index = np.array([names.index(a) for a in self._names])
                except ValueError:
                    self._index = None
                self._index_for = names
            if self._index is None or pos.size != len(names):
                missing = [a for a in self._names if a not in names]
                self.problem = f"actuator_state lacks {missing}" if missing else "actuator_state is malformed"
                return
            pos = pos[self._index]
            if vel is not None:
                vel = vel[self._index] if vel.size == len(names) else None
        elif pos.size != self._n:
            self.problem = f"actuator_state has {pos.size} positions, expected {self._n}"
            return
        if not np.all(np.isfinite(pos)):
            self.problem = "actuator_state has NaN or inf positions"
            return
        # Velocity is optional in a JointState: without one (or a broken one) only the
        # stopped-velocity check cannot pass; position supervision goes on.
        if vel is not None and not (vel.size == self._n and np.all(np.isfinite(vel))):
            vel = None
        self.latest = (pos, received, vel)
        self.problem = ""

    def age(self, now_sys_ns: int) -> float:
        """Seconds since the newest valid state arrived (inf when none)."""
        latest = self.latest
        if latest is None:
            return math.inf
        return max(0.0, (now_sys_ns - latest[1]) / _NS)

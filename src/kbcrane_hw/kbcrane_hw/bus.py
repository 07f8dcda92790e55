"""Opening python-can buses from parameters, classifying CAN errors, and a fault-injecting bus.

No rclpy. :class:`FaultyBus` is a real :class:`can.BusABC` over another bus (``virtual`` in the
tests and the bench) that raises on ``send``/``recv`` the way drivers do when the controller is
bus-off, the transmit queue is full (``ENOBUFS``, "No buffer space available") or the interface
is gone (USB adapter unplugged, ``ip link set can0 down``).
"""

from __future__ import annotations

import enum
import errno
import os
import subprocess
import threading
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import can

from kbcrane_base.param_values import ConfigError, integer


@dataclass(frozen=True)
class BusParams:
    """Which python-can bus to open (``can.Bus(interface=..., channel=..., bitrate=...)``).

    ``bitrate`` is passed only to interfaces that configure it themselves (pcan, kvaser, ...);
    SocketCAN's bitrate is set with ``ip link`` (see README, bring-up).
    """

    interface: str = "socketcan"
    channel: str = "can0"
    bitrate: int = 500_000
    port: int = 43113  #: udp_multicast only
    receive_own_messages: bool = False

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> BusParams:
        """The bus a node's parameters name (``interface``, ``channel``, ``bitrate``, ``udp_port``;
        missing ones keep the defaults). :raises ConfigError: naming the bad parameter."""
        d = cls()
        interface = params.get("interface", d.interface)
        if not isinstance(interface, str) or not interface:
            raise ConfigError(f"parameter 'interface' must be a python-can interface name, got {interface!r}")
        return cls(
            interface=interface,
            channel=str(params.get("channel", d.channel)),
            bitrate=integer(params, "bitrate", d.bitrate, 10_000, 8_000_000),
            port=integer(params, "udp_port", d.port, 1, 65535),
        )

    def open(self) -> can.BusABC:
        """Open the bus; raises whatever python-can raises (callers handle it)."""
        if self.interface == "udp_multicast":
            ensure_multicast_route()
        kwargs: dict[str, Any] = {}
        if self.interface == "udp_multicast":
            kwargs.update(port=self.port, fd=False)
        elif self.interface == "virtual":
            kwargs.update(receive_own_messages=self.receive_own_messages, preserve_timestamps=False)
        elif self.interface != "socketcan":
            kwargs.update(bitrate=self.bitrate, receive_own_messages=self.receive_own_messages)
        else:
            kwargs.update(receive_own_messages=self.receive_own_messages)
        return can.Bus(interface=self.interface, channel=self.channel, **kwargs)


def ensure_multicast_route() -> bool:
    """Inside kbcrane's private network namespace only: route IPv4 multicast to loopback.

    python-can's udp_multicast joins a multicast group, which fails with ENODEV ("No such
    device") in a namespace whose only link is ``lo`` and which has no multicast route. This
    adds ``224.0.0.0/4 dev lo`` there, and does nothing anywhere else (never touches a host's
    routing): it requires KBCRANE_NETNS=1 (set by scripts/isolated.sh) and ``lo`` as the only link.

    :returns: whether a route is in place (or was not needed).
    """
    if os.environ.get("KBCRANE_NETNS") != "1":
        return False
    try:
        links = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True, timeout=2).stdout
        if [ln.split(": ")[1] for ln in links.splitlines() if ": " in ln] != ["lo"]:
            return False
        routes = subprocess.run(
            ["ip", "route", "show", "224.0.0.0/4"], capture_output=True, text=True, timeout=2
        ).stdout
        if "224.0.0.0/4" in routes:
            return True
        return (
            subprocess.run(
                ["ip", "route", "add", "224.0.0.0/4", "dev", "lo"], capture_output=True, timeout=2
            ).returncode
            == 0
        )
    except (OSError, subprocess.SubprocessError):
        return False


class ErrorKind(enum.Enum):
    """What a CAN send/receive failure means for recovery."""

    TX_BUFFER_FULL = "tx_buffer_full"  #: ENOBUFS / transmit queue full: transient, drop the frame
    BUS_OFF = "bus_off"  #: controller bus-off or other driver error: retry, reopen if it persists
    INTERFACE_GONE = "interface_gone"  #: ENODEV / ENETDOWN / ENXIO / EBADF: close and reopen
    OTHER = "other"


_GONE = {errno.ENODEV, errno.ENETDOWN, errno.ENXIO, errno.EBADF, errno.ENOENT, errno.EPIPE, errno.ESHUTDOWN}


def classify_error(exc: BaseException) -> ErrorKind:
    """Classify an exception from ``bus.send`` / ``bus.recv``."""
    code = getattr(exc, "error_code", None)
    if code is None and isinstance(exc, OSError):
        code = exc.errno
    text = str(exc).lower()
    if code == errno.ENOBUFS or "no buffer space" in text or "buffer full" in text:
        return ErrorKind.TX_BUFFER_FULL
    if code in _GONE or "no such device" in text or "network is down" in text:
        return ErrorKind.INTERFACE_GONE
    if isinstance(exc, (can.CanError, OSError)):
        return ErrorKind.BUS_OFF
    return ErrorKind.OTHER


class BusFault(enum.Enum):
    """Faults :class:`FaultyBus` can produce."""

    NONE = "none"
    BUS_OFF = "bus_off"  #: send raises CanOperationError("bus-off"); frames are lost
    ENOBUFS = "enobufs"  #: send raises OSError(ENOBUFS, "No buffer space available")
    GONE = "gone"  #: send and recv raise CanOperationError(ENODEV); reopening fails too


class FaultyBus(can.BusABC):
    """A bus that forwards to ``inner`` unless its :class:`FaultControl` has a fault active.

    Open it through :meth:`FaultControl.factory` (the hw core's bus factory), so that an
    "interface gone" fault also makes reopening fail, and a bus that saw the interface go
    stays dead afterwards (as the handle of an unplugged USB adapter does): recovery needs a
    reopen, exactly as on real hardware.
    """

    def __init__(self, inner: can.BusABC, control: "FaultControl", **kwargs: Any) -> None:
        self._inner = inner
        self._control = control
        self.dead = False
        self.sent = 0
        super().__init__(channel="faulty", **kwargs)
        self.channel_info = f"faulty({inner.channel_info})"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        fault = self._control.fault
        if self.dead or fault is BusFault.GONE:
            raise can.CanOperationError("Failed to transmit: No such device", errno.ENODEV)
        if fault is BusFault.BUS_OFF:
            raise can.CanOperationError("Failed to transmit: controller is bus-off")
        if fault is BusFault.ENOBUFS:
            raise OSError(errno.ENOBUFS, "No buffer space available")
        self._inner.send(msg, timeout)
        self.sent += 1

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self.dead or self._control.fault is BusFault.GONE:
            raise can.CanOperationError("Error receiving: No such device", errno.ENODEV)
        return self._inner.recv(timeout), False

    def shutdown(self) -> None:
        super().shutdown()
        self._inner.shutdown()


class FaultControl:
    """The switch shared by the :class:`FaultyBus` instances it opens.

    :param open_inner: opens the underlying bus (e.g. ``virtual`` on a test channel).
    """

    def __init__(self, open_inner: Callable[[], can.BusABC]) -> None:
        self._open_inner = open_inner
        self._lock = threading.Lock()
        self._buses: list[FaultyBus] = []
        self.fault = BusFault.NONE
        self.opens = 0
        self.open_failures = 0

    def set_fault(self, fault: BusFault) -> None:
        """Switch the fault (thread-safe). GONE kills every bus opened so far, for good."""
        with self._lock:
            self.fault = fault
            if fault is BusFault.GONE:
                for b in self._buses:
                    b.dead = True

    def factory(self) -> can.BusABC:
        """Open a new :class:`FaultyBus`; raises CanInitializationError while GONE is active."""
        with self._lock:
            if self.fault is BusFault.GONE:
                self.open_failures += 1
                raise can.CanInitializationError("Failed to open bus: No such device", errno.ENODEV)
            self.opens += 1
            bus = FaultyBus(self._open_inner(), self)
            self._buses = [b for b in self._buses if not b.dead] + [bus]
        return bus

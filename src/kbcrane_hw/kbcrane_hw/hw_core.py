"""The hardware interface's loop logic: CAN in and out, every watchdog, no rclpy.

:class:`HwCore` owns the python-can bus (opened through an injected factory, so tests give it
``virtual`` or a :class:`~kbcrane_hw.bus.FaultyBus`). The node calls :meth:`HwCore.step` once per
loop tick (1 kHz) from its loop thread with the newest ``valve_command`` (or None) and publishes
what it returns; :meth:`HwCore.estop` may be called from any thread.

Safety rules:

* The valve-command side (no command yet, stale, invalid, several publishers, estop) is
  :class:`kbcrane_base.command_gate.CommandGate`, the gate the sim node uses too; its faults
  are the low bits of :class:`Fault`, under the same names.
* A VALVE_CMD in RUN mode is sent only in the tick that took a fresh, valid ``valve_command``;
  there is no periodic task repeating it, so a stalled process sends nothing and the I/O
  module's own command watchdog goes neutral.
* Any fault in :data:`NEUTRAL_FAULTS` makes every tick send the explicit neutral frame
  (CmdMode NEUTRAL, or ESTOP while the estop is latched, every value exactly 0) for as long as
  it lasts; "output off" is never used.
* CAN errors never raise out of :meth:`step`: they are classified
  (:func:`~kbcrane_hw.bus.classify_error`), counted, reported, and the bus is closed and
  reopened every ``reopen_period`` when the interface is gone or errors persist.
"""

from __future__ import annotations

import enum
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import can

from kbcrane_base.command_gate import GATE_BITS, CommandGate, describe, headline, severity
from kbcrane_base.command_gate import Fault as GateFault
from kbcrane_base.param_values import ConfigError
from kbcrane_hw.bus import ErrorKind, classify_error
from kbcrane_hw.codec import CmdMode, Codec, IoState, SensorSample, Status, counter_ok

# SocketCAN error-frame classes (linux/can/error.h); python-can delivers them as is_error_frame.
CAN_ERR_CRTL = 0x004
CAN_ERR_BUSOFF = 0x040
CAN_ERR_RESTARTED = 0x100
CAN_ERR_CRTL_RX_PASSIVE = 0x10
CAN_ERR_CRTL_TX_PASSIVE = 0x20


class Fault(enum.IntFlag):
    """Conditions of the hardware interface. Every one but NO_COMMAND_YET is an ERROR.

    The first five are the valve-command gate's (:class:`kbcrane_base.command_gate.Fault`: same
    names, same bits, so the gate's word is ORed in as it is); the rest are the CAN side's.
    """

    NONE = 0
    NO_COMMAND_YET = int(GateFault.NO_COMMAND_YET)  #: no valve_command since start or reset_estop (WARN)
    COMMAND_STALE = int(GateFault.COMMAND_STALE)  #: none for command_timeout (50 ms)
    COMMAND_INVALID = int(GateFault.COMMAND_INVALID)  #: wrong length or NaN/inf in u
    MULTIPLE_PUBLISHERS = int(GateFault.MULTIPLE_PUBLISHERS)  #: more than one publisher on valve_command
    ESTOP = int(GateFault.ESTOP)  #: estop latched until reset_estop
    SENSOR_STALE = enum.auto()  #: no valid SENSOR_POS for sensor_timeout (20 ms)
    SENSOR_CORRUPT = enum.auto()  #: bad checksum, length or alive counter
    SENSOR_INVALID = enum.auto()  #: a sensor's valid bit is 0
    IO_FAULT = enum.auto()  #: the I/O module reports IoState FAULT
    BUS_ERROR = enum.auto()  #: send or receive failed (bus-off, ENOBUFS, ...)
    BUS_DOWN = enum.auto()  #: no bus open (interface gone); reopening
    FOREIGN_COMMANDER = enum.auto()  #: VALVE_CMD frames on the bus that this node did not send


#: Every fault that forces neutral frames (all of them).
NEUTRAL_FAULTS = Fault(sum(f.value for f in Fault if f is not Fault.NONE))
SENSOR_FAULTS = Fault.SENSOR_STALE | Fault.SENSOR_CORRUPT | Fault.SENSOR_INVALID


class Warning_(enum.IntFlag):
    """Conditions reported as WARN that do not force neutral by themselves."""

    NONE = 0
    STATUS_STALE = enum.auto()  #: no IO_STATUS heartbeat for status_timeout
    IO_OUTPUTS_NEUTRAL = enum.auto()  #: the module holds valves neutral although we send RUN
    IO_TIMEOUT_SHORT = enum.auto()  #: module's CmdTimeout <= our command_timeout


@dataclass(frozen=True)
class HwConfig:
    """Timing and recovery parameters of ``kbcrane_hw_node`` (seconds unless stated)."""

    command_timeout: float = 0.05  #: no valve_command this long: neutral + ERROR
    sensor_timeout: float = 0.02  #: no valid sensor frame this long: neutral + ERROR
    sensor_period: float = 0.001  #: the I/O module's sample period (velocity differences)
    recover_frames: int = 20  #: consecutive good frames (or sends) that clear a sensor/bus fault
    status_timeout: float = 0.5  #: heartbeat missing this long: WARN
    reopen_period: float = 0.5  #: between attempts to reopen a closed bus
    reopen_after_errors: int = 20  #: consecutive send failures before the bus is reopened
    foreign_timeout: float = 0.5  #: FOREIGN_COMMANDER clears after this long without one
    velocity_cutoff_hz: float = 20.0  #: first-order low-pass on the position difference
    send_timeout: float = 0.0  #: python-can send timeout; 0 never blocks the loop
    max_rx_per_tick: int = 64  #: frames drained per tick at most

    def validate(self) -> str | None:
        """Why this configuration is unusable, or None."""
        for key in (
            "command_timeout",
            "sensor_timeout",
            "sensor_period",
            "status_timeout",
            "reopen_period",
            "foreign_timeout",
            "velocity_cutoff_hz",
        ):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0):
                return f"{key} must be > 0, got {v}"
        if self.sensor_timeout <= self.sensor_period:
            return f"sensor_timeout ({self.sensor_timeout}) must exceed sensor_period ({self.sensor_period})"
        for key in ("recover_frames", "reopen_after_errors", "max_rx_per_tick"):
            if getattr(self, key) < 1:
                return f"{key} must be >= 1, got {getattr(self, key)}"
        if not (math.isfinite(self.send_timeout) and self.send_timeout >= 0):
            return f"send_timeout must be >= 0, got {self.send_timeout}"
        return None

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "HwConfig":
        """Build from parameters (missing keys keep the defaults). :raises ConfigError:"""
        kw: dict[str, Any] = {}
        for f in cls.__dataclass_fields__.values():
            if f.name not in params:
                continue
            v = params[f.name]
            want = int if f.type in ("int", int) else float
            if isinstance(v, bool) or not isinstance(v, (int, float)) or (want is int and not isinstance(v, int)):
                raise ConfigError(
                    f"parameter '{f.name}' must be {'an integer' if want is int else 'a number'}, got {v!r}"
                )
            kw[f.name] = want(v)
        cfg = cls(**kw)
        reason = cfg.validate()
        if reason is not None:
            raise ConfigError(reason)
        return cfg


@dataclass(frozen=True, slots=True)
class ActuatorState:
    """One sensor sample in actuator space, ready to publish as sensor_msgs/JointState."""

    position: tuple[float, ...]  #: [rad, m, m] (paper eq 14)
    velocity: tuple[float, ...]  #: filtered difference [rad/s, m/s, m/s]
    stamp: float  #: receive time, wall clock [s] (the ROS system clock)
    counter: int


@dataclass(frozen=True, slots=True)
class CommandInput:
    """The newest valve_command the loop took: u in configured order."""

    u: Sequence[float]


@dataclass(frozen=True, slots=True)
class StepResult:
    """What one tick did."""

    state: ActuatorState | None  #: newest valid sample received this tick, or None
    sent: CmdMode | None  #: mode of the VALVE_CMD sent this tick, None if none was sent
    faults: Fault


@dataclass
class Counters:
    """Counts since start (never reset; rates come from their differences)."""

    tx_command: int = 0
    tx_neutral: int = 0
    tx_estop: int = 0
    tx_errors: int = 0
    tx_buffer_full: int = 0
    tx_bus_off: int = 0
    tx_interface_gone: int = 0
    rx_frames: int = 0
    rx_errors: int = 0
    rx_sensor: int = 0
    rx_status: int = 0
    rx_echo: int = 0
    rx_foreign_command: int = 0
    rx_other: int = 0
    bad_checksum: int = 0
    bad_counter: int = 0
    bad_length: int = 0
    sensor_invalid: int = 0
    sensor_frames_lost: int = 0  #: alive-counter jumps minus one (tolerated losses)
    error_frames: int = 0
    bus_off_events: int = 0
    bus_opens: int = 0
    bus_open_failures: int = 0
    sensor_timeouts: int = 0


@dataclass(frozen=True)
class HwSnapshot:
    """Everything /diagnostics reports; built in the loop, read by the executor."""

    level: int  #: 0 OK, 1 WARN, 2 ERROR
    message: str
    faults: Fault
    warnings: Warning_
    values: dict[str, Any] = field(default_factory=dict)


# Plain-int copies of the flags for the 1 kHz path.
_SENSOR_STALE = int(Fault.SENSOR_STALE)
_SENSOR_CORRUPT = int(Fault.SENSOR_CORRUPT)
_SENSOR_INVALID = int(Fault.SENSOR_INVALID)
_IO_FAULT = int(Fault.IO_FAULT)
_BUS_ERROR = int(Fault.BUS_ERROR)
_BUS_DOWN = int(Fault.BUS_DOWN)
_FOREIGN_COMMANDER = int(Fault.FOREIGN_COMMANDER)
_ESTOP = int(Fault.ESTOP)
_W_STATUS_STALE = int(Warning_.STATUS_STALE)
_W_IO_OUTPUTS_NEUTRAL = int(Warning_.IO_OUTPUTS_NEUTRAL)
_W_IO_TIMEOUT_SHORT = int(Warning_.IO_TIMEOUT_SHORT)
_NEUTRAL = int(NEUTRAL_FAULTS)
_SENSOR = int(SENSOR_FAULTS)
_CAN_SIDE = _NEUTRAL & ~GATE_BITS  #: the faults this core sets itself; the gate sets the rest


class HwCore:
    """CAN side of ``kbcrane_hw_node``: call :meth:`step` every tick from one thread.

    :param codec: the protocol.
    :param config: timing and recovery parameters.
    :param bus_factory: opens the bus (``BusParams.open`` or a test factory); may raise.
    :param clock: monotonic time [s] for the watchdogs.
    :param wall: wall-clock time [s] for stamps (ROS system clock).
    """

    def __init__(
        self,
        codec: Codec,
        config: HwConfig,
        bus_factory: Callable[[], can.BusABC],
        clock: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
    ) -> None:
        self.codec = codec
        self.cfg = config
        self._factory = bus_factory
        self._clock = clock
        self._wall = wall
        self._lock = threading.Lock()  # guards the bus between the loop and estop()
        self.bus: can.BusABC | None = None
        self.n = codec.n
        self.counters = Counters()
        #: the valve-command side: watchdog, single publisher, invalid commands, estop latch
        self.gate = CommandGate(codec.n, config.command_timeout)
        self._f = self.gate.bits | _SENSOR_STALE | _BUS_DOWN
        self._w = _W_STATUS_STALE
        self.last_error = ""
        self._tx_counter = 0
        self._sent_payloads: deque[bytes] = deque(maxlen=64)
        self._sent_set: dict[bytes, int] = {}
        now = clock()
        self._start = now
        self._next_reopen = now
        self._tx_streak = 0
        self._tx_fail_streak = 0
        self._sensor_last_counter: int | None = None
        self._sensor_good_streak = 0
        self._sensor_time: float | None = None
        self._status_last_counter: int | None = None
        self._status_time: float | None = None
        self._foreign_time: float | None = None
        self._io_neutral_since: float | None = None
        self._x_prev: list[float] | None = None
        self._v = [0.0] * self.n
        self._tau = 1.0 / (2.0 * math.pi * config.velocity_cutoff_hz)
        self.io_state: int | None = None
        self.io_faults = 0
        self.io_cmd_timeout_ms: int | None = None
        self.bus_state = "down"
        self.last_state: ActuatorState | None = None
        self._stats_time = now
        self._stats_prev = Counters()
        self.rates: dict[str, float] = {}
        self.snapshot = HwSnapshot(2, "starting", Fault(self._f), Warning_(self._w))

    @property
    def faults(self) -> Fault:
        """Active conditions (a plain int inside the loop: IntFlag operators are many times
        slower than int ones, hw rows ``intflag_round_us`` / ``int_round_us`` in bench/results.md)."""
        return Fault(self._f)

    @property
    def warnings(self) -> Warning_:
        """Active WARN-only conditions."""
        return Warning_(self._w)

    # --- life cycle ---------------------------------------------------------------------------
    def open(self) -> bool:
        """Try to open the bus now; never raises. :returns: whether a bus is open."""
        with self._lock:
            return self._open_locked(self._clock())

    def close(self) -> None:
        """Send a last neutral frame (best effort) and shut the bus down."""
        with self._lock:
            if self.bus is not None:
                mode = CmdMode.ESTOP if self.gate.estopped else CmdMode.NEUTRAL
                self._send_locked(self.codec.neutral_command(self._tx_counter, mode), mode)
                self._drop_bus_locked(self._clock(), reason="closed")

    def send_neutral(self) -> bool:
        """Send one neutral frame now (ESTOP mode while latched), from any thread."""
        with self._lock:
            mode = CmdMode.ESTOP if self.gate.estopped else CmdMode.NEUTRAL
            return self.bus is not None and self._send_locked(self.codec.neutral_command(self._tx_counter, mode), mode)

    # --- commands from other threads ----------------------------------------------------------
    def estop(self) -> str:
        """Latch the emergency stop and send a neutral frame at once (any thread)."""
        with self._lock:
            self.gate.estop()
            self._f |= _ESTOP
            sent = self.bus is not None and self._send_locked(
                self.codec.neutral_command(self._tx_counter, CmdMode.ESTOP), CmdMode.ESTOP
            )
        return (
            "estop latched; neutral frame sent"
            if sent
            else "estop latched; bus not writable (neutral on the next successful send)"
        )

    def reset_estop(self) -> str:
        """Release the estop latch; valves move again only on the next fresh valve_command."""
        with self._lock:
            text = self.gate.reset_estop()
            self._f = (self._f & _CAN_SIDE) | self.gate.bits
        return text

    @property
    def estopped(self) -> bool:
        return self.gate.estopped

    def set_publisher_count(self, count: int) -> None:
        """Publishers on valve_command (graph query done by the node off the loop)."""
        self.gate.set_publisher_count(count)

    # --- the tick -----------------------------------------------------------------------------
    def step(self, command: CommandInput | None, now: float | None = None) -> StepResult:
        """One loop tick: receive, check every watchdog, send at most one VALVE_CMD.

        Never raises for CAN or data errors (they become faults); the loop's own on_error
        would still catch a bug, and the I/O module's watchdog covers a dead loop.
        """
        t = self._clock() if now is None else now
        with self._lock:
            if self.bus is None and t >= self._next_reopen:
                self._open_locked(t)
            newest = self._receive_locked(t) if self.bus is not None else None
            gate = self.gate
            u = gate.update(t, None if command is None else command.u)
            if command is not None and not gate.fresh:
                self.last_error = gate.last_invalid
            self._f = (self._f & _CAN_SIDE) | gate.bits
            self._update_watchdogs(t)
            # A RUN frame only for a fresh command: nothing repeats a stale one (module docstring).
            sent = self._send_tick_locked(u.tolist() if gate.fresh else None)
            return StepResult(state=newest, sent=sent, faults=Fault(self._f))

    def _update_watchdogs(self, t: float) -> None:
        """The CAN side's watchdogs (the gate has run its own this tick)."""
        cfg = self.cfg
        f = self._f
        if self._sensor_time is None or t - self._sensor_time > cfg.sensor_timeout:
            if not f & _SENSOR_STALE:
                self.counters.sensor_timeouts += 1
                self._sensor_good_streak = 0
            f |= _SENSOR_STALE
        elif f & _SENSOR and self._sensor_good_streak >= cfg.recover_frames:
            f &= ~_SENSOR
        if self._foreign_time is not None and t - self._foreign_time > cfg.foreign_timeout:
            f &= ~_FOREIGN_COMMANDER
            self._foreign_time = None
        if self.io_state == IoState.FAULT:
            f |= _IO_FAULT
        else:
            f &= ~_IO_FAULT
        w = self._w
        if self._status_time is None or t - self._status_time > cfg.status_timeout:
            w |= _W_STATUS_STALE
            self.io_state = None
            f &= ~_IO_FAULT
        else:
            w &= ~_W_STATUS_STALE
        if self.io_cmd_timeout_ms is not None and self.io_cmd_timeout_ms * 1e-3 <= cfg.command_timeout:
            w |= _W_IO_TIMEOUT_SHORT
        else:
            w &= ~_W_IO_TIMEOUT_SHORT
        # The module holding valves neutral while we run for a while: a module-side watchdog.
        if self._io_neutral_since is not None and not (f & _NEUTRAL) and t - self._io_neutral_since > 0.1:
            w |= _W_IO_OUTPUTS_NEUTRAL
        else:
            w &= ~_W_IO_OUTPUTS_NEUTRAL
        self._f = f
        self._w = w

    def _send_tick_locked(self, new_cmd: Sequence[float] | None) -> CmdMode | None:
        if self.bus is None:
            return None
        if self._f & _ESTOP:
            mode = CmdMode.ESTOP
            msg = self.codec.neutral_command(self._tx_counter, CmdMode.ESTOP)
        elif self._f & _NEUTRAL:
            mode = CmdMode.NEUTRAL
            msg = self.codec.neutral_command(self._tx_counter, CmdMode.NEUTRAL)
        elif new_cmd is not None:
            mode = CmdMode.RUN
            clipped, _ = self.codec.clip_command(new_cmd)
            msg = self.codec.encode_command(clipped, self._tx_counter, CmdMode.RUN)
        else:
            return None
        return mode if self._send_locked(msg, mode) else None

    def _send_locked(self, msg: can.Message, mode: CmdMode) -> bool:
        bus = self.bus
        if bus is None:
            return False
        try:
            bus.send(msg, timeout=self.cfg.send_timeout)
        except (can.CanError, OSError, ValueError) as exc:
            self._on_bus_error(exc, tx=True)
            return False
        self._tx_counter = (self._tx_counter + 1) % self.codec.counter_modulus
        payload = bytes(msg.data)
        if len(self._sent_payloads) == self._sent_payloads.maxlen:
            old = self._sent_payloads[0]
            left = self._sent_set.get(old, 1) - 1
            if left <= 0:
                self._sent_set.pop(old, None)
            else:
                self._sent_set[old] = left
        self._sent_payloads.append(payload)
        self._sent_set[payload] = self._sent_set.get(payload, 0) + 1
        c = self.counters
        if mode == CmdMode.RUN:
            c.tx_command += 1
        elif mode == CmdMode.ESTOP:
            c.tx_estop += 1
        else:
            c.tx_neutral += 1
        self._tx_fail_streak = 0
        self._tx_streak += 1
        if self._f & _BUS_ERROR and self._tx_streak >= self.cfg.recover_frames:
            self._f &= ~_BUS_ERROR
            self.bus_state = "active"
        return True

    def _on_bus_error(self, exc: BaseException, tx: bool) -> None:
        kind = classify_error(exc)
        c = self.counters
        if tx:
            c.tx_errors += 1
            self._tx_fail_streak += 1
            if kind is ErrorKind.TX_BUFFER_FULL:
                c.tx_buffer_full += 1
            elif kind is ErrorKind.INTERFACE_GONE:
                c.tx_interface_gone += 1
            else:
                c.tx_bus_off += 1
        else:
            c.rx_errors += 1
        self._tx_streak = 0
        self._f |= _BUS_ERROR
        self.bus_state = kind.value
        self.last_error = f"{'send' if tx else 'receive'}: {type(exc).__name__}: {exc}"
        if kind is ErrorKind.INTERFACE_GONE or self._tx_fail_streak >= self.cfg.reopen_after_errors:
            self._drop_bus_locked(self._clock(), reason=kind.value)

    def _open_locked(self, t: float) -> bool:
        if self.bus is not None:
            return True
        try:
            self.bus = self._factory()
        except Exception as exc:  # noqa: BLE001 - any driver error: stay down, retry later
            self.counters.bus_open_failures += 1
            self.last_error = f"open: {type(exc).__name__}: {exc}"
            self._next_reopen = t + self.cfg.reopen_period
            self._f |= _BUS_DOWN
            return False
        self.counters.bus_opens += 1
        self._f &= ~_BUS_DOWN
        self.bus_state = "active" if not self._f & _BUS_ERROR else self.bus_state
        self._sensor_last_counter = None  # frames were lost while down: resync counters
        self._status_last_counter = None
        self._tx_fail_streak = 0
        return True

    def _drop_bus_locked(self, t: float, reason: str) -> None:
        bus, self.bus = self.bus, None
        if bus is not None:
            try:
                bus.shutdown()
            except Exception:  # noqa: BLE001 - a dead interface may fail to close; it is gone anyway
                pass
        self._f |= _BUS_DOWN
        self.bus_state = "down" if reason == "closed" else reason
        self._next_reopen = t + self.cfg.reopen_period

    # --- receive ------------------------------------------------------------------------------
    def _receive_locked(self, t: float) -> ActuatorState | None:
        newest: ActuatorState | None = None
        codec = self.codec
        sensor_id, status_id, cmd_id = codec.sensor_id, codec.status_id, codec.command_id
        for _ in range(self.cfg.max_rx_per_tick):
            bus = self.bus
            if bus is None:
                break
            try:
                msg = bus.recv(timeout=0.0)
            except (can.CanError, OSError, ValueError) as exc:
                self._on_bus_error(exc, tx=False)
                break
            if msg is None:
                break
            self.counters.rx_frames += 1
            if msg.is_error_frame:
                self._on_error_frame(msg)
                continue
            fid = msg.arbitration_id
            if fid == sensor_id:
                state = self._on_sensor(msg, t)
                if state is not None:
                    newest = state
            elif fid == status_id:
                self._on_status(msg, t)
            elif fid == cmd_id:
                if bytes(msg.data) in self._sent_set:
                    self.counters.rx_echo += 1  # our own frame (udp_multicast loops back)
                else:
                    self.counters.rx_foreign_command += 1
                    self._foreign_time = t
                    self._f |= _FOREIGN_COMMANDER
            else:
                self.counters.rx_other += 1
        if newest is not None:
            self.last_state = newest
        return newest

    def _count_status(self, st: Status) -> None:
        c = self.counters
        if st is Status.BAD_CHECKSUM:
            c.bad_checksum += 1
        elif st is Status.BAD_LENGTH:
            c.bad_length += 1
        elif st is Status.WRONG_COUNTER:
            c.bad_counter += 1
        else:
            c.rx_other += 1

    def _on_sensor(self, msg: can.Message, t: float) -> ActuatorState | None:
        res = self.codec.decode_sensor(msg)
        self.counters.rx_sensor += 1
        if isinstance(res, Status):
            self._count_status(res)
            self._sensor_bad()
            return None
        sample: SensorSample = res
        last = self._sensor_last_counter
        self._sensor_last_counter = sample.counter  # resync on a jump so one loss is one error
        if not counter_ok(last, sample.counter, self.codec.counter_modulus, self.codec.config.max_counter_jump):
            self._count_status(Status.WRONG_COUNTER)
            self._sensor_bad()
            return None
        self._io_neutral_since = (self._io_neutral_since or t) if sample.outputs_neutral else None
        if not sample.all_valid:
            self.counters.sensor_invalid += 1
            self._f |= _SENSOR_INVALID
            self._sensor_good_streak = 0
            self._x_prev = None
            return None
        self._sensor_good_streak += 1
        jump = 1 if last is None else (sample.counter - last) % self.codec.counter_modulus
        self.counters.sensor_frames_lost += jump - 1
        fresh_gap = self._sensor_time is None or t - self._sensor_time > self.cfg.sensor_timeout
        self._sensor_time = t
        x = sample.position
        if self._x_prev is None or fresh_gap:
            self._v = [0.0] * self.n  # no trustworthy difference across a gap
        else:
            # Difference over the module's sample clock (counter steps), not receive times:
            # the bus and the OS batch frames, the module samples on a fixed period.
            dt = jump * self.cfg.sensor_period
            a = dt / (self._tau + dt)
            xp = self._x_prev
            self._v = [v + a * ((xi - xpi) / dt - v) for v, xi, xpi in zip(self._v, x, xp, strict=False)]
        self._x_prev = list(x)
        wall = self._wall()
        stamp = sample.timestamp if abs(sample.timestamp - wall) < 1.0 else wall
        return ActuatorState(position=x, velocity=tuple(self._v), stamp=stamp, counter=sample.counter)

    def _sensor_bad(self) -> None:
        self._f |= _SENSOR_CORRUPT
        self._sensor_good_streak = 0
        self._x_prev = None

    def _on_status(self, msg: can.Message, t: float) -> None:
        res = self.codec.decode_status(msg)
        self.counters.rx_status += 1
        if isinstance(res, Status):
            self._count_status(res)
            return
        last = self._status_last_counter
        self._status_last_counter = res.counter
        if not counter_ok(last, res.counter, self.codec.counter_modulus, self.codec.config.max_counter_jump):
            self._count_status(Status.WRONG_COUNTER)
            return
        self._status_time = t
        self.io_state = res.state
        self.io_faults = res.faults
        self.io_cmd_timeout_ms = res.cmd_timeout_ms

    def _on_error_frame(self, msg: can.Message) -> None:
        self.counters.error_frames += 1
        cls = msg.arbitration_id
        if cls & CAN_ERR_BUSOFF:
            self.counters.bus_off_events += 1
            self._f |= _BUS_ERROR
            self._tx_streak = 0
            self.bus_state = "bus_off"
            self.last_error = "error frame: controller bus-off"
        elif cls & CAN_ERR_RESTARTED:
            self.bus_state = "restarted"
        elif (
            cls & CAN_ERR_CRTL
            and len(msg.data) > 1
            and msg.data[1] & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)
        ):
            self.bus_state = "error_passive"

    # --- statistics and diagnostics -----------------------------------------------------------
    def _update_stats(self, t: float) -> None:
        dt = max(t - self._stats_time, 1e-9)
        now_c = self.counters
        prev = self._stats_prev
        self.rates = {
            k + "_per_s": (getattr(now_c, k) - getattr(prev, k)) / dt
            for k in (
                "tx_command",
                "tx_neutral",
                "tx_estop",
                "rx_sensor",
                "rx_status",
                "rx_frames",
                "tx_errors",
                "bad_checksum",
                "bad_counter",
            )
        }
        self._stats_prev = Counters(**vars(now_c))
        self._stats_time = t
        self.snapshot = self._build_snapshot(t)

    def _build_snapshot(self, t: float) -> HwSnapshot:
        f, w = Fault(self._f), Warning_(self._w)
        values: dict[str, Any] = {
            "faults": describe(f),
            "warnings": describe(w),
            "bus_state": self.bus_state,
            **self.gate.diagnostic_values(t),
            "sensor_age_s": (t - self._sensor_time) if self._sensor_time is not None else -1.0,
            "io_state": (
                "none"
                if self.io_state is None
                else (
                    IoState(self.io_state).name if self.io_state in IoState._value2member_map_ else str(self.io_state)
                )
            ),
            "io_faults": self.io_faults,
            "last_error": self.last_error,
        }
        values.update(self.rates)
        values.update(vars(self.counters))
        message = f"{headline(self._f)}: {describe(f, w)}"
        return HwSnapshot(level=severity(self._f, self._w), message=message, faults=f, warnings=w, values=values)

    def refresh_snapshot(self) -> HwSnapshot:
        """Rebuild the diagnostics snapshot now, rates over the time since the last call (any
        thread: the diagnostics timer calls it; it holds the loop's lock only briefly, figures:
        docs/measurements.md, 'Hardware node diagnostics')."""
        with self._lock:
            self._update_stats(self._clock())
            return self.snapshot

"""The kbcrane CAN protocol: frames described in ``config/kbcrane_io.dbc``, encoded with cantools.

Pure core: imports neither rclpy nor messages. Configuration is fixed in a frozen
:class:`CodecConfig`; :class:`Codec` validates it against the DBC once (raising
:class:`~kbcrane_base.limits.ConfigError` with a readable reason) and then only returns result
codes (:class:`Status`) from the per-frame calls, never raises.

Frames (default IDs, see the DBC for bit positions):

* ``VALVE_CMD`` (0x100, hw node -> I/O module): valve input u per actuator, -1..1 at 1e-4
  (paper eq 8: Q = Q_max * u, so u is the pressure-compensated flow fraction), ``CmdMode``
  (RUN / NEUTRAL / ESTOP), alive counter, checksum.
* ``SENSOR_POS`` (0x180, I/O module -> hw node, 1 kHz): slew angle [rad] at 1e-4 rad and main and
  knuckle cylinder *stroke* [m] at 10 um, a valid bit per sensor, ``OutputsNeutral``, counter,
  checksum. Actuator space (paper eq 14) is ``x = position_offset + position_sign * raw``.
* ``IO_STATUS`` (0x710, I/O module heartbeat, 10 Hz).
* ``EMU_FAULT`` (0x7F0, test only): fault-injection requests to the emulator.

Every frame carries ``AliveCounter`` (+1 mod 2**bits per frame) and ``Checksum``: CRC-8 SAE
J1850 over the CAN ID (2 bytes, little-endian) followed by every other data byte, so a frame
received under the wrong ID also fails the check (AUTOSAR E2E profile 1 "data ID" idea).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import can
import cantools

from kbcrane_base.param_values import ConfigError
from kbcrane_base.share import BRINGUP_PACKAGE, default_dbc_file, package_share


def resolve_dbc_path(dbc: str) -> str:
    """The DBC file a ``dbc_path`` parameter names: '' is the one installed with kbcrane
    (``share/kbcrane_bringup/config/kbcrane_io.dbc``); a relative path is taken from the working
    directory, else from ``share/kbcrane_bringup/`` (so ``config/kbcrane_io.dbc`` names the
    installed one, as the crane file's comment says)."""
    if not dbc:
        return str(default_dbc_file())
    path = Path(dbc)
    if path.is_absolute() or path.exists():
        return str(path.absolute())
    installed = package_share(BRINGUP_PACKAGE) / path
    return str(installed if installed.exists() else path.absolute())

COUNTER_SIGNAL = "AliveCounter"
CHECKSUM_SIGNAL = "Checksum"


class Status(enum.IntEnum):
    """Result code of a decode: OK, or why the frame was rejected."""

    OK = 0
    UNKNOWN_ID = 1  #: not a frame of this protocol (or not the expected one)
    BAD_LENGTH = 2  #: DLC differs from the DBC
    BAD_CHECKSUM = 3  #: CRC-8 mismatch
    WRONG_COUNTER = 4  #: alive counter repeated or jumped by more than max_counter_jump
    NOT_DATA = 5  #: remote, error or CAN FD frame


class CmdMode(enum.IntEnum):
    """``VALVE_CMD.CmdMode``: why the valves are driven as they are."""

    RUN = 0  #: values from the controller
    NEUTRAL = 1  #: explicit zero command from a watchdog or fault
    ESTOP = 2  #: explicit zero command, emergency stop latched


class FaultKind(enum.IntEnum):
    """``EMU_FAULT.FaultKind``: faults the emulator injects on request."""

    NONE = 0
    DROP_SENSOR = 1  #: no SENSOR_POS frames (heartbeat continues)
    BAD_COUNTER = 2  #: SENSOR_POS alive counter frozen (a hung I/O task)
    BAD_CHECKSUM = 3  #: SENSOR_POS checksum wrong
    SILENT = 4  #: no frames at all
    SENSOR_INVALID = 5  #: valid bits 0
    IGNORE_COMMANDS = 6  #: module ignores VALVE_CMD (its own watchdog goes neutral)


class IoState(enum.IntEnum):
    """``IO_STATUS.IoState``."""

    BOOT = 0
    OPERATIONAL = 1
    NEUTRAL = 2
    FAULT = 3


# IO_STATUS.IoFaults bits
IO_FAULT_CMD_TIMEOUT = 1 << 0
IO_FAULT_CMD_CHECKSUM = 1 << 1
IO_FAULT_CMD_COUNTER = 1 << 2
IO_FAULT_SENSOR = 1 << 3
IO_FAULT_SUPPLY_LOW = 1 << 4


def _crc8_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_CRC8_TABLE = _crc8_table()


def crc8_j1850(data: bytes | bytearray, crc: int = 0xFF) -> int:
    """CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xor-out 0xFF); check value of b"123456789" is 0x4B."""
    for b in data:
        crc = _CRC8_TABLE[crc ^ b]
    return crc ^ 0xFF


def counter_ok(last: int | None, now: int, modulus: int, max_jump: int) -> bool:
    """True when alive counter ``now`` may follow ``last``: +1..+max_jump mod ``modulus``.

    A repeated value (jump 0) is always wrong: it is what a hung sender re-sending old data
    looks like. A jump above 1 means lost frames; up to ``max_jump - 1`` lost frames are
    tolerated because the staleness watchdogs already bound the age of the data.
    """
    if last is None:
        return True
    jump = (now - last) % modulus
    return 1 <= jump <= max_jump


@dataclass(frozen=True, slots=True)
class CommandSample:
    """A decoded VALVE_CMD: u in configured actuator order, -1..1."""

    u: tuple[float, ...]
    mode: CmdMode
    counter: int
    timestamp: float  #: receive time [s] as given by python-can


@dataclass(frozen=True, slots=True)
class SensorSample:
    """A decoded SENSOR_POS in actuator space [rad, m, m] (paper eq 14), configured order."""

    position: tuple[float, ...]
    valid: tuple[bool, ...]
    outputs_neutral: bool
    counter: int
    timestamp: float  #: receive time [s] as given by python-can

    @property
    def all_valid(self) -> bool:
        """Every sensor reports a valid reading."""
        return all(self.valid)


@dataclass(frozen=True, slots=True)
class IoStatusSample:
    """A decoded IO_STATUS heartbeat."""

    state: int  #: :class:`IoState` value (kept an int: a real module may send others)
    faults: int  #: IO_FAULT_* bits
    cmd_error_count: int
    supply_voltage: float  #: [V]
    cmd_timeout_ms: int  #: the module's own command watchdog [ms]
    counter: int
    timestamp: float


@dataclass(frozen=True, slots=True)
class FaultRequest:
    """A decoded EMU_FAULT: inject ``kind`` for ``duration`` seconds (0 = until cleared)."""

    kind: FaultKind
    duration: float
    counter: int


@dataclass(frozen=True)
class CodecConfig:
    """Everything the codec needs, fixed at start (parameters of ``kbcrane_hw_node``).

    ``position_offset`` / ``position_sign`` map the sensor-native value of each actuator to
    actuator space: ``x = position_offset + position_sign * raw`` (raw = slew angle [rad] or
    cylinder stroke [m] from fully retracted; offset = pin-to-pin length when retracted [m]).
    Frame IDs of -1 keep the DBC's.
    """

    actuator_names: tuple[str, ...] = ("slew", "main", "knuckle")
    dbc_path: str = field(default_factory=lambda: str(default_dbc_file()))
    command_frame: str = "VALVE_CMD"
    sensor_frame: str = "SENSOR_POS"
    status_frame: str = "IO_STATUS"
    fault_frame: str = "EMU_FAULT"
    command_signals: tuple[str, ...] = ("ValveSlew", "ValveMain", "ValveKnuckle")
    position_signals: tuple[str, ...] = ("SlewAngle", "MainStroke", "KnuckleStroke")
    valid_signals: tuple[str, ...] = ("SlewValid", "MainValid", "KnuckleValid")
    position_offset: tuple[float, ...] = (0.0, 1.30, 1.20)
    position_sign: tuple[float, ...] = (1.0, 1.0, 1.0)
    command_id: int = -1
    sensor_id: int = -1
    status_id: int = -1
    max_counter_jump: int = 3
    position_min: tuple[float, ...] | None = field(default=None)  #: checked to fit the DBC range
    position_max: tuple[float, ...] | None = field(default=None)

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "CodecConfig":
        """Build from a parameters mapping (``load_node_params("kbcrane_hw_node")``).

        Keys: actuator_names, dbc_path ('' = the shipped DBC), command_signals,
        position_signals, valid_signals, position_offset, position_sign, command_id,
        sensor_id, status_id, max_counter_jump, position_min, position_max.

        :raises ConfigError: naming the bad parameter.
        """
        d = cls()

        def strs(key: str, default: tuple[str, ...]) -> tuple[str, ...]:
            v = params.get(key, default)
            if isinstance(v, str) or not isinstance(v, Sequence) or not all(isinstance(s, str) for s in v):
                raise ConfigError(f"parameter '{key}' must be a list of strings, got {v!r}")
            return tuple(v)

        def floats(key: str, default: tuple[float, ...] | None) -> tuple[float, ...] | None:
            v = params.get(key, default)
            if v is None:
                return None
            try:
                out = tuple(float(x) for x in v)
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"parameter '{key}' must be a list of numbers, got {v!r}") from exc
            if not all(math.isfinite(x) for x in out):
                raise ConfigError(f"parameter '{key}' has a NaN or infinite value: {out}")
            return out

        def integer(key: str, default: int) -> int:
            v = params.get(key, default)
            if isinstance(v, bool) or not isinstance(v, int):
                raise ConfigError(f"parameter '{key}' must be an integer, got {v!r}")
            return v

        dbc = params.get("dbc_path", "") or d.dbc_path
        if not isinstance(dbc, str):
            raise ConfigError(f"parameter 'dbc_path' must be a string, got {dbc!r}")
        dbc = resolve_dbc_path(dbc)
        return cls(
            actuator_names=strs("actuator_names", d.actuator_names),
            dbc_path=dbc,
            command_signals=strs("command_signals", d.command_signals),
            position_signals=strs("position_signals", d.position_signals),
            valid_signals=strs("valid_signals", d.valid_signals),
            position_offset=floats("position_offset", d.position_offset) or (),
            position_sign=floats("position_sign", d.position_sign) or (),
            command_id=integer("command_id", -1),
            sensor_id=integer("sensor_id", -1),
            status_id=integer("status_id", -1),
            max_counter_jump=integer("max_counter_jump", d.max_counter_jump),
            position_min=floats("position_min", None),
            position_max=floats("position_max", None),
        )


class _Frame:
    """One DBC message, prepared for fast encode/decode with explicit rounding and saturation."""

    def __init__(self, db_msg: Any, frame_id: int) -> None:
        self.msg = db_msg
        self.frame_id = frame_id
        self.length: int = db_msg.length
        self.sig = {s.name: s for s in db_msg.signals}
        for name in (COUNTER_SIGNAL, CHECKSUM_SIGNAL):
            if name not in self.sig:
                raise ConfigError(f"DBC message {db_msg.name} has no {name} signal")
        cs = self.sig[CHECKSUM_SIGNAL]
        if cs.length != 8 or cs.start % 8 != 0 or cs.byte_order != "little_endian":
            raise ConfigError(f"DBC {db_msg.name}.{CHECKSUM_SIGNAL} must be one whole byte (8 bits at a byte boundary)")
        self.crc_byte = cs.start // 8
        self.counter_mod = 1 << self.sig[COUNTER_SIGNAL].length
        self.id_bytes = bytes((frame_id & 0xFF, (frame_id >> 8) & 0xFF))
        # Raw integer range of every signal, for saturation before encoding.
        self.raw_range: dict[str, tuple[int, int]] = {}
        for s in db_msg.signals:
            lo_t = -(1 << (s.length - 1)) if s.is_signed else 0
            hi_t = (1 << (s.length - 1)) - 1 if s.is_signed else (1 << s.length) - 1
            lo, hi = lo_t, hi_t
            if s.minimum is not None:
                lo = max(lo, math.ceil((s.minimum - s.offset) / s.scale - 1e-9))
            if s.maximum is not None:
                hi = min(hi, math.floor((s.maximum - s.offset) / s.scale + 1e-9))
            self.raw_range[s.name] = (lo, hi)

    def raw(self, name: str, value: float) -> int:
        """Physical -> raw integer: round to nearest, saturate to the DBC range; NaN -> raw of 0."""
        s = self.sig[name]
        lo, hi = self.raw_range[name]
        if math.isnan(value):
            value = 0.0
        elif math.isinf(value):
            return hi if value > 0 else lo
        q = (value - s.offset) / s.scale
        if not math.isfinite(q):  # a huge finite value overflows the division
            return hi if q > 0 else lo
        r = round(q)
        return lo if r < lo else hi if r > hi else r

    def pack(self, raw: dict[str, int], counter: int) -> bytearray:
        raw[COUNTER_SIGNAL] = counter % self.counter_mod
        raw[CHECKSUM_SIGNAL] = 0
        data = bytearray(self.msg.encode(raw, scaling=False, padding=False, strict=False))
        data[self.crc_byte] = self.checksum(data)
        return data

    def checksum(self, data: bytes | bytearray) -> int:
        body = bytes(data[: self.crc_byte]) + bytes(data[self.crc_byte + 1 :])
        return crc8_j1850(self.id_bytes + body)

    def message(self, data: bytearray) -> can.Message:
        return can.Message(
            arbitration_id=self.frame_id, is_extended_id=self.frame_id > 0x7FF, data=data, dlc=self.length
        )


class Codec:
    """Encode and decode kbcrane frames for one crane's configuration.

    Construction loads and checks the DBC (raises :class:`ConfigError`); every other method
    returns a value or a :class:`Status`, so it can run in the 1 kHz loop.
    """

    def __init__(self, config: CodecConfig) -> None:
        self.config = config
        n = len(config.actuator_names)
        if n == 0:
            raise ConfigError("actuator_names is empty")
        for key in ("command_signals", "position_signals", "valid_signals", "position_offset", "position_sign"):
            if len(getattr(config, key)) != n:
                raise ConfigError(f"{key} has {len(getattr(config, key))} values, expected {n} (one per actuator)")
        if any(s not in (1.0, -1.0) for s in config.position_sign):
            raise ConfigError(f"position_sign must be 1 or -1 per actuator, got {config.position_sign}")
        if config.max_counter_jump < 1:
            raise ConfigError(f"max_counter_jump must be >= 1, got {config.max_counter_jump}")
        try:
            db = cantools.database.load_file(config.dbc_path, strict=True)
        except (OSError, cantools.database.UnsupportedDatabaseFormatError, ValueError) as exc:
            raise ConfigError(f"cannot load DBC '{config.dbc_path}': {exc}") from exc
        if not isinstance(db, cantools.database.can.Database):
            raise ConfigError(f"'{config.dbc_path}' is not a CAN database (DBC)")
        self.db = db
        self.n = n
        self.cmd = self._frame(config.command_frame, config.command_id, "command_id")
        self.sensor = self._frame(config.sensor_frame, config.sensor_id, "sensor_id")
        self.status = self._frame(config.status_frame, config.status_id, "status_id")
        try:
            self.fault: _Frame | None = self._frame(config.fault_frame, -1, "fault_frame")
        except ConfigError:
            self.fault = None  # a site DBC without the test-only frame is fine
        for frame, names in (
            (self.cmd, config.command_signals),
            (self.sensor, config.position_signals),
            (self.sensor, config.valid_signals),
        ):
            for name in names:
                if name not in frame.sig:
                    raise ConfigError(f"DBC message {frame.msg.name} has no signal '{name}'")
        for name in ("CmdMode",):
            if name not in self.cmd.sig:
                raise ConfigError(f"DBC message {self.cmd.msg.name} has no signal '{name}'")
        for name in ("IoState", "IoFaults", "CmdErrorCount", "SupplyVoltage", "CmdTimeout"):
            if name not in self.status.sig:
                raise ConfigError(f"DBC message {self.status.msg.name} has no signal '{name}'")
        ids = [self.cmd.frame_id, self.sensor.frame_id, self.status.frame_id]
        if len(set(ids)) != 3:
            raise ConfigError(f"command, sensor and status frames need distinct IDs, got {[hex(i) for i in ids]}")
        for name in config.command_signals:
            lo, hi = self.cmd.raw_range[name]
            s = self.cmd.sig[name]
            if lo * s.scale + s.offset > -1 + 1e-9 or hi * s.scale + s.offset < 1 - 1e-9:
                raise ConfigError(f"DBC signal {name} must span u = -1..1")
        if config.position_min is not None and config.position_max is not None:
            self._check_position_range(config.position_min, config.position_max)
        self._by_id = {
            self.cmd.frame_id: self.cmd,
            self.sensor.frame_id: self.sensor,
            self.status.frame_id: self.status,
        }
        if self.fault is not None:
            self._by_id.setdefault(self.fault.frame_id, self.fault)
        self._zero_raw = {name: 0 for name in config.command_signals}

    def _frame(self, name: str, frame_id: int, key: str) -> _Frame:
        try:
            msg = self.db.get_message_by_name(name)
        except KeyError as exc:
            raise ConfigError(f"DBC '{self.config.dbc_path}' has no message '{name}' ({key})") from exc
        fid = msg.frame_id if frame_id < 0 else frame_id
        if not 0 <= fid <= 0x1FFFFFFF:
            raise ConfigError(f"parameter '{key}' = {frame_id} is not a CAN ID")
        return _Frame(msg, fid)

    def _check_position_range(self, pmin: Sequence[float], pmax: Sequence[float]) -> None:
        for i, name in enumerate(self.config.actuator_names):
            s = self.sensor.sig[self.config.position_signals[i]]
            lo, hi = self.sensor.raw_range[s.name]
            a = (pmin[i] - self.config.position_offset[i]) * self.config.position_sign[i]
            b = (pmax[i] - self.config.position_offset[i]) * self.config.position_sign[i]
            rlo, rhi = min(a, b), max(a, b)
            if rlo < lo * s.scale + s.offset - 1e-9 or rhi > hi * s.scale + s.offset + 1e-9:
                raise ConfigError(
                    f"{name}: position range {pmin[i]}..{pmax[i]} maps to {s.name} {rlo:.5g}..{rhi:.5g}, "
                    f"outside the DBC range {lo * s.scale + s.offset:.5g}..{hi * s.scale + s.offset:.5g} "
                    "(check position_offset / position_sign)"
                )

    # --- properties ---------------------------------------------------------------------------
    @property
    def command_id(self) -> int:
        """CAN ID of the valve command frame."""
        return self.cmd.frame_id

    @property
    def sensor_id(self) -> int:
        """CAN ID of the sensor frame."""
        return self.sensor.frame_id

    @property
    def status_id(self) -> int:
        """CAN ID of the I/O module heartbeat."""
        return self.status.frame_id

    @property
    def counter_modulus(self) -> int:
        """Alive counters count modulo this (16 for 4-bit counters)."""
        return self.cmd.counter_mod

    @property
    def u_resolution(self) -> tuple[float, ...]:
        """Valve input step per actuator (1e-4 in the shipped DBC)."""
        return tuple(float(self.cmd.sig[s].scale) for s in self.config.command_signals)

    @property
    def position_resolution(self) -> tuple[float, ...]:
        """Position step per actuator [rad, m, m] (1e-4 rad, 1e-5 m in the shipped DBC)."""
        return tuple(float(self.sensor.sig[s].scale) for s in self.config.position_signals)

    def frame_name(self, arbitration_id: int) -> str | None:
        """DBC message name for an ID of this protocol, else None."""
        f = self._by_id.get(arbitration_id)
        return None if f is None else str(f.msg.name)

    # --- valve command ------------------------------------------------------------------------
    def clip_command(self, u: Sequence[float]) -> tuple[tuple[float, ...], bool]:
        """Return (u saturated to -1..1 with NaN -> 0, whether anything was changed)."""
        out = []
        changed = False
        for v in u:
            f = float(v)
            c = 0.0 if math.isnan(f) else (-1.0 if f < -1.0 else 1.0 if f > 1.0 else f)
            changed |= c != f
            out.append(c)
        return tuple(out), changed

    def encode_command(self, u: Sequence[float], counter: int, mode: CmdMode = CmdMode.RUN) -> can.Message:
        """VALVE_CMD for valve inputs ``u`` (configured order, -1..1, saturated; NaN -> 0).

        With ``mode`` NEUTRAL or ESTOP every value is sent as exactly 0 whatever ``u`` is.
        ``u`` must have one value per actuator (checked by the caller; extra values are ignored,
        missing ones are sent as 0, so the result is always a well-formed frame).
        """
        f = self.cmd
        if mode != CmdMode.RUN:
            raw = dict(self._zero_raw)
        else:
            raw = {}
            for i, name in enumerate(self.config.command_signals):
                raw[name] = f.raw(name, float(u[i])) if i < len(u) else 0
        raw["CmdMode"] = int(mode)
        return f.message(f.pack(raw, counter))

    def neutral_command(self, counter: int, mode: CmdMode = CmdMode.NEUTRAL) -> can.Message:
        """The explicit neutral frame: every valve exactly 0 (never "no frame", never "output off")."""
        return self.encode_command((), counter, mode if mode != CmdMode.RUN else CmdMode.NEUTRAL)

    def decode_command(self, msg: can.Message, last_counter: int | None = None) -> CommandSample | Status:
        """Decode a VALVE_CMD (for the emulator and the probe)."""
        st = self._check(msg, self.cmd)
        if st is not Status.OK:
            return st
        d = self.cmd.msg.decode(msg.data, decode_choices=False)
        counter = int(d[COUNTER_SIGNAL])
        if not counter_ok(last_counter, counter, self.cmd.counter_mod, self.config.max_counter_jump):
            return Status.WRONG_COUNTER
        try:
            mode = CmdMode(int(d["CmdMode"]))
        except ValueError:
            mode = CmdMode.NEUTRAL  # unknown mode: treat as neutral, the safe reading
        u = tuple(float(d[s]) for s in self.config.command_signals)
        if mode != CmdMode.RUN:
            u = (0.0,) * self.n
        return CommandSample(u=u, mode=mode, counter=counter, timestamp=float(msg.timestamp))

    # --- sensors ------------------------------------------------------------------------------
    def encode_sensor(
        self,
        position: Sequence[float],
        counter: int,
        valid: Sequence[bool] | None = None,
        outputs_neutral: bool = False,
    ) -> can.Message:
        """SENSOR_POS from actuator-space positions (for the emulator); saturates to the DBC range."""
        f = self.sensor
        cfg = self.config
        raw: dict[str, int] = {}
        for i, name in enumerate(cfg.position_signals):
            native = (float(position[i]) - cfg.position_offset[i]) * cfg.position_sign[i]
            raw[name] = f.raw(name, native)
        for i, name in enumerate(cfg.valid_signals):
            raw[name] = 1 if (valid is None or valid[i]) else 0
        if "OutputsNeutral" in f.sig:
            raw["OutputsNeutral"] = 1 if outputs_neutral else 0
        return f.message(f.pack(raw, counter))

    def decode_sensor(self, msg: can.Message, last_counter: int | None = None) -> SensorSample | Status:
        """Decode a SENSOR_POS into actuator space; ``last_counter`` enables the alive check."""
        st = self._check(msg, self.sensor)
        if st is not Status.OK:
            return st
        d = self.sensor.msg.decode(msg.data, decode_choices=False)
        counter = int(d[COUNTER_SIGNAL])
        cfg = self.config
        if not counter_ok(last_counter, counter, self.sensor.counter_mod, cfg.max_counter_jump):
            return Status.WRONG_COUNTER
        pos = tuple(
            cfg.position_offset[i] + cfg.position_sign[i] * float(d[s]) for i, s in enumerate(cfg.position_signals)
        )
        valid = tuple(bool(d[s]) for s in cfg.valid_signals)
        return SensorSample(
            position=pos,
            valid=valid,
            outputs_neutral=bool(d.get("OutputsNeutral", 0)),
            counter=counter,
            timestamp=float(msg.timestamp),
        )

    # --- heartbeat ----------------------------------------------------------------------------
    def encode_status(
        self,
        state: int,
        faults: int,
        cmd_error_count: int,
        counter: int,
        supply_voltage: float = 24.0,
        cmd_timeout_ms: int = 100,
    ) -> can.Message:
        """IO_STATUS heartbeat (for the emulator)."""
        f = self.status
        raw = {
            "IoState": f.raw("IoState", state),
            "IoFaults": f.raw("IoFaults", faults),
            "CmdErrorCount": cmd_error_count % 256,
            "SupplyVoltage": f.raw("SupplyVoltage", supply_voltage),
            "CmdTimeout": f.raw("CmdTimeout", cmd_timeout_ms),
        }
        return f.message(f.pack(raw, counter))

    def decode_status(self, msg: can.Message, last_counter: int | None = None) -> IoStatusSample | Status:
        """Decode an IO_STATUS heartbeat."""
        st = self._check(msg, self.status)
        if st is not Status.OK:
            return st
        d = self.status.msg.decode(msg.data, decode_choices=False)
        counter = int(d[COUNTER_SIGNAL])
        if not counter_ok(last_counter, counter, self.status.counter_mod, self.config.max_counter_jump):
            return Status.WRONG_COUNTER
        return IoStatusSample(
            state=int(d["IoState"]),
            faults=int(d["IoFaults"]),
            cmd_error_count=int(d["CmdErrorCount"]),
            supply_voltage=float(d["SupplyVoltage"]),
            cmd_timeout_ms=int(d["CmdTimeout"]),
            counter=counter,
            timestamp=float(msg.timestamp),
        )

    # --- fault injection (test only) ----------------------------------------------------------
    def encode_fault(self, kind: FaultKind, duration: float, counter: int = 0) -> can.Message:
        """EMU_FAULT request: inject ``kind`` for ``duration`` [s] (0 = until a NONE request).

        :raises ConfigError: when the DBC has no fault frame (tooling only, not the loop).
        """
        if self.fault is None:
            raise ConfigError(f"DBC has no {self.config.fault_frame} message")
        f = self.fault
        raw = {"FaultKind": int(kind), "FaultDuration": f.raw("FaultDuration", duration * 1000.0)}
        return f.message(f.pack(raw, counter))

    def decode_fault(self, msg: can.Message) -> FaultRequest | Status:
        """Decode an EMU_FAULT request (unknown kinds are UNKNOWN_ID)."""
        if self.fault is None:
            return Status.UNKNOWN_ID
        st = self._check(msg, self.fault)
        if st is not Status.OK:
            return st
        d = self.fault.msg.decode(msg.data, decode_choices=False)
        try:
            kind = FaultKind(int(d["FaultKind"]))
        except ValueError:
            return Status.UNKNOWN_ID
        return FaultRequest(kind=kind, duration=float(d["FaultDuration"]) / 1000.0, counter=int(d[COUNTER_SIGNAL]))

    # --- generic ------------------------------------------------------------------------------
    def decode(self, msg: can.Message) -> CommandSample | SensorSample | IoStatusSample | FaultRequest | Status:
        """Decode any frame of this protocol by ID (no counter check; for the probe)."""
        fid = msg.arbitration_id
        if fid == self.cmd.frame_id:
            return self.decode_command(msg)
        if fid == self.sensor.frame_id:
            return self.decode_sensor(msg)
        if fid == self.status.frame_id:
            return self.decode_status(msg)
        if self.fault is not None and fid == self.fault.frame_id:
            return self.decode_fault(msg)
        return Status.UNKNOWN_ID

    def checksum_ok(self, msg: can.Message) -> bool:
        """Whether a frame of this protocol carries a correct checksum."""
        f = self._by_id.get(msg.arbitration_id)
        return f is not None and len(msg.data) == f.length and msg.data[f.crc_byte] == f.checksum(msg.data)

    def _check(self, msg: can.Message, f: _Frame) -> Status:
        if msg.is_error_frame or msg.is_remote_frame or msg.is_fd:
            return Status.NOT_DATA
        if msg.arbitration_id != f.frame_id:
            return Status.UNKNOWN_ID
        data = msg.data
        if len(data) != f.length:
            return Status.BAD_LENGTH
        if data[f.crc_byte] != f.checksum(data):
            return Status.BAD_CHECKSUM
        return Status.OK

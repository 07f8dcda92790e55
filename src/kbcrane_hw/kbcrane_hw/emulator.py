"""``kbcrane_can_emulator``: plays the crane's I/O module on the CAN side, driving a plant model.

It decodes VALVE_CMD frames (checksum and alive counter checked, like a real module), applies
the valve inputs to the plant (the kbcrane_sim model, or a first-order "ideal" plant for
bring-up and tests), sends SENSOR_POS every ``sample_period`` (1 kHz) and IO_STATUS every
``status_period``, and has its own command watchdog: no valid VALVE_CMD for ``cmd_timeout``
(100 ms, above the hw node's 50 ms) and every valve is held at 0.

Fault injection, on request:

* ``EMU_FAULT`` frames on the bus (DBC ID 0x7F0; FaultKind, FaultDuration [ms], 0 = until a
  NONE request): any process on the bus can send them, e.g. a test through
  :meth:`kbcrane_hw.codec.Codec.encode_fault`, or ``kbcrane_can_emulator --send-fault KIND:SECONDS``.
* ``--fault KIND:START:DURATION`` on the command line (seconds after start; DURATION 0 = for good),
  repeatable.

Kinds: drop_sensor, bad_counter (frozen), bad_checksum, silent, sensor_invalid, ignore_commands.

The core (:class:`IoEmulator`) imports no rclpy; it runs on :class:`kbcrane_base.realtime.PeriodicLoop`.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any, Mapping, Protocol, Sequence

import can
import numpy as np
import yaml

from kbcrane_base.limits import ActuatorLimits
from kbcrane_base.param_values import ConfigError
from kbcrane_base.params_file import ParamsFileError, load_node_params
from kbcrane_hw.bus import BusParams
from kbcrane_hw.codec import (
    IO_FAULT_CMD_CHECKSUM,
    IO_FAULT_CMD_COUNTER,
    IO_FAULT_CMD_TIMEOUT,
    IO_FAULT_SENSOR,
    CmdMode,
    Codec,
    CodecConfig,
    FaultKind,
    IoState,
    Status,
    counter_ok,
)


class Plant(Protocol):
    """What the emulator needs from a crane model (positions in actuator space, eq 14)."""

    def reset(self) -> None: ...

    def step(self, u: np.ndarray) -> None: ...

    def position(self) -> np.ndarray: ...


class IdealPlant:
    """Pressure-compensated valves as in eq 8 (v = v_max * u per direction) behind a first-order
    spool lag, cylinders stopping at their end stops. For bring-up and protocol tests; the
    hydraulic model is kbcrane_sim.

    :param dt: integration step [s].
    """

    def __init__(
        self,
        limits: ActuatorLimits,
        dt: float = 0.001,
        tau: float = 0.02,
        x0: Sequence[float] | None = None,
        stop_margin: float = 0.02,
    ) -> None:
        self.dt = dt
        self.tau = tau
        self.v_out = np.asarray(limits.v_max_out)
        self.v_in = np.asarray(limits.v_max_in)
        self.lo = np.asarray(limits.position_min) - stop_margin
        self.hi = np.asarray(limits.position_max) + stop_margin
        mid = (np.asarray(limits.position_min) + np.asarray(limits.position_max)) / 2
        self.x0 = np.asarray(x0, dtype=float) if x0 is not None else mid
        self.x = self.x0.copy()
        self.spool = np.zeros_like(self.x)

    def reset(self) -> None:
        self.x = self.x0.copy()
        self.spool[:] = 0.0

    def step(self, u: np.ndarray) -> None:
        self.spool += (np.clip(u, -1, 1) - self.spool) * (self.dt / (self.tau + self.dt))
        v = np.where(self.spool >= 0, self.v_out, self.v_in) * self.spool
        self.x = np.clip(self.x + v * self.dt, self.lo, self.hi)

    def position(self) -> np.ndarray:
        return self.x


class SimPlant:
    """The kbcrane_sim hydraulic-mechanical model behind the :class:`Plant` interface."""

    def __init__(self, params_path: str | None = None, overrides: Sequence[str] = ()) -> None:
        from kbcrane_sim.plant import CraneSim, SimParams  # the sim package is optional here

        sp = SimParams.from_params(sim_section(params_path, overrides))
        self.sim = CraneSim(sp, k=1)
        self.dt = float(getattr(sp, "dt", 0.001))

    def reset(self) -> None:
        self.sim.reset()

    def step(self, u: np.ndarray) -> None:
        self.sim.step(u)

    def position(self) -> np.ndarray:
        return np.asarray(self.sim.measure().position, dtype=float).reshape(-1)


def sim_section(params_path: str | None = None, overrides: Sequence[str] = ()) -> dict[str, Any]:
    """The ``kbcrane_sim_node`` parameters the emulator's plant uses: the crane file's (``/**``
    merged with the node's section), then each override file's own ``kbcrane_sim_node``
    sections over it, in order, as rcl applies a second ``--params-file`` to a node (the run
    scripts' ``--override``; e.g. a hidden-parameter crane of kbcrane_commissioning.testing).
    """
    params = load_node_params("kbcrane_sim_node", params_path)
    for path in overrides:
        params.update(load_node_params("kbcrane_sim_node", path, include_shared=False))
    return params


@dataclass(frozen=True)
class EmulatorConfig:
    """Timing of the emulated I/O module [s]."""

    sample_period: float = 0.001  #: SENSOR_POS period (and plant step)
    cmd_timeout: float = 0.1  #: own command watchdog; must exceed kbcrane_hw's command_timeout
    status_period: float = 0.1  #: IO_STATUS period
    supply_voltage: float = 24.0  #: reported [V]
    max_catch_up: int = 50  #: plant steps per tick at most after a stall

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> EmulatorConfig:
        """From the ``kbcrane_can_emulator`` section. :raises ConfigError:"""
        kw: dict[str, Any] = {}
        for name in cls.__dataclass_fields__:
            if name in params:
                v = params[name]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                    raise ConfigError(f"parameter '{name}' must be a positive number, got {v!r}")
                kw[name] = int(v) if name == "max_catch_up" else float(v)
        return cls(**kw)


@dataclass
class EmulatorStats:
    """Counts since start."""

    cmd_frames: int = 0
    cmd_applied: int = 0
    cmd_rejected: int = 0
    cmd_neutral_frames: int = 0
    watchdog_trips: int = 0
    sensor_frames: int = 0
    status_frames: int = 0
    fault_requests: int = 0
    plant_steps: int = 0
    ticks: int = 0


class IoEmulator:
    """The emulated I/O module. Call :meth:`tick` every ``sample_period`` from one thread.

    :param codec: protocol.
    :param bus: an open python-can bus (owned by the caller).
    :param plant: crane model.
    """

    def __init__(self, codec: Codec, config: EmulatorConfig, bus: can.BusABC, plant: Plant) -> None:
        self.codec = codec
        self.cfg = config
        self.bus = bus
        self.plant = plant
        self.stats = EmulatorStats()
        self.u = np.zeros(codec.n)  #: valve inputs applied now
        self.outputs_neutral = True
        self.watchdog_tripped = False
        self._cmd_last_counter: int | None = None
        self._cmd_time: float | None = None
        self._sample = 0  #: samples taken (the alive counter is this mod 16)
        self._status_counter = 0
        self._next_status = 0.0
        self._t_plant: float | None = None
        self._faults: dict[FaultKind, float] = {}  #: kind -> end time (inf = for good)
        self._frozen_counter = 0
        self._err_bits = 0
        self._cmd_errors = 0
        self._lock = threading.Lock()
        self.send_errors = 0
        plant.reset()

    # --- faults -------------------------------------------------------------------------------
    def inject(self, kind: FaultKind, duration: float, now: float | None = None) -> None:
        """Start fault ``kind`` for ``duration`` s (0 = until cleared); NONE clears every fault."""
        t = time.monotonic() if now is None else now
        with self._lock:
            self.stats.fault_requests += 1
            if kind is FaultKind.NONE:
                self._faults.clear()
                return
            self._faults[kind] = math.inf if duration <= 0 else t + duration
            if kind is FaultKind.BAD_COUNTER:
                self._frozen_counter = self._sample % self.codec.counter_modulus

    def active_faults(self, now: float) -> set[FaultKind]:
        """Faults in force at ``now`` (expired ones are dropped)."""
        with self._lock:
            for k in [k for k, end in self._faults.items() if now >= end]:
                del self._faults[k]
            return set(self._faults)

    # --- the tick -----------------------------------------------------------------------------
    def tick(self, now: float | None = None) -> None:
        """Receive commands, run the watchdog, step the plant, send frames."""
        t = time.monotonic() if now is None else now
        self.stats.ticks += 1
        faults = self.active_faults(t)
        self._receive(t, ignore_commands=FaultKind.IGNORE_COMMANDS in faults)
        if self._cmd_time is None or t - self._cmd_time > self.cfg.cmd_timeout:
            if not self.watchdog_tripped and self._cmd_time is not None:
                self.stats.watchdog_trips += 1
            self.watchdog_tripped = self._cmd_time is not None
            self.u[:] = 0.0
            self.outputs_neutral = True
        else:
            self.watchdog_tripped = False
        # Plant time follows the clock; after a stall the missed samples are lost frames
        # (the alive counter jumps), exactly as a receiver would see them from a real module.
        if self._t_plant is None:
            self._t_plant = t - self.cfg.sample_period
        steps = int((t - self._t_plant) / self.cfg.sample_period + 1e-6)
        steps = max(0, min(steps, self.cfg.max_catch_up))
        for _ in range(steps):
            self.plant.step(self.u)
            self.stats.plant_steps += 1
        if steps:
            self._t_plant += steps * self.cfg.sample_period
            if t - self._t_plant > self.cfg.max_catch_up * self.cfg.sample_period:
                self._t_plant = t  # a long stall: do not try to catch up forever
            self._sample += steps
            self._send_sensor(faults)
        if t >= self._next_status:
            self._next_status = t + self.cfg.status_period
            if FaultKind.SILENT not in faults:
                self._send_status(faults)

    def _receive(self, t: float, ignore_commands: bool) -> None:
        codec = self.codec
        for _ in range(64):
            try:
                msg = self.bus.recv(timeout=0.0)
            except (can.CanError, OSError):
                return
            if msg is None:
                return
            fid = msg.arbitration_id
            if fid == codec.command_id:
                self.stats.cmd_frames += 1
                if ignore_commands:
                    continue
                res = codec.decode_command(msg)
                if isinstance(res, Status):
                    self.stats.cmd_rejected += 1
                    self._cmd_errors += 1
                    self._err_bits |= IO_FAULT_CMD_CHECKSUM
                    continue
                last = self._cmd_last_counter
                self._cmd_last_counter = res.counter
                if not counter_ok(last, res.counter, codec.counter_modulus, codec.config.max_counter_jump):
                    self.stats.cmd_rejected += 1
                    self._cmd_errors += 1
                    self._err_bits |= IO_FAULT_CMD_COUNTER
                    continue
                self._cmd_time = t
                self.stats.cmd_applied += 1
                self.u[:] = res.u
                self.outputs_neutral = res.mode != CmdMode.RUN
                if self.outputs_neutral:
                    self.stats.cmd_neutral_frames += 1
            elif codec.fault is not None and fid == codec.fault.frame_id:
                req = codec.decode_fault(msg)
                if not isinstance(req, Status):
                    self.inject(req.kind, req.duration, t)

    def _send(self, msg: can.Message) -> None:
        try:
            self.bus.send(msg, timeout=0.0)
        except (can.CanError, OSError):
            self.send_errors += 1

    def _send_sensor(self, faults: set[FaultKind]) -> None:
        if FaultKind.SILENT in faults or FaultKind.DROP_SENSOR in faults:
            return
        mod = self.codec.counter_modulus
        counter = self._frozen_counter if FaultKind.BAD_COUNTER in faults else self._sample % mod
        valid = None if FaultKind.SENSOR_INVALID not in faults else (False,) * self.codec.n
        msg = self.codec.encode_sensor(
            self.plant.position().tolist(), counter, valid=valid, outputs_neutral=self.outputs_neutral
        )
        if FaultKind.BAD_CHECKSUM in faults:
            msg.data[self.codec.sensor.crc_byte] ^= 0x5A
        self._send(msg)
        self.stats.sensor_frames += 1

    def _send_status(self, faults: set[FaultKind]) -> None:
        bits = self._err_bits
        self._err_bits = 0
        if self.watchdog_tripped:
            bits |= IO_FAULT_CMD_TIMEOUT
        if FaultKind.SENSOR_INVALID in faults:
            bits |= IO_FAULT_SENSOR
        state = IoState.NEUTRAL if self.outputs_neutral else IoState.OPERATIONAL
        self._send(
            self.codec.encode_status(
                int(state),
                bits,
                self._cmd_errors,
                self._status_counter,
                supply_voltage=self.cfg.supply_voltage,
                cmd_timeout_ms=int(round(self.cfg.cmd_timeout * 1000)),
            )
        )
        self._status_counter += 1
        self.stats.status_frames += 1


# --- command line -----------------------------------------------------------------------------
def parse_fault(text: str) -> tuple[FaultKind, float, float]:
    """``KIND:START:DURATION`` (or ``KIND:DURATION`` for --send-fault, START = 0)."""
    parts = text.split(":")
    try:
        kind = FaultKind[parts[0].upper()]
        nums = [float(p) for p in parts[1:]]
    except (KeyError, ValueError) as exc:
        raise argparse.ArgumentTypeError(
            f"bad fault '{text}': KIND:START:DURATION, KIND one of {[k.name.lower() for k in FaultKind]}"
        ) from exc
    if len(nums) == 1:
        return kind, 0.0, nums[0]
    if len(nums) == 2:
        return kind, nums[0], nums[1]
    raise argparse.ArgumentTypeError(f"bad fault '{text}': KIND:START:DURATION")


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], str | None, dict[str, Any]]:
    """Accept the nodes' ``--ros-args --params-file F -p k:=v`` too, so every process of the graph
    starts the same way. :returns: (other args, params file or None, -p overrides)."""
    argv = list(argv)
    if "--ros-args" not in argv:
        return argv, None, {}
    i = argv.index("--ros-args")
    rest, ros = argv[:i], argv[i + 1 :]
    params_file = None
    overrides: dict[str, Any] = {}
    j = 0
    while j < len(ros):
        a = ros[j]
        if a == "--params-file" and j + 1 < len(ros):
            params_file = ros[j + 1]
            j += 2
        elif a in ("-p", "--param") and j + 1 < len(ros) and ":=" in ros[j + 1]:
            k, v = ros[j + 1].split(":=", 1)
            overrides[k] = yaml.safe_load(v)
            j += 2
        elif a in ("-r", "--remap", "--log-level") and j + 1 < len(ros):
            j += 2
        elif a == "--":
            rest += ros[j + 1 :]
            break
        else:
            j += 1
    return rest, params_file, overrides


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="kbcrane_can_emulator",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--interface", default=None, help="python-can interface (default from params: udp_multicast)")
    p.add_argument("--channel", default=None, help="channel (udp_multicast: IPv4 multicast group)")
    p.add_argument("--bitrate", type=int, default=None)
    p.add_argument(
        "--params", "--params-file", dest="params", default=None, help="parameters file (default: the installed kbcrane_bringup config/hmf2020k4.yaml)"
    )
    p.add_argument(
        "--override",
        action="append",
        default=[],
        metavar="FILE",
        help="parameters file read after --params for the sim plant's kbcrane_sim_node section "
        "(its own sections only, as the nodes' second --params-file); repeatable",
    )
    p.add_argument(
        "--plant",
        choices=("sim", "ideal"),
        default=None,
        help="crane model: kbcrane_sim (default) or the ideal eq-8 plant",
    )
    p.add_argument(
        "--fault",
        type=parse_fault,
        action="append",
        default=[],
        metavar="KIND:START:DURATION",
        help="scheduled fault (seconds); repeatable",
    )
    p.add_argument(
        "--duration", type=float, default=0.0, help="exit after this many seconds (0 = run until SIGINT/SIGTERM)"
    )
    p.add_argument(
        "--send-fault",
        type=parse_fault,
        default=None,
        metavar="KIND:DURATION",
        help="do not emulate: send one EMU_FAULT request to a running emulator and exit",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``kbcrane_can_emulator``."""
    from kbcrane_base.realtime import PeriodicLoop, freeze_long_lived

    rest, ros_params_file, overrides = split_ros_args(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(rest)
    try:
        params = load_node_params("kbcrane_can_emulator", args.params or ros_params_file)
        params.update(overrides)
        hw_params = load_node_params("kbcrane_hw_node", args.params or ros_params_file)
        codec = Codec(
            CodecConfig.from_params(
                {**hw_params, **{k: v for k, v in params.items() if k in CodecConfig.__dataclass_fields__}}
            )
        )
        cfg = EmulatorConfig.from_params(params)
        bus_params = BusParams(
            interface=args.interface or str(params.get("interface", "udp_multicast")),
            channel=args.channel or str(params.get("channel", "239.74.163.2")),
            bitrate=args.bitrate or int(params.get("bitrate", 500_000)),
            port=int(params.get("udp_port", 43113)),
        )
        plant_kind = args.plant or str(params.get("plant", "sim"))
        if args.send_fault is None:
            if plant_kind == "sim":
                try:
                    plant: Plant = SimPlant(args.params or ros_params_file, args.override)
                except ImportError as exc:
                    raise ConfigError(f"plant 'sim' needs kbcrane_sim.plant ({exc}); use --plant ideal") from exc
            else:
                x0 = params.get("initial_position")
                plant = IdealPlant(ActuatorLimits.from_params(params), dt=cfg.sample_period, x0=x0 or None)
    except (ConfigError, ParamsFileError) as exc:
        print(f"[FATAL] kbcrane_can_emulator: configuration error: {exc}", file=sys.stderr, flush=True)
        return 2
    try:
        bus = bus_params.open()
    except (can.CanError, OSError, ValueError) as exc:
        print(
            f"[FATAL] kbcrane_can_emulator: cannot open {bus_params.interface}/{bus_params.channel}: {exc}",
            file=sys.stderr,
            flush=True,
        )
        return 1
    if args.send_fault is not None:
        kind, _, dur = args.send_fault
        bus.send(codec.encode_fault(kind, dur))
        bus.shutdown()
        print(f"sent EMU_FAULT {kind.name} for {dur} s")
        return 0
    emu = IoEmulator(codec, cfg, bus, plant)
    stop = threading.Event()
    t0 = time.monotonic()
    schedule = sorted(args.fault, key=lambda f: f[1])

    def tick(_now_ns: int) -> None:
        now = time.monotonic()
        while schedule and now - t0 >= schedule[0][1]:
            kind, _, dur = schedule.pop(0)
            emu.inject(kind, dur, now)
            print(f"[emulator] t={now - t0:.3f} s: fault {kind.name} for {dur or 'ever'} s", flush=True)
        emu.tick(now)

    def on_error(exc: BaseException) -> None:
        print(f"[emulator] tick error: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    loop = PeriodicLoop(cfg.sample_period, tick, name="emulator", on_error=on_error)
    print(
        f"[emulator] {bus_params.interface}/{bus_params.channel}, plant {plant_kind}, "
        f"sensor frames every {cfg.sample_period * 1e3:g} ms, own command watchdog {cfg.cmd_timeout * 1e3:g} ms",
        flush=True,
    )
    # A pause of this process longer than max_counter_jump sensor periods is lost frames to the
    # hw node (sensor_corrupt: valves neutral), as from a real module; the sim plant's objects
    # would make a full collection walk such a pause.
    freeze_long_lived()
    loop.start()
    last_report = t0
    try:
        while not stop.is_set():
            stop.wait(0.2)
            now = time.monotonic()
            if args.duration and now - t0 >= args.duration:
                break
            if now - last_report >= 5.0:
                last_report = now
                s = emu.stats
                print(
                    f"[emulator] t={now - t0:.0f} s sensor={s.sensor_frames} cmd={s.cmd_frames} applied={s.cmd_applied} "
                    f"rejected={s.cmd_rejected} watchdog_trips={s.watchdog_trips} "
                    f"u={np.round(emu.u, 4).tolist()} x={np.round(plant.position(), 5).tolist()}",
                    flush=True,
                )
    finally:
        loop.stop()
        bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``kbcrane_can_probe``: a read-only CAN probe for bring-up. Decodes live frames with the DBC,
prints them (throttled per ID) and a rate table; it never transmits (the bus is wrapped so
that any send raises, and no code path calls one).

    kbcrane_can_probe --interface socketcan --channel can0 [--duration 10] [--print-rate 2]

Per ID it shows frames/s, checksum and alive-counter errors, and the bus load those frames
put on the configured bitrate (worst-case stuffing, :mod:`kbcrane_hw.busload`).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import can

from kbcrane_base.param_values import ConfigError
from kbcrane_base.params_file import ParamsFileError, load_node_params
from kbcrane_hw.bus import BusParams
from kbcrane_hw.busload import frame_bits
from kbcrane_hw.codec import (
    Codec,
    CodecConfig,
    CommandSample,
    FaultRequest,
    IoStatusSample,
    SensorSample,
    Status,
    counter_ok,
)


class ReadOnlyBus(can.BusABC):
    """Forwards receive; refuses to send (the probe must never put a frame on a crane's bus)."""

    def __init__(self, inner: can.BusABC) -> None:
        self._inner = inner
        super().__init__(channel="read-only")
        self.channel_info = f"read-only({inner.channel_info})"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        raise can.CanOperationError("kbcrane_can_probe is read-only: refusing to send")

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self._inner.recv(timeout), False

    def shutdown(self) -> None:
        super().shutdown()
        self._inner.shutdown()


@dataclass
class IdStats:
    """Counts of one arbitration ID."""

    name: str
    dlc: int = 0
    extended: bool = False
    count: int = 0
    window_count: int = 0
    bad_checksum: int = 0
    bad_counter: int = 0
    last_counter: int | None = None
    last_print: float = 0.0
    rate: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


def format_frame(codec: Codec, decoded: Any) -> str:
    """One line for a decoded frame."""
    names = codec.config.actuator_names
    if isinstance(decoded, SensorSample):
        pos = " ".join(f"{n}={x:.5f}" for n, x in zip(names, decoded.position, strict=False))
        valid = "".join("1" if v else "0" for v in decoded.valid)
        return f"{pos} valid={valid} outputs_neutral={int(decoded.outputs_neutral)} cnt={decoded.counter}"
    if isinstance(decoded, CommandSample):
        u = " ".join(f"{n}={v:+.4f}" for n, v in zip(names, decoded.u, strict=False))
        return f"{u} mode={decoded.mode.name} cnt={decoded.counter}"
    if isinstance(decoded, IoStatusSample):
        return (
            f"state={decoded.state} faults=0x{decoded.faults:02X} cmd_errors={decoded.cmd_error_count} "
            f"supply={decoded.supply_voltage:.1f} V cmd_timeout={decoded.cmd_timeout_ms} ms cnt={decoded.counter}"
        )
    if isinstance(decoded, FaultRequest):
        return f"fault={decoded.kind.name} duration={decoded.duration:.3f} s"
    return str(decoded)


class Probe:
    """Decodes and counts frames; :meth:`feed` per frame, :meth:`table` for the rate table."""

    def __init__(self, codec: Codec, bitrate: float, print_rate: float, out: Any = sys.stdout) -> None:
        self.codec = codec
        self.bitrate = bitrate
        self.print_period = 1.0 / print_rate if print_rate > 0 else float("inf")
        self.out = out
        self.ids: dict[int, IdStats] = {}
        self.error_frames = 0
        self._window_start = time.monotonic()

    def feed(self, msg: can.Message, now: float) -> None:
        if msg.is_error_frame:
            self.error_frames += 1
            print(f"{now:10.3f} ERROR FRAME class=0x{msg.arbitration_id:X} data={msg.data.hex()}", file=self.out)
            return
        fid = msg.arbitration_id
        s = self.ids.get(fid)
        if s is None:
            s = self.ids[fid] = IdStats(
                name=self.codec.frame_name(fid) or "?", dlc=msg.dlc, extended=msg.is_extended_id
            )
        s.count += 1
        s.window_count += 1
        s.dlc = msg.dlc
        decoded = self.codec.decode(msg)
        if decoded is Status.BAD_CHECKSUM:
            s.bad_checksum += 1
        counter = getattr(decoded, "counter", None)
        if counter is not None and not isinstance(decoded, FaultRequest):
            if not counter_ok(s.last_counter, counter, self.codec.counter_modulus, self.codec.config.max_counter_jump):
                s.bad_counter += 1
            s.last_counter = counter
        if now - s.last_print >= self.print_period or isinstance(decoded, Status) and decoded is not Status.UNKNOWN_ID:
            s.last_print = now
            text = (
                format_frame(self.codec, decoded)
                if not isinstance(decoded, Status)
                else f"{decoded.name} data={msg.data.hex()}"
            )
            print(f"{now:10.3f} 0x{fid:03X} {s.name:<10} {text}", file=self.out)

    def table(self, now: float) -> str:
        dt = max(now - self._window_start, 1e-9)
        self._window_start = now
        lines = [
            f"{'id':>6} {'name':<10} {'dlc':>3} {'frames/s':>9} {'total':>8} {'crc_err':>7} {'cnt_err':>7} {'load%':>6}"
        ]
        total_load = 0.0
        for fid, s in sorted(self.ids.items()):
            s.rate = s.window_count / dt
            s.window_count = 0
            load = frame_bits(s.dlc, s.extended) * s.rate / self.bitrate
            total_load += load
            lines.append(
                f"0x{fid:04X} {s.name:<10} {s.dlc:>3} {s.rate:>9.1f} {s.count:>8} {s.bad_checksum:>7} {s.bad_counter:>7} {100 * load:>6.2f}"
            )
        lines.append(
            f"bus load (worst-case stuffing) {100 * total_load:.1f} % of {self.bitrate / 1000:g} kbit/s; error frames {self.error_frames}"
        )
        return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``kbcrane_can_probe``."""
    p = argparse.ArgumentParser(
        prog="kbcrane_can_probe", description="Read-only CAN probe: decode kbcrane frames with the DBC, with rates."
    )
    p.add_argument("--interface", default="socketcan")
    p.add_argument("--channel", default="can0")
    p.add_argument("--bitrate", type=int, default=500_000, help="for the bus-load figure (and interfaces that set it)")
    p.add_argument("--udp-port", type=int, default=43113)
    p.add_argument("--params", default=None, help="parameters file (DBC, IDs, offsets from kbcrane_hw_node)")
    p.add_argument("--duration", type=float, default=0.0, help="seconds; 0 = until Ctrl-C")
    p.add_argument("--print-rate", type=float, default=2.0, help="decoded lines per second per ID (0 = table only)")
    p.add_argument("--stats-period", type=float, default=1.0, help="seconds between rate tables")
    args = p.parse_args(argv)
    try:
        codec = Codec(CodecConfig.from_params(load_node_params("kbcrane_hw_node", args.params)))
    except (ConfigError, ParamsFileError) as exc:
        print(f"[FATAL] configuration error: {exc}", file=sys.stderr)
        return 2
    bp = BusParams(interface=args.interface, channel=args.channel, bitrate=args.bitrate, port=args.udp_port)
    try:
        bus = ReadOnlyBus(bp.open())
    except (can.CanError, OSError, ValueError) as exc:
        print(f"[FATAL] cannot open {args.interface}/{args.channel}: {exc}", file=sys.stderr)
        return 1
    probe = Probe(codec, args.bitrate, args.print_rate)
    t0 = time.monotonic()
    next_table = t0 + args.stats_period
    print(f"kbcrane_can_probe: {bus.channel_info}, listening only. Ctrl-C to stop.", flush=True)
    try:
        while not args.duration or time.monotonic() - t0 < args.duration:
            try:
                msg = bus.recv(0.05)
            except (can.CanError, OSError) as exc:
                print(f"receive error: {exc}; retrying", file=sys.stderr, flush=True)
                time.sleep(0.5)
                continue
            now = time.monotonic()
            if msg is not None:
                probe.feed(msg, now - t0)
            if now >= next_table:
                next_table = now + args.stats_period
                print(probe.table(now), flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        print(probe.table(time.monotonic()), flush=True)
        bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``kbcrane_jog``: move ONE actuator slowly on the real crane, for bring-up (signs, offsets, deadband).

Refuses to move anything without ``--confirm-hardware-motion``. Talks to the I/O module directly
through :class:`~kbcrane_hw.hw_core.HwCore` (same DBC, checksums, watchdogs and neutral frames
as kbcrane_hw_node; do not run both: each sees the other as a FOREIGN_COMMANDER and goes neutral).

Safety:

* speed cap: ``--speed`` is a fraction of the Table 2 top speed, at most :data:`SPEED_CAP`
  (0.2); the valve input comes from eq 34 (deadband from the control section, where it is
  compensated in software) and the *measured* speed is checked: above 1.5 x the requested
  speed + 2 % of top speed the jog stops and latches until the key is released;
* deadman: motion only while a key is held (terminal auto-repeat); no key for
  ``--deadman`` seconds (0.6 s covers the repeat delay) means neutral at once;
* position limits: no motion towards a limit once within ``--limit-margin`` of it;
* any hw fault (stale sensors, CAN errors, ...) means neutral, as in the node;
* neutral frames for 0.2 s on every exit, Ctrl-C and exceptions included.

Keys: ``o`` out (extend / positive), ``i`` in (retract / negative), space stop, ``q`` quit.

    kbcrane_jog --axis knuckle --speed 0.05 --confirm-hardware-motion --interface socketcan --channel can0
"""

from __future__ import annotations

import argparse
import math
import os
import select
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from kbcrane_base.limits import ActuatorLimits
from kbcrane_base.param_values import ConfigError
from kbcrane_base.params_file import ParamsFileError, load_node_params
from kbcrane_hw.bus import BusParams
from kbcrane_hw.codec import Codec, CodecConfig
from kbcrane_hw.hw_core import NEUTRAL_FAULTS, ActuatorState, CommandInput, Fault, HwConfig, HwCore, describe

#: Highest --speed accepted (fraction of the Table 2 top speed).
SPEED_CAP = 0.2


@dataclass(frozen=True)
class JogConfig:
    """One-axis jog. Speeds as fractions of the top speed; times in seconds."""

    axis: int
    speed: float  #: requested fraction of v_max, (0, SPEED_CAP]
    v_max_out: float
    v_max_in: float
    deadband_out: float  #: eq 34 u+ (0 where the valve driver compensates)
    deadband_in: float  #: eq 34 u- (<= 0)
    position_min: float
    position_max: float
    limit_margin: float
    deadman: float = 0.6
    ramp_time: float = 0.5  #: 0 -> full jog input; release is immediate

    def validate(self) -> str | None:
        if not (0 < self.speed <= SPEED_CAP):
            return f"--speed must be in (0, {SPEED_CAP}], got {self.speed}"
        if not (0 < self.deadman <= 2.0):
            return f"--deadman must be in (0, 2] s, got {self.deadman}"
        if not (0 <= self.deadband_out < 1 and -1 < self.deadband_in <= 0):
            return "deadbands out of range"
        return None

    def u_for(self, direction: int) -> float:
        """Eq 34 for the jog speed: u = u+ + (1 - u+) * speed out, u- + (1 + u-) * (-speed) in."""
        if direction > 0:
            return self.deadband_out + (1.0 - self.deadband_out) * self.speed
        if direction < 0:
            return self.deadband_in - (1.0 + self.deadband_in) * self.speed
        return 0.0


class JogCore:
    """Decides the valve input of the jogged axis each tick (pure; the CLI feeds it keys)."""

    def __init__(self, cfg: JogConfig) -> None:
        reason = cfg.validate()
        if reason is not None:
            raise ConfigError(reason)
        self.cfg = cfg
        self.direction = 0
        self._key_time = -math.inf
        self._since: float | None = None
        self.latched = ""  #: why motion is refused until the key is released

    def key(self, direction: int, now: float) -> None:
        """A key event: +1 out, -1 in, 0 stop. A new direction restarts the ramp."""
        if direction == 0:
            self.direction = 0
            self.latched = ""
            self._since = None
            return
        if direction != self.direction:
            self._since = now
            self.latched = ""
        self.direction = direction
        self._key_time = now

    def update(self, now: float, state: ActuatorState | None, hw_ok: bool) -> tuple[float, str]:
        """Valve input for the axis and a status word."""
        cfg = self.cfg
        if self.direction and now - self._key_time > cfg.deadman:
            self.direction = 0
            self._since = None
            self.latched = ""
            return 0.0, "deadman released"
        if self.direction == 0:
            return 0.0, "idle"
        if not hw_ok:
            return 0.0, "hw fault"
        if state is None:
            return 0.0, "no state"
        x = state.position[cfg.axis]
        v = state.velocity[cfg.axis]
        if self.direction > 0 and x >= cfg.position_max - cfg.limit_margin:
            return 0.0, "at upper limit"
        if self.direction < 0 and x <= cfg.position_min + cfg.limit_margin:
            return 0.0, "at lower limit"
        v_top = cfg.v_max_out if self.direction > 0 else cfg.v_max_in
        if abs(v) > (1.5 * cfg.speed + 0.02) * v_top:
            self.latched = f"overspeed {v:+.4f} > cap"
        if self.latched:
            return 0.0, self.latched + " (release the key)"
        ramp = 1.0 if cfg.ramp_time <= 0 or self._since is None else min(1.0, (now - self._since) / cfg.ramp_time)
        return cfg.u_for(self.direction) * ramp, "moving"


def _jog_config(params: dict[str, Any], ctrl: dict[str, Any], axis_name: str, args: argparse.Namespace) -> JogConfig:
    limits = ActuatorLimits.from_params(params)
    if axis_name not in limits.names:
        raise ConfigError(f"--axis must be one of {list(limits.names)}, got {axis_name!r}")
    i = limits.names.index(axis_name)
    comp = ctrl.get("deadband_compensation", [True] * limits.n)
    db_out = float(ctrl.get("deadband_out", [0.0] * limits.n)[i]) if comp[i] else 0.0
    db_in = float(ctrl.get("deadband_in", [0.0] * limits.n)[i]) if comp[i] else 0.0
    return JogConfig(
        axis=i,
        speed=args.speed,
        v_max_out=limits.v_max_out[i],
        v_max_in=limits.v_max_in[i],
        deadband_out=db_out,
        deadband_in=db_in,
        position_min=limits.position_min[i],
        position_max=limits.position_max[i],
        limit_margin=args.limit_margin,
        deadman=args.deadman,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``kbcrane_jog``."""
    p = argparse.ArgumentParser(
        prog="kbcrane_jog",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    p.add_argument("--axis", required=True, help="actuator name (slew, main, knuckle)")
    p.add_argument("--speed", type=float, default=0.05, help=f"fraction of the top speed, at most {SPEED_CAP}")
    p.add_argument(
        "--confirm-hardware-motion",
        action="store_true",
        help="required: you have checked the crane's surroundings and hold the e-stop",
    )
    p.add_argument("--interface", default="socketcan")
    p.add_argument("--channel", default="can0")
    p.add_argument("--bitrate", type=int, default=500_000)
    p.add_argument("--udp-port", type=int, default=43113)
    p.add_argument("--params", default=None)
    p.add_argument("--deadman", type=float, default=0.6, help="seconds without a key before neutral")
    p.add_argument("--limit-margin", type=float, default=0.01, help="stop this far before position_min/max [rad or m]")
    p.add_argument("--max-time", type=float, default=120.0, help="the jog session ends after this many seconds")
    args = p.parse_args(argv)
    if not args.confirm_hardware_motion:
        print("kbcrane_jog moves the real crane. Refusing without --confirm-hardware-motion.", file=sys.stderr)
        return 2
    try:
        params = load_node_params("kbcrane_hw_node", args.params)
        ctrl = load_node_params("kbcrane_control_node", args.params)
        jog = JogCore(_jog_config(params, ctrl, args.axis, args))
        codec = Codec(CodecConfig.from_params(params))
        hw_cfg = HwConfig.from_params(params)
    except (ConfigError, ParamsFileError) as exc:
        print(f"[FATAL] configuration error: {exc}", file=sys.stderr)
        return 2
    if not sys.stdin.isatty():
        print("kbcrane_jog needs a terminal (the deadman is a held key).", file=sys.stderr)
        return 2
    bp = BusParams(interface=args.interface, channel=args.channel, bitrate=args.bitrate, port=args.udp_port)
    core = HwCore(codec, hw_cfg, bp.open)
    if not core.open():
        print(f"[FATAL] cannot open {args.interface}/{args.channel}: {core.last_error}", file=sys.stderr)
        return 1
    import termios
    import tty

    fd = sys.stdin.fileno()
    old = termios.tcgetattr(fd)
    n = codec.n
    period = 0.005  # 200 Hz: each tick sends one command frame (well inside command_timeout)
    t0 = time.monotonic()
    print(
        f"jog {args.axis} at {args.speed:.0%} of top speed; hold 'o' (out) or 'i' (in); space stop; q quit\r",
        flush=True,
    )
    try:
        tty.setcbreak(fd)
        next_t = time.monotonic()
        last_print = 0.0
        u_axis = 0.0
        while time.monotonic() - t0 < args.max_time:
            now = time.monotonic()
            while select.select([fd], [], [], 0)[0]:
                ch = os.read(fd, 1)
                if ch == b"q":
                    raise KeyboardInterrupt
                jog.key({b"o": 1, b"i": -1}.get(ch, 0), now)
            u = [0.0] * n
            u[jog.cfg.axis] = u_axis
            res = core.step(CommandInput(u), now)
            hw_ok = not (res.faults & NEUTRAL_FAULTS & ~Fault.NO_COMMAND_YET)
            u_axis, why = jog.update(now, core.last_state, hw_ok)
            if now - last_print > 0.2:
                last_print = now
                x = core.last_state.position[jog.cfg.axis] if core.last_state else float("nan")
                v = core.last_state.velocity[jog.cfg.axis] if core.last_state else float("nan")
                print(
                    f"\r{args.axis}: x={x:.5f} v={v:+.5f} u={u_axis:+.3f} {why:<28} hw: {describe(res.faults)[:40]:<40}",
                    end="",
                    flush=True,
                )
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))
    except KeyboardInterrupt:
        pass
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, old)
        # Neutral on every exit: explicit zero frames for 0.2 s, then close (one more neutral).
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            core.send_neutral()
            time.sleep(period)
        core.close()
        print("\nneutral; bus closed")
    return 0


if __name__ == "__main__":
    sys.exit(main())

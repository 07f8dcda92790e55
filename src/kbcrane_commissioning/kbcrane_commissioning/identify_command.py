"""``kbcrane identify``: measure deadbands, top speeds and natural frequencies through the valves
and write the crane's parameters file (issue #15). A subcommand of the ``kbcrane`` command line
through the ``kbcrane.command`` entry-point group.

It drives a running sim or hw node with no controller: it publishes ``valve_command`` itself and
reads ``actuator_state``. Before anything moves it refuses (exit 1) while another node publishes
``valve_command`` or no fresh ``actuator_state`` comes, and (exit 2) without
``--confirm-hardware-motion`` against any ``actuator_state`` source not known to be the sim node
(the hw node, a renamed node, one whose name discovery has not delivered yet:
:attr:`kbcrane_commissioning.ros_io.GraphFacts.hardware`). Valves go neutral on every exit (``finally``; Ctrl-C and SIGTERM
set the interrupt the experiment checks on every sample).
"""

from __future__ import annotations

import argparse
import threading
import time
from pathlib import Path

from kbcrane_base.command import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, Command, UsageError


def _config(args: argparse.Namespace):  # noqa: ANN202 - IdentifyConfig, imported lazily
    from kbcrane_base.param_values import ConfigError
    from kbcrane_base.params_file import ParamsFileError
    from kbcrane_commissioning.experiment import IdentifyConfig

    axes = [a.strip() for a in args.axes.split(",") if a.strip()] if args.axes else None
    try:
        return IdentifyConfig.from_file(args.params, axes, speed_cap=args.speed_cap)
    except (ParamsFileError, ConfigError) as exc:
        raise UsageError(str(exc)) from None


def _print_plan(cfg) -> None:  # noqa: ANN001
    from kbcrane_commissioning.experiment import plan_motions, planned_time

    print("planned motions (file's expected speeds; repositioning at half opening comes on top):")
    print(f"{'axis':<8} {'kind':<9} {'u':>7} {'time [s]':>9} {'travel':>9}  note")
    for m in plan_motions(cfg):
        print(f"{m.axis:<8} {m.kind:<9} {m.u:>+7.3f} {m.duration:>9.1f} {m.travel:>+9.4f}  {m.note}")
    for i in cfg.axes:
        lo, hi = cfg.guard(i)
        print(f"{cfg.names[i]}: kept within [{lo:.4f}, {hi:.4f}] {cfg.units[i]} (limits minus {cfg.margin[i]:.4f})")
    print(f"about {planned_time(cfg) / 60:.1f} min of motion and rests; --speed-cap {cfg.speed_cap:g} (max |u|)")


def cmd_identify(args: argparse.Namespace, interrupt: threading.Event) -> int:
    cfg = _config(args)
    if args.dry_run:
        _print_plan(cfg)
        return EXIT_OK
    from kbcrane_base.share import default_crane_file

    out = Path(args.out)
    if not out.parent.exists():
        raise UsageError(f"--out: folder {out.parent} does not exist")
    source = Path(args.params) if args.params else default_crane_file()
    if out.exists() and out.resolve() == source.resolve():
        raise UsageError(f"--out {out} is the crane file identify reads (--params): write a new file")
    from kbcrane_base.realtime import freeze_long_lived
    from kbcrane_commissioning.experiment import Identifier, Interrupted
    from kbcrane_commissioning.output import write_parameters, write_report
    from kbcrane_commissioning.plant_io import PlantFault
    from kbcrane_commissioning.ros_io import RosPlantIO

    io = RosPlantIO(args.ns, stale_timeout=args.stale_timeout)
    try:
        facts = io.graph_facts(wait=args.timeout)
        if not facts.state_publishers or not facts.fresh_state:
            print(f"refused: no fresh actuator_state in {args.ns} within {args.timeout:g} s "
                  f"(publishers: {', '.join(facts.state_publishers) or 'none'}); start the plant: "
                  "scripts/run_sim.sh --no-control or scripts/run_hw.sh --no-control", flush=True)
            return EXIT_FAILED
        if facts.hardware and not args.confirm_hardware_motion:
            print(f"refused: {', '.join(facts.state_publishers)} is not known to be the sim (it may drive the real "
                  "crane); kbcrane identify moves it. Add --confirm-hardware-motion (crane clear, e-stop in hand).",
                  flush=True)
            return EXIT_USAGE
        if facts.command_publishers:
            print(f"refused: {', '.join(facts.command_publishers)} publishes valve_command in {args.ns}; "
                  "identify drives the valves itself: start the plant without the controller (--no-control)",
                  flush=True)
            return EXIT_FAILED
        print(f"identifying {', '.join(cfg.names[i] for i in cfg.axes)} on {', '.join(facts.state_publishers)} "
              f"in {args.ns}", flush=True)
        # The valve commands go out from this process: a collector pause longer than the hw
        # node's command_timeout would put the valves in neutral in the middle of a measurement.
        freeze_long_lived()
        io.drain()
        t0 = time.monotonic()
        try:
            result = Identifier(io, cfg, progress=lambda s: print(s, flush=True), interrupt=interrupt).run()
        except Interrupted:
            print("interrupted: valves neutral, nothing written", flush=True)
            return EXIT_INTERRUPTED
        except PlantFault as exc:
            print(f"aborted: {exc}; valves neutral, nothing written", flush=True)
            return EXIT_FAILED
        finally:
            io.neutral(cfg.n)
        wall = time.monotonic() - t0
    finally:
        io.close()
    kept = write_parameters(result, out, source)
    report = write_report(result, Path(args.report_dir) if args.report_dir else out.parent, out.stem, out, kept, wall)
    print(f"wrote {out} and {report} ({wall:.0f} s)", flush=True)
    return EXIT_OK


def _args(p: argparse.ArgumentParser) -> None:
    # --ns (the crane's namespace) and --timeout (wait for a fresh actuator_state) are the
    # command line's common options.
    p.add_argument("--out", required=True, help="the crane file to write: --params with the measured values in "
                   "place (a --params FILE for the run scripts, kbcrane plan and kbcrane tune, or an --override)")
    p.add_argument("--axes", default=None, help="comma-separated actuators (default all: slew,main,knuckle)")
    p.add_argument("--params", default=None, help="the crane's parameters file (limits, expected values; default "
                   "the installed kbcrane_bringup config/hmf2020k4.yaml)")
    p.add_argument("--confirm-hardware-motion", action="store_true",
                   help="required against the hw node: you have checked the crane's surroundings and hold the e-stop")
    p.add_argument("--speed-cap", type=float, default=1.0,
                   help="largest valve input |u| commanded, 0.1..1 (below 1 the top speed is extrapolated)")
    p.add_argument("--dry-run", action="store_true", help="print the planned motions; move nothing")
    p.add_argument("--report-dir", default=None, help="folder of the report (default: beside --out)")
    p.add_argument("--stale-timeout", type=float, default=0.05,
                   help="no actuator_state this long while moving: neutral and stop [s]")


IDENTIFY = Command("measure deadbands, top speeds, natural frequencies through the valves; write a parameters file",
                   _args, cmd_identify)

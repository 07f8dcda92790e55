"""``kbcrane tune``: tune the controller gains k_p with the paper's GA (Section 5.1) in the sim.

A ``kbcrane`` subcommand (:data:`TUNE`, entry point ``tune`` in the group ``kbcrane.command``
of this package's setup.py). Runs without ROS (no node, no network): the closed loop of path
core + controller core + sim core for a whole population at once
(:mod:`kbcrane_control.tuning.tuner`). Writes into the run folder the ROS parameters fragment
``kbcrane_control_gains.yaml`` (load it after the crane file), ``report.md`` with its PNGs,
and ``result.json``.

Examples::

    kbcrane tune                                   # 50 x 30 on the demo path, seed 0
    kbcrane tune --segments 1 --population 20 --generations 5 --out runs/quick
    kbcrane tune --bounds 1,10 1,50 1,80 --mutation-factor 0.05 --seed 3
    kbcrane tune --override beyond_paper.yaml      # k_p and the options' gains, from the preset
    python -m kbcrane_control.tuning.cli --help    # the same, standalone

Progress on stderr: a plain-text bar and one log line per generation (best, mean, gains).
The last stdout line is ``tuned k_p=[...] objective=... table4=... lower_by=...%
[within_max_error=true|false] gains_file=... report=...`` for scripts; with the options' gains as
genes (``--override beyond_paper.yaml``, ``--tune-options``) ``deadband_band=[...]
deadband_adapt_rate=[...] ff_lead=[...]`` follow k_p and ``start=`` (the starting file's eq 30)
stands for ``table4=``. Exit codes: 0 done, 2 usage or bad input file, 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from kbcrane_base.command import EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, Command

DESCRIPTION = "Tune the controller gains k_p (eq 29) with the GA of Section 5.1 on the eq 30 objective, in the sim."


def _pair(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.replace(":", ",").split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"bounds must be LO,HI (e.g. 1,50), got {text!r}") from None
    if not lo < hi:
        raise argparse.ArgumentTypeError(f"bounds need LO < HI, got {text!r}")
    return lo, hi


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``kbcrane tune`` options to ``parser``."""
    ga = parser.add_argument_group("genetic algorithm (Section 5.1)")
    ga.add_argument("--population", type=int, default=50, metavar="P", help="individuals per generation (default 50)")
    ga.add_argument("--generations", type=int, default=30, metavar="G",
                    help="generations evaluated, the random initial one included (default 30)")
    ga.add_argument("--seed", type=int, default=0, help="seed of the GA's random generator (default 0)")
    ga.add_argument(
        "--bounds", type=_pair, nargs="+", metavar="LO,HI",
        help="search range per gain, one LO,HI per actuator [1/rad, 1/m, 1/m]; default from the crane "
        "file: LO = u~ / error limit (0.04 rad, 0.01 m), HI = omega_n / v_max (HMF 2020K4: "
        "0.25,10 1,87 1,106)",
    )
    ga.add_argument("--mutation-factor", type=float, default=0.2, metavar="K_M",
                    help="k_m of eq 32 in [0, 1]: the mutation range is k_m * (HI - LO) (default 0.2, "
                    "chosen by a sweep: docs/tuning.md)")
    ga.add_argument(
        "--max-error", type=float, nargs="*", metavar="E", default=None,
        help="beyond the paper: minimize eq 30 only over gain sets whose max |x_ref - x| stays within E "
        "per actuator [rad, m, m]; with no value, the paper's simulated limits (0.04 rad, 0.01 m, Fig 15)",
    )
    ga.add_argument(
        "--tune-options", action=argparse.BooleanOptionalAction, default=None,
        help="beyond the paper: the options' own gains (deadband_band, deadband_adapt_rate, ff_lead per "
        "actuator) are genes too, bounds in docs/tuning.md, starting from the file's values; default: on "
        "when the files turn an option on (e.g. --override beyond_paper.yaml), off for the paper's method. "
        "--no-tune-options tunes k_p alone with the options as the files give them",
    )
    sim = parser.add_argument_group("closed loop")
    sim.add_argument("--params", metavar="FILE", default=None,
                     help="crane parameters file (default: the installed kbcrane_bringup config/hmf2020k4.yaml)")
    sim.add_argument("--override", action="append", metavar="FILE", default=None,
                     help="a parameters file read after --params (repeatable), as the run scripts' --override; "
                     "a bare name is looked up beside the crane file: --override beyond_paper.yaml tunes k_p "
                     "with the options beyond the paper on")
    sim.add_argument("--waypoints", metavar="FILE", default=None,
                     help="waypoint list, YAML or CSV as for 'kbcrane move' (default the demo path)")
    sim.add_argument("--segments", type=int, default=None, metavar="N",
                     help="use only the first N waypoints: a shortened path for quick runs")
    sim.add_argument("--settle", type=float, default=2.0, metavar="S",
                     help="seconds simulated after the path ends (default 2)")
    sim.add_argument("--threads", type=int, default=None, metavar="N",
                     help="threads the population is split over (default one per CPU)")
    out = parser.add_argument_group("output")
    out.add_argument("--out", metavar="RUN_DIR", default=None,
                     help="run folder for the gains file and the report (default runs/tune-YYYYmmdd-HHMMSS)")
    out.add_argument("--quiet", action="store_true", help="no progress bar and no per-generation lines")


def build_parser() -> argparse.ArgumentParser:
    """The standalone parser (``python -m kbcrane_control.tuning.cli``)."""
    parser = argparse.ArgumentParser(prog="kbcrane tune", description=DESCRIPTION)
    add_arguments(parser)
    return parser


class Progress:
    """A plain-text bar and one log line per generation, on a text stream (stderr)."""

    def __init__(self, stream: TextIO, quiet: bool = False, width: int = 30) -> None:
        self.stream = stream
        self.quiet = quiet
        self.width = width
        self.tty = bool(getattr(stream, "isatty", lambda: False)())

    def bar(self, done: int, total: int, elapsed: float) -> str:
        filled = round(self.width * done / total) if total else self.width
        eta = elapsed / done * (total - done) if done else float("nan")
        bar = "#" * filled + "." * (self.width - filled)
        return f"[{bar}] {done}/{total} generations, {elapsed:.0f} s, ETA {eta:.0f} s"

    def generation(
        self, g: int, total: int, best: float, mean: float, gains: Sequence[float], elapsed: float,
        feasible: int | None = None, population: int | None = None, label: str = "k_p",
    ) -> None:
        if self.quiet:
            return
        from .tuner import INFEASIBLE

        best_text = f"{best:.6g}" if best < INFEASIBLE else f"none within --max-error (closest {best - INFEASIBLE:.3g} beyond)"
        within = "" if feasible is None else f" within --max-error {feasible}/{population}"
        line = (f"generation {g + 1}/{total}: best {best_text} mean {mean:.6g}{within} "
                f"{label} [{', '.join(f'{v:.4g}' for v in gains)}] ({elapsed:.1f} s)")
        bar = self.bar(g + 1, total, elapsed)
        if self.tty:
            self.stream.write("\r\x1b[K" + line + "\n" + bar)
        else:
            self.stream.write(line + "\n" + bar + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty and not self.quiet:
            self.stream.write("\n")
            self.stream.flush()


def _err(msg: str) -> None:
    print(f"kbcrane tune: error: {msg}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace, interrupt: threading.Event | None = None) -> int:
    """Run ``kbcrane tune`` with parsed arguments; returns the exit code.

    ``interrupt`` is unused: tune is offline (``uses_graph=False``), so Ctrl-C arrives as
    KeyboardInterrupt and ends the GA between two evaluations.
    """
    import numpy as np

    from kbcrane_base.params_file import ParamsFileError

    from .ga import GaConfig
    from .tuner import ERROR_LIMIT, check_max_error, default_bounds, default_genome, make_problem, tune, write_run

    if args.population < 2:
        _err(f"--population must be >= 2, got {args.population}")
        return EXIT_USAGE
    if args.generations < 1:
        _err(f"--generations must be >= 1, got {args.generations}")
        return EXIT_USAGE
    if args.segments is not None and args.segments < 1:
        _err(f"--segments must be >= 1, got {args.segments}")
        return EXIT_USAGE
    if not args.settle >= 0.0:
        _err(f"--settle must be >= 0, got {args.settle}")
        return EXIT_USAGE
    waypoints = None
    speed_scale = 1.0
    label = None
    if args.waypoints is not None:
        from kbcrane_path.waypoints_file import WaypointsFileError, load_waypoints_file

        try:
            wl = load_waypoints_file(args.waypoints)
        except WaypointsFileError as exc:
            _err(str(exc))
            return EXIT_USAGE
        if not wl.waypoints:
            _err(f"{args.waypoints}: no waypoints")
            return EXIT_USAGE
        waypoints = np.asarray(wl.waypoints, dtype=float)
        speed_scale = wl.speed_scale if wl.speed_scale is not None else 1.0
        label = f"waypoints of {args.waypoints} ({len(waypoints)})"
    try:
        problem = make_problem(args.params, waypoints=waypoints, segments=args.segments,
                               settle=args.settle, path_label=label, speed_scale=speed_scale,
                               overrides=tuple(args.override or ()))
    except (ParamsFileError, ValueError) as exc:  # ConfigError and PlanError are ValueErrors
        _err(str(exc))
        return EXIT_USAGE
    if args.bounds is None:
        lower, upper = default_bounds(problem)
    else:
        if len(args.bounds) != problem.n:
            _err(f"--bounds needs {problem.n} LO,HI pairs (one per actuator: {', '.join(problem.names)}), "
                 f"got {len(args.bounds)}")
            return EXIT_USAGE
        lower = tuple(b[0] for b in args.bounds)
        upper = tuple(b[1] for b in args.bounds)
    max_error = None
    if args.max_error is not None:
        values = args.max_error or [ERROR_LIMIT.get(unit, 0.01) for unit in problem.units]
        try:
            max_error = check_max_error(values, problem.n)
        except ValueError as exc:
            _err(f"--max-error: {exc} ({', '.join(problem.names)})")
            return EXIT_USAGE
    genome = default_genome(problem, args.tune_options, (lower, upper))
    if genome.options:
        lower, upper = genome.lower, genome.upper
    cfg = GaConfig(lower=lower, upper=upper, population=args.population, mutation_factor=args.mutation_factor)
    reason = cfg.validate()
    if reason is not None:
        _err(reason)
        return EXIT_USAGE
    run_dir = Path(args.out) if args.out else Path("runs") / time.strftime("tune-%Y%m%d-%H%M%S")
    progress = Progress(sys.stderr, quiet=args.quiet)
    if not args.quiet:
        print(f"kbcrane tune: {problem.path_label}, {problem.duration:.1f} s simulated per individual, "
              f"population {cfg.population} x {args.generations} generations, seed {args.seed}, "
              f"bounds {[list(b) for b in zip(lower, upper)]}, k_m {cfg.mutation_factor}"
              + (f", max |e| within {list(max_error)}" if max_error else "")
              + (f", genes k_p + {', '.join(g.label(problem.names) for g in genome.genes[problem.n:])}"
                 if genome.options else "") + f" -> {run_dir}",
              file=sys.stderr, flush=True)
    try:
        result = tune(
            problem, cfg, args.generations, seed=args.seed, threads=args.threads, max_error=max_error,
            genome=genome if genome.options else None,
            on_generation=lambda line, total: progress.generation(
                line.generation, total, line.best, line.mean, line.best_gains.tolist(), line.elapsed,
                line.feasible, cfg.population, "genes" if genome.options else "k_p"),
        )
        progress.close()
        summary = write_run(run_dir, problem, result, threads=args.threads)
    except KeyboardInterrupt:
        progress.close()
        print("interrupted", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    if summary["reduction"] < 0.0:
        print(f"kbcrane tune: warning: the tuned gains score {-100 * summary['reduction']:.1f} % worse than "
              f"{summary['baseline']}'s on this path: too small a run to find better ones", file=sys.stderr, flush=True)
    if summary["within_max_error"] is False:
        print("kbcrane tune: warning: no gain set within --max-error was found; the tuned gains are the closest "
              "(see the report)", file=sys.stderr, flush=True)
    gains = ", ".join(f"{v:.6g}" for v in summary["tuned_k_p"])
    opts = summary["tuned_options"]
    print(f"tuned k_p=[{gains}] "
          + "".join(f"{key}=[{', '.join(f'{v:.6g}' for v in opts[key])}] "
                    for key in ("deadband_band", "deadband_adapt_rate", "ff_lead") if opts)
          + f"objective={summary['objective_tuned']:.6g} "
          + (f"table4={summary['objective_table4']:.6g} " if not opts else f"start={summary['objective_table4']:.6g} ")
          + f"lower_by={100 * summary['reduction']:.1f}% "
          + (f"within_max_error={str(summary['within_max_error']).lower()} " if summary["max_error"] else "")
          + f"gains_file={summary['gains_file']} report={summary['report']}", flush=True)
    return EXIT_OK


#: The ``kbcrane tune`` subcommand (entry point group ``kbcrane.command``).
TUNE = Command(
    help="tune the controller gains (kbcrane_control; GA of Section 5.1, offline)",
    add_arguments=add_arguments,
    run=run,
    uses_graph=False,
)


def main(argv: Sequence[str] | None = None) -> int:
    """Standalone entry point: ``python -m kbcrane_control.tuning.cli ...``."""
    parser = build_parser()
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    return run(args)


if __name__ == "__main__":
    sys.exit(main())

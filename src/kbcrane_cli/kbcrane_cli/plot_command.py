"""``kbcrane plot``: the paper's figures (Figs 13-17) and a summary table from a recording."""

from __future__ import annotations

import argparse
import json
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from kbcrane_base.command import EXIT_OK, Command, UsageError


def _units_for(names: Sequence[str], params: str | None) -> list[str]:
    """Unit labels from the parameters file when its actuator names match the recording's."""
    from kbcrane_base.params_file import ParamsFileError, load_node_params

    blank = [""] * len(names)
    try:
        p = load_node_params("kbcrane_path_node", params)
    except ParamsFileError:
        return blank  # units are labels only: a recording plots without them
    if list(p.get("actuator_names", [])) != list(names):
        return blank
    units = p.get("actuator_units", blank)
    return [str(u) for u in units] if len(units) == len(names) else blank


def cmd_plot(args: argparse.Namespace, interrupt: threading.Event) -> int:
    from kbcrane_cli.plots import ToolPointError, plot_run, resolve_tool_point
    from kbcrane_cli.recording import RecordingError, load_run
    from kbcrane_cli.summary import moving_window, summarize

    try:
        run = load_run(args.recording, args.ns_plot)
    except RecordingError as exc:
        raise UsageError(str(exc)) from None
    out = (
        Path(args.out)
        if args.out
        else Path(args.recording).with_suffix("").with_name(Path(args.recording).stem + "_plots")
    )
    try:
        tool_point = None if args.no_tool_point else resolve_tool_point(args.tool_point, args.params)
    except ToolPointError as exc:
        raise UsageError(str(exc)) from None
    units = _units_for(run.names, args.params)
    window = moving_window(run.sp_t, run.sp_moving, settle=args.settle) if args.window == "moving" else None
    summary = summarize(
        run.names,
        run.sp_t,
        run.sp_x,
        run.state_t,
        run.state_x,
        run.cmd_t if len(run.cmd_t) else None,
        run.cmd_u,
        run.cmd_u_raw,
        units=units,
        window=window,
    )
    try:
        written = plot_run(run, out, units=units, tool_point=tool_point)
    except ToolPointError as exc:
        raise UsageError(f"{exc} (--no-tool-point skips that plot)") from None
    md = out / "summary.md"
    md.write_text(
        f"# Run summary: {Path(args.recording).name}\n\nnamespace {run.namespace}, window "
        f"{summary.t_start:.2f}..{summary.t_end:.2f} s ({args.window})\n\n" + summary.to_markdown()
    )
    js = out / "summary.json"
    js.write_text(
        json.dumps(
            {
                "recording": str(args.recording),
                "namespace": run.namespace,
                "window": args.window,
                "counts": run.counts,
                **summary.to_dict(),
            },
            indent=2,
        )
    )
    print(summary.to_markdown(), end="", flush=True)
    for p in [*written, md, js]:
        print(f"wrote {p}", flush=True)
    if tool_point is None and not args.no_tool_point:
        print(
            "note: no forward kinematics (kbcrane_sim.kinematics.tool_point) available: tool-point plot"
            " skipped (--tool-point MODULE:FUNC gives one)",
            file=sys.stderr,
            flush=True,
        )
    return EXIT_OK


def _args_plot(p: argparse.ArgumentParser) -> None:
    p.add_argument("recording", help="RUN.mcap (kbcrane record, sim or real crane)")
    p.add_argument("-o", "--out", help="output folder (default: RUN_plots next to the file)")
    p.add_argument(
        "--window",
        choices=("moving", "all"),
        default="moving",
        help="summary over the goal's motion (+ --settle s) or the whole recording",
    )
    p.add_argument("--settle", type=float, default=1.0, help="seconds after the motion kept in the window")
    p.add_argument(
        "--tool-point",
        metavar="MODULE:FUNC",
        help="forward kinematics (N,n)->(N,3) [m] for the tool-point plot (default: kbcrane_sim's)",
    )
    p.add_argument("--no-tool-point", action="store_true", help="skip the tool-point plot")
    p.add_argument("--params", help="parameters file for units and kinematics (default: the installed kbcrane_bringup config/hmf2020k4.yaml)")
    p.add_argument(
        "--recording-ns", dest="ns_plot", default=None, help="crane namespace inside the recording (default: detected)"
    )



PLOT = Command("paper-like figures and a summary table from a recording", _args_plot, cmd_plot, uses_graph=False)

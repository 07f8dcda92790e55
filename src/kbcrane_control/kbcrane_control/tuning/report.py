"""What a tuning run leaves in its run folder: the gains as a ROS parameters file, a report.

- ``kbcrane_control_gains.yaml``: a ROS 2 parameters fragment, keyed ``/**/kbcrane_control_node``
  (a bare ``kbcrane_control_node:`` key does not match a node in a namespace), that the
  controller node loads as it is, after the crane file so its ``k_p`` wins::

      kbcrane_control_node --ros-args --params-file config/hmf2020k4.yaml \\
          --params-file RUN_DIR/kbcrane_control_gains.yaml

- ``report.md`` with ``convergence.png`` (best and mean eq 30 objective per generation) and
  the analogs of the paper's Figs 13-15 (``fig13_position_reference.png``,
  ``fig14_valve_input.png``, ``fig15_position_error.png``) for the tuned and the Table 4 gains;
  ``result.json`` with the same numbers for scripts.

matplotlib with the Agg backend (no display needed). Imports neither rclpy nor messages.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..controller import NODE_NAME

#: File names inside the run folder.
GAINS_FILE = "kbcrane_control_gains.yaml"
REPORT_FILE = "report.md"
RESULT_FILE = "result.json"
CONVERGENCE_PNG = "convergence.png"
FIG13_PNG = "fig13_position_reference.png"
FIG14_PNG = "fig14_valve_input.png"
FIG15_PNG = "fig15_position_error.png"


#: The options beyond the paper a fragment may carry, in file order, with their comments.
OPTION_COMMENTS = {
    "deadband_band": "smooth band w of the deadband inverse [-], tuned (GA gene)",
    "deadband_adapt_rate": "deadband adaptation rate [1/(rad s), 1/(m s), 1/(m s)], tuned (GA gene)",
    "ff_lead": "acceleration feed-forward lead [s], tuned (GA gene)",
    "deadband_adapt_max": "bound of the adapted deadband offsets [-]: not a gene, the starting file's",
    "error_filter": "low-pass time constant of eq 29's error [s]: not a gene, the starting file's",
    "rebound_in": "counterbalance spring-back aimed past at rest, moving in [rad, m, m]: not a gene, the starting file's",
    "rebound_out": "the same moving out [rad, m, m]: not a gene, the starting file's",
    "rest_window": "in-position window at planned rest [rad, m, m]: not a gene, the starting file's",
    "motion_hold": "valve held open in the direction of motion, and this long after [s]: not a gene, the starting file's",
    "valve_rate_limit": "largest rate of change of the valve input [1/s]: not a gene, the starting file's",
    "motion_hold_retreat": "the held edge's adaptation this many times faster while ahead [-]: not a gene, the starting file's",
}


def gains_fragment(k_p: Sequence[float], header: Sequence[str] = (),
                   options: dict[str, Sequence[float]] | None = None) -> str:
    """The ROS 2 parameters YAML fragment setting ``k_p`` of the controller node.

    Keyed ``/**/kbcrane_control_node`` (the crane file's layout) so it matches the node in any
    namespace. Gains are written with 6 significant digits (far finer than the objective can
    tell apart). ``options``: the options beyond the paper, {parameter: value per actuator}
    (keys of :data:`OPTION_COMMENTS`), written after ``k_p`` so the file works alone as an
    ``--override`` of the crane file; None: ``k_p`` only (the paper's tuning).
    """
    lines = [f"# {h}" if h else "#" for h in header]
    values = ", ".join(f"{float(k):.6g}" for k in k_p)
    lines += [
        f"/**/{NODE_NAME}:",
        "  ros__parameters:",
        "    # eq 29 proportional gains [1/rad, 1/m, 1/m], tuned by the GA of Section 5.1 (eq 30).",
        f"    k_p: [{values}]",
    ]
    for key, comment in OPTION_COMMENTS.items():
        if options and key in options:
            lines += [f"    # beyond the paper: {comment}.",
                      f"    {key}: [{', '.join(f'{float(v):.6g}' for v in options[key])}]"]
    lines.append("")
    return "\n".join(lines)


def write_gains_fragment(path: str | Path, k_p: Sequence[float], header: Sequence[str] = (),
                         options: dict[str, Sequence[float]] | None = None) -> Path:
    """Write :func:`gains_fragment` to ``path`` (parents created); returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(gains_fragment(k_p, header, options))
    return p


@dataclass
class Trace:
    """One closed-loop run recorded for the figures, decimated (every ``stride``-th step)."""

    label: str  #: e.g. "tuned" or "Table 4"
    k_p: NDArray[np.float64]  #: (N,)
    t: NDArray[np.float64]  #: (S,) [s]
    x_ref: NDArray[np.float64]  #: (S, N) position reference [rad, m]
    x: NDArray[np.float64]  #: (S, N) measured position [rad, m]
    u_raw: NDArray[np.float64]  #: (S, N) eq 29 output (valve input before eq 34)
    objective: float  #: eq 30 over the whole run (every step, not the decimated samples)
    rms_e: NDArray[np.float64]  #: (N,)
    rms_du: NDArray[np.float64]  #: (N,)
    max_abs_e: NDArray[np.float64]  #: (N,) over every step
    max_abs_u: NDArray[np.float64]  #: (N,) over every step

    @property
    def e(self) -> NDArray[np.float64]:
        """Position error x_ref - x (S, N)."""
        return self.x_ref - self.x


@dataclass
class ReportData:
    """Everything the report shows."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    tuned: Trace
    baseline: Trace  #: the Table 4 gains
    history_best: list[float]
    history_mean: list[float]
    history_best_genes: list[list[float]]
    settings: dict[str, Any] = field(default_factory=dict)
    lower: tuple[float, ...] = ()
    upper: tuple[float, ...] = ()
    wall_time: float = 0.0  #: [s] of the GA
    evaluations: int = 0
    #: eq 30 on the full demo path when the GA ran on another or a shortened path:
    #: {"tuned": f, "table4": f}; None when the GA's path is the demo path.
    demo_check: dict[str, float] | None = None
    #: The paper's simulated error limits per actuator (Fig 15: 0.04 rad, 0.01 m), for the
    #: pass/fail column; empty: no column.
    error_limits: tuple[float, ...] = ()
    u_tilde: float = 0.01  #: eq 34 small deadband, for the closed-valve band u~ / k_p
    #: True when the GA ran with ``--max-error``; ``error_limits`` then holds those limits.
    constrained: bool = False
    #: The option genes (beyond the paper), one dict each: gene, param, actuator, unit, lower,
    #: upper, start, tuned; empty: k_p alone (the paper's tuning).
    option_genes: list[dict[str, Any]] = field(default_factory=list)

    @property
    def reduction(self) -> float:
        """How much lower the tuned objective is than the baseline's, as a fraction."""
        return 1.0 - self.tuned.objective / self.baseline.objective


# -- figures ------------------------------------------------------------------------------------
def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_convergence(path: Path, best: Sequence[float], mean: Sequence[float]) -> None:
    """Best and mean eq 30 objective per generation (log scale when positive). NaN entries (no
    gain set within ``--max-error`` in that generation yet) are left out."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    g = np.arange(len(best))
    ax.plot(g, best, "o-", label="best", ms=3)
    ax.plot(g, mean, "s--", label="mean", ms=3)
    values = np.asarray([*best, *mean], dtype=float)
    values = values[np.isfinite(values)]
    if values.size and values.min() > 0:
        ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.set_ylabel("eq 30 objective f [-]")
    ax.set_title("GA convergence (Section 5.1)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _per_actuator_figure(
    path: Path, data: ReportData, title: str, ylabel: str, series: str
) -> None:
    plt = _pyplot()
    n = len(data.names)
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.3 * n), sharex=True)
    axes = np.atleast_1d(axes)
    for i, ax in enumerate(axes):
        unit = data.units[i] if i < len(data.units) else ""
        if series == "ref":
            ax.plot(data.tuned.t, data.tuned.x_ref[:, i], "k-", lw=1.2, label="x_ref")
            ax.plot(data.tuned.t, data.tuned.x[:, i], "C0--", lw=0.8, label=f"x ({data.tuned.label})")
            ax.plot(data.baseline.t, data.baseline.x[:, i], "C1:", lw=0.8, label=f"x ({data.baseline.label})")
        else:
            for tr, style in ((data.baseline, "C1-"), (data.tuned, "C0-")):
                y = tr.u_raw[:, i] if series == "u" else tr.e[:, i]
                ax.plot(tr.t, y, style, lw=0.8, label=f"{tr.label} k_p={tr.k_p[i]:.3g}")
        ax.set_ylabel(f"{data.names[i]}\n{ylabel.format(unit=unit)}")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- the report ---------------------------------------------------------------------------------
def _row(cells: Sequence[Any]) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def report_markdown(data: ReportData) -> str:
    """The Markdown report (figures referenced by file name, beside it)."""
    tu, bl = data.tuned, data.baseline
    s = data.settings
    out = [
        "# Controller gain tuning (GA of Section 5.1, eq 30)",
        "",
        "Jensen, Ebbesen, Hansen (2020): the genetic algorithm of Section 5.1 minimizing the eq 30",
        "objective f = sum_i (C1_i RMS(e_i) + C2_i RMS(du_i/dt)) of the closed loop (path generator",
        "+ eq 29 / eq 34 controller + crane simulation at 1 kHz), u = u_raw of eq 29.",
        *([
            "",
            "Constrained (beyond the paper): only gain sets with max |e| within "
            + ", ".join(f"{lim:g} {u}" for lim, u in zip(data.error_limits, data.units))
            + " (`--max-error`) compete on eq 30; a set beyond them ranks after every set within, by how far"
            " beyond it is.",
        ] if data.constrained else []),
        "",
        "## Settings",
        "",
        _row(["setting", "value"]),
        _row(["---", "---"]),
    ]
    for key, value in s.items():
        out.append(_row([key, value]))
    out.append(_row(["GA wall time", f"{data.wall_time:.1f} s ({data.evaluations} closed-loop runs)"]))
    out += [
        "",
        "## Gains",
        "",
        _row(["gain", "unit", "lower bound", "upper bound", bl.label, "tuned",
              f"closed-valve band u~/k_p, {bl.label} / tuned"]),
        _row(["---"] * 7),
    ]
    for i, name in enumerate(data.names):
        unit = data.units[i] if i < len(data.units) else ""
        lo = _fmt(data.lower[i]) if data.lower else ""
        hi = _fmt(data.upper[i]) if data.upper else ""
        band = f"{data.u_tilde / bl.k_p[i]:.3g} / {data.u_tilde / tu.k_p[i]:.3g} {unit}"
        out.append(_row([f"k_p,{i + 1} ({name})", f"1/{unit}", lo, hi, _fmt(bl.k_p[i]), _fmt(tu.k_p[i]), band]))
    if data.option_genes:
        out += [
            "",
            "## Option genes (beyond the paper)",
            "",
            "The options' own gains, tuned with k_p (bounds: docs/tuning.md, 'Tuning the options beyond the "
            "paper'); generation 0 starts from the starting file's values. deadband_adapt_max, error_filter and the "
            "options at rest (rebound_in, rebound_out, rest_window), motion_hold, valve_rate_limit and motion_hold_retreat are "
            "not genes.",
            "",
            _row(["gene", "unit", "lower bound", "upper bound", "start", "tuned"]),
            _row(["---"] * 6),
        ]
        for g in data.option_genes:
            out.append(_row([g["gene"], g["unit"], _fmt(g["lower"]), _fmt(g["upper"]), _fmt(g["start"]),
                             _fmt(g["tuned"])]))
    pct = 100.0 * data.reduction
    word = "lower" if pct >= 0 else "higher"
    out += [
        "",
        f"## Objective (eq 30) on the {s.get('path', 'path')}, measured",
        "",
        (f"Tuned f = **{tu.objective:.6g}**, {bl.label} f = **{bl.objective:.6g}**: the tuned gains are "
        f"**{abs(pct):.1f} % {word}** ({bl.objective - tu.objective:+.4g}), both simulated over the same run "
        "with the same sensor-noise seed."),
        "",
        _row(["actuator", "gains", "RMS e (measured)", "RMS du_raw/dt [1/s]", "C1 RMS e + C2 RMS du/dt",
              "max \\|e\\| (true position)", "within --max-error" if data.constrained else "within the paper's limit",
              "max \\|u_raw\\|"]),
        _row(["---"] * 8),
    ]
    for i, name in enumerate(data.names):
        unit = data.units[i] if i < len(data.units) else ""
        for tr in (bl, tu):
            if data.error_limits:
                lim = data.error_limits[i]
                ok = f"{'yes' if tr.max_abs_e[i] <= lim else '**no**'} (< {lim:g} {unit})"
            else:
                ok = ""
            out.append(_row([
                name, tr.label, f"{tr.rms_e[i]:.4g} {unit}", _fmt(tr.rms_du[i]),
                _fmt(tr.rms_e[i] + tr.rms_du[i]), f"{tr.max_abs_e[i]:.4g} {unit}", ok, f"{tr.max_abs_u[i]:.3f}",
            ]))
    out += ["", "(C1 = [1/rad, 1/m, 1/m], C2 = [1 s, 1 s, 1 s]: the per-actuator sum is unitless.)", ""]
    out += findings(data)
    if data.demo_check is not None:
        ft, fb = data.demo_check["tuned"], data.demo_check["table4"]
        p2 = 100.0 * (1.0 - ft / fb)
        out += [
            (f"On the full demo path (the GA ran on the {s.get('path', 'path')}): tuned f = **{ft:.6g}**, "
            f"{bl.label} f = **{fb:.6g}**, the tuned gains **{abs(p2):.1f} % {'lower' if p2 >= 0 else 'higher'}**."),
            "",
        ]
    out += [
        "## Convergence",
        "",
        f"![convergence]({CONVERGENCE_PNG})",
        "",
        _row(["generation", "best f", "mean f", "best gains"]),
        _row(["---", "---", "---", "---"]),
    ]
    for g, (b, m, genes) in enumerate(zip(data.history_best, data.history_mean, data.history_best_genes)):
        best = f"{b:.6g}" if math.isfinite(b) else "none within --max-error yet"
        out.append(_row([g, best, f"{m:.6g}", ", ".join(f"{v:.4g}" for v in genes)]))
    out += [
        "",
        f"## Figures 13-15 analogs (tuned and {bl.label} gains)",
        "",
        f"Fig 13, position reference: ![fig13]({FIG13_PNG})",
        "",
        f"Fig 14, valve input u_raw (eq 29, before the eq 34 deadband compensation): ![fig14]({FIG14_PNG})",
        "",
        f"Fig 15, position error x_ref - x: ![fig15]({FIG15_PNG})",
        "",
    ]
    return "\n".join(out)


def findings(data: ReportData) -> list[str]:
    """Measured observations worth a reader's attention, as Markdown lines (may be empty)."""
    tu, bl = data.tuned, data.baseline
    notes = []
    for i, name in enumerate(data.names):
        if data.lower and data.upper:
            span = data.upper[i] - data.lower[i]
            if tu.k_p[i] - data.lower[i] <= 0.01 * span:
                notes.append(f"- k_p of {name} ended at its **lower bound** ({data.lower[i]:g}): "
                             "eq 30 may fall further below it.")
            elif data.upper[i] - tu.k_p[i] <= 0.01 * span:
                notes.append(f"- k_p of {name} ended at its **upper bound** ({data.upper[i]:g}): "
                             "eq 30 may fall further above it.")
        if data.constrained and tu.max_abs_e[i] > data.error_limits[i]:
            notes.append(f"- **No gain set within --max-error was found**: with the tuned gains max |e| of {name} is "
                         f"{tu.max_abs_e[i]:.4g}, beyond {data.error_limits[i]:g}; they are the set closest to the "
                         "limits. More generations, other bounds or looser limits may find one.")
        elif not data.constrained and data.error_limits and tu.max_abs_e[i] > data.error_limits[i]:
            notes.append(f"- With the tuned gains max |e| of {name} is {tu.max_abs_e[i]:.4g}, beyond the paper's "
                         f"{data.error_limits[i]:g} ({bl.label}: {bl.max_abs_e[i]:.4g}); eq 30 does not constrain it.")
    share_du = float(np.sum(bl.rms_du) / bl.objective) if bl.objective > 0 else 0.0
    notes.append(f"- The du/dt terms are {100 * share_du:.1f} % of {bl.label}'s objective (the e terms the rest): "
                 "with C1 = 1/m a millimetre of RMS error weighs as much as 0.001 /s of RMS du/dt, so eq 30 "
                 "here mostly measures how much sensor noise and oscillation the gains put into u_raw.")
    return ["## Findings (measured)", "", *notes, ""]


def _trace_json(tr: Trace) -> dict[str, Any]:
    return {
        "label": tr.label, "k_p": tr.k_p.tolist(), "objective": tr.objective,
        "rms_e": tr.rms_e.tolist(), "rms_du": tr.rms_du.tolist(),
        "max_abs_e": tr.max_abs_e.tolist(), "max_abs_u_raw": tr.max_abs_u.tolist(),
    }


def write_report(run_dir: str | Path, data: ReportData) -> Path:
    """Write report.md, result.json and the PNGs into ``run_dir``; returns the report path."""
    d = Path(run_dir)
    d.mkdir(parents=True, exist_ok=True)
    plot_convergence(d / CONVERGENCE_PNG, data.history_best, data.history_mean)
    _per_actuator_figure(d / FIG13_PNG, data, "Position reference (Fig 13 analog)", "x [{unit}]", "ref")
    _per_actuator_figure(d / FIG14_PNG, data, "Valve input u_raw, eq 29 (Fig 14 analog)", "u [-]", "u")
    _per_actuator_figure(d / FIG15_PNG, data, "Position error (Fig 15 analog)", "e [{unit}]", "e")
    result = {
        "settings": data.settings,
        "names": list(data.names),
        "lower": list(data.lower),
        "upper": list(data.upper),
        "tuned": _trace_json(data.tuned),
        "table4": _trace_json(data.baseline),
        "reduction": data.reduction,
        "demo_check": data.demo_check,
        "history_best": data.history_best,
        "history_mean": data.history_mean,
        "history_best_genes": data.history_best_genes,
        **({"option_genes": data.option_genes} if data.option_genes else {}),
        "wall_time": data.wall_time,
        "evaluations": data.evaluations,
    }
    (d / RESULT_FILE).write_text(json.dumps(result, indent=2) + "\n")
    path = d / REPORT_FILE
    path.write_text(report_markdown(data))
    return path

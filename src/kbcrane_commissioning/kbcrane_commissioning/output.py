"""What ``kbcrane identify`` writes: the crane's parameters file and the report beside it.

The parameters file is a complete crane file: the source crane file (``--params``, default the
installed one) with the measured values put in place of the file's on their own lines (each
marked ``# identified``; ``/**``: ``v_max_out``, ``v_max_in``, ``omega_n``;
``/**/kbcrane_control_node``: ``deadband_out``, ``deadband_in``; ``/**/kbcrane_sim_node``:
``valve_deadband_out`` / ``_in`` so the sim can stand in for the measured crane), everything
else the source's, comments included, and a header naming what was measured and the source. So
it is a ``--params FILE`` for everything (the run scripts, ``kbcrane plan``, ``kbcrane tune``,
``kbcrane identify`` again) and still an ``--override FILE`` after the source. In a written
vector, the entries of actuators not identified (``--axes``, a natural frequency without a ring
to fit) keep the source's value, and the header names them. Imports neither rclpy nor messages
(matplotlib with Agg).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .experiment import IdentifyResult


def _vector(result: IdentifyResult, old: tuple[float, ...], value: Any, kept: list[str], what: str) -> list[float]:
    out = []
    for i, name in enumerate(result.config.names):
        ax = result.axes.get(name)
        v = value(ax) if ax is not None else math.nan
        if math.isfinite(v):
            out.append(round(float(v), 5))
        else:
            out.append(float(old[i]))
            kept.append(f"{what}[{name}]")
    return out


def parameters_document(result: IdentifyResult) -> tuple[dict[str, Any], list[str]]:
    """The parameters-file mapping and the entries kept from the old file (``name[actuator]``)."""
    cfg = result.config
    kept: list[str] = []
    shared = {
        "v_max_out": _vector(result, cfg.v_max_out, lambda a: a.out.top_speed, kept, "v_max_out"),
        "v_max_in": _vector(result, cfg.v_max_in, lambda a: a.inward.top_speed, kept, "v_max_in"),
        "omega_n": _vector(result, cfg.omega_n, lambda a: a.omega_n, kept, "omega_n"),
    }
    db_out = _vector(result, cfg.deadband_out, lambda a: a.out.edge, kept, "deadband_out")
    db_in = _vector(result, cfg.deadband_in, lambda a: a.inward.edge, kept, "deadband_in")
    doc = {
        "/**": {"ros__parameters": shared},
        "/**/kbcrane_control_node": {"ros__parameters": {"deadband_out": db_out, "deadband_in": db_in}},
        "/**/kbcrane_sim_node": {"ros__parameters": {"valve_deadband_out": db_out, "valve_deadband_in": db_in}},
    }
    return doc, kept


class _NoAliases(yaml.SafeDumper):
    """Lists written out each time: the control and sim sections share the deadband lists, and
    PyYAML would write them as ``&id001`` / ``*id001``, which a plain reader of the file (and
    a person) should not need to resolve."""

    def ignore_aliases(self, data: object) -> bool:
        return True


_SECTION = re.compile(r"""^(["']?)(/[^\s:"']*)\1:\s*(#.*)?$""")


def _flow(values: list[float]) -> str:
    return yaml.dump(values, Dumper=_NoAliases, default_flow_style=True).strip()


def substitute(text: str, doc: dict[str, Any]) -> str | None:
    """``text`` (a parameters file) with each value of ``doc`` (``{section: {"ros__parameters":
    {key: list}}}``) in place of the one on its line in that section, marked ``# identified``
    with the old value; None when a key is not on exactly one line of its section (a block
    list, a missing key or section): then the file cannot keep its own text."""
    lines = text.splitlines()
    sections: dict[str, tuple[int, int]] = {}
    current, begin = None, 0
    for n, line in enumerate(lines + ["/end-of-file:"]):
        if line and not line[0].isspace() and not line.startswith("#"):
            if current is not None:
                sections[current] = (begin, n)
            m = _SECTION.match(line)
            current, begin = (m.group(2), n + 1) if m else (None, 0)
    for section, body in doc.items():
        if section not in sections:
            return None
        lo, hi = sections[section]
        for key, values in body["ros__parameters"].items():
            pattern = re.compile(rf"^(\s+){re.escape(key)}:\s*(\[[^\]#]*\])\s*(#.*)?$")
            hits = [n for n in range(lo, hi) if pattern.match(lines[n])]
            if len(hits) != 1:
                return None
            m = pattern.match(lines[hits[0]])
            assert m is not None
            lines[hits[0]] = f"{m.group(1)}{key}: {_flow(values)}  # identified (was {m.group(2)})"
    return "\n".join(lines) + "\n"


#: The keys written, in file order; the sim's valve deadbands are named after the controller's
#: in the kept list.
_KEYS = ("v_max_out", "v_max_in", "omega_n", "deadband_out", "deadband_in", "valve_deadband_out", "valve_deadband_in")


def _kept_name(key: str) -> str:
    return key.removeprefix("valve_")


def write_parameters(result: IdentifyResult, path: str | Path, source: str | Path) -> list[str]:
    """Write the identified crane file: ``source`` with the measured values in place (module
    docstring). :returns: the entries kept from ``source``.
    :raises OSError: ``source`` unreadable.
    """
    doc, kept = parameters_document(result)
    # A vector none of whose entries was measured stays the source's line as it is.
    n = result.config.n
    doc = {sec: {"ros__parameters": {k: v for k, v in body["ros__parameters"].items()
                                     if sum(e.startswith(_kept_name(k) + "[") for e in kept) < n}}
           for sec, body in doc.items()}
    doc = {sec: body for sec, body in doc.items() if body["ros__parameters"]}
    names = ", ".join(result.axes)
    base = Path(source).read_text()
    text = substitute(base, doc)
    measured = ", ".join(sorted({k for body in doc.values() for k in body["ros__parameters"]},
                                key=lambda k: list(_KEYS).index(k)))
    header = [
        f"# Identified by kbcrane identify from motion ({names}); source crane file: {source}.",
        f"# Measured, in place of the source's values (lines marked '# identified'): {measured}.",
        "# v_max_*: top speed at full opening (Table 2); omega_n: lowest ring-down frequency of the actuator's",
        "# own mode (Table 1); deadband_* / valve_deadband_*: the zero crossing of the fitted velocity-vs-input",
        "# line (Table 5). Everything else is the source's. A complete crane file: --params FILE (run scripts,",
        "# kbcrane plan, kbcrane tune), or --override FILE after the source.",
    ]
    if kept:
        header.append("# Kept from the source (not measured): " + ", ".join(kept))
    if text is None:
        # The source's layout has a measured key where one line cannot hold it: write the
        # merged document (the source's comments are lost; the header says so).
        merged = yaml.safe_load(base) or {}
        for section, body in doc.items():
            merged.setdefault(section, {}).setdefault("ros__parameters", {}).update(body["ros__parameters"])
        header.append("# The source's comments are not kept (a measured key is not on one line of its section).")
        text = yaml.dump(merged, Dumper=_NoAliases, sort_keys=False, default_flow_style=None)
    Path(path).write_text("\n".join(header) + "\n" + text)
    written = yaml.safe_load(Path(path).read_text())
    for section, body in doc.items():
        for key, values in body["ros__parameters"].items():
            if written[section]["ros__parameters"][key] != values:
                raise RuntimeError(f"{path}: {section} {key} reads back as {written[section]['ros__parameters'][key]}, "
                                   f"not {values}")
    return kept


def _fmt(v: float, digits: int = 4) -> str:
    return "-" if not math.isfinite(v) else f"{v:.{digits}g}"


def comparison_rows(result: IdentifyResult) -> list[tuple[str, str, str, str]]:
    """(quantity, old, identified, change) rows of the report's table."""
    cfg = result.config
    rows = []
    for ax in result.axes.values():
        i = ax.index
        u = ax.unit
        for label, old, new in (
            (f"{ax.name} deadband out", cfg.deadband_out[i], ax.out.edge),
            (f"{ax.name} deadband in", cfg.deadband_in[i], ax.inward.edge),
            (f"{ax.name} top speed out [{u}/s]", cfg.v_max_out[i], ax.out.top_speed),
            (f"{ax.name} top speed in [{u}/s]", cfg.v_max_in[i], ax.inward.top_speed),
            (f"{ax.name} omega_n [rad/s]", cfg.omega_n[i], ax.omega_n),
        ):
            change = "-" if not math.isfinite(new) else (f"{new - old:+.3f}" if "deadband" in label
                                                         else f"{(new / old - 1) * 100:+.1f} %")
            rows.append((label, _fmt(old), _fmt(new), change))
        for dr in (ax.out, ax.inward):
            key = "rebound_out" if dr.direction > 0 else "rebound_in"
            rows.append((f"{ax.name} spring-back {'out' if dr.direction > 0 else 'in'} [{u}] ({key})", "-",
                         _fmt(dr.spring_back, 3), "-"))
        rows.append((f"{ax.name} sensor noise [{u}]", "-", _fmt(ax.noise, 3), "-"))
    return rows


def _plot(result: IdentifyResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes = list(result.axes.values())
    fig, grid = plt.subplots(2, len(axes), figsize=(5 * len(axes), 8), squeeze=False)
    for c, ax in enumerate(axes):
        g = grid[0][c]
        for dr, color in ((ax.out, "C0"), (ax.inward, "C1")):
            g.plot(dr.u, dr.v, "o", color=color, label=f"{'out' if dr.direction > 0 else 'in'} measured")
            if dr.fit is not None:
                uu = np.linspace(dr.edge, dr.direction * 1.0, 20)
                g.plot(uu, dr.fit.gain * (uu - dr.edge), "-", color=color,
                       label=f"fit: edge {dr.edge:+.3f}, gain {dr.fit.gain:.3g}")
        g.axhline(0, color="k", lw=0.5)
        g.set_title(f"{ax.name}: velocity vs valve input")
        g.set_xlabel("u")
        g.set_ylabel(f"v [{ax.unit}/s]")
        g.legend(fontsize=7)
        h = grid[1][c]
        for r in ax.rings:
            t = r.t - r.t_stop
            line, = h.plot(t, r.x - r.fit.offset, lw=0.8,
                           label=f"{r.pose:.3f} {'out' if r.direction > 0 else 'in'}: "
                           + (f"{r.fit.omega_n:.2f} rad/s" if r.fit.ok else "no fit"))
            if r.fit.ok:
                tt = r.t[r.start:]
                h.plot(tt - r.t_stop, r.fit.model(tt) - r.fit.offset, "--", color=line.get_color(), lw=1)
        h.set_xlim(-0.5, None)
        lim = max((np.abs(r.x[r.start:] - r.fit.offset).max() for r in ax.rings), default=1.0)
        h.set_ylim(-1.5 * lim, 1.5 * lim)
        h.set_title(f"{ax.name}: ring-downs after the valve stop (t = 0)")
        h.set_xlabel("t [s]")
        h.set_ylabel(f"x - x_end [{ax.unit}]")
        h.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_report(result: IdentifyResult, folder: str | Path, stem: str, params_file: Path, kept: list[str],
                 wall_time: float) -> Path:
    """Markdown report + PNG in ``folder``; :returns: the Markdown file."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    png = folder / f"{stem}_identify.png"
    _plot(result, png)
    lines = [
        f"# kbcrane identify: {', '.join(result.axes)}",
        "",
        f"Parameters written to `{params_file}`; {result.plant_time:.0f} s of plant time, {wall_time:.0f} s wall.",
        "",
        "| quantity | old (file) | identified | change |",
        "|---|---|---|---|",
        *[f"| {a} | {b} | {c} | {d} |" for a, b, c, d in comparison_rows(result)],
        "",
    ]
    if kept:
        lines += ["Kept from the old file (not measured): " + ", ".join(kept) + ".", ""]
    for ax in result.axes.values():
        lines.append(f"## {ax.name}")
        for dr in (ax.out, ax.inward):
            pts = ", ".join(f"{u:+.3f}: {v:+.5f}" for u, v in zip(dr.u, dr.v))
            lines.append(f"- {'out' if dr.direction > 0 else 'in'}: u: v [{ax.unit}/s] = {pts}"
                         + (f"; residual {dr.fit.residual:.2g}" if dr.fit else f"; {dr.reason}"))
            lines.append(f"- spring-back after a creep {'out' if dr.direction > 0 else 'in'}: "
                         + (f"{dr.spring_back:+.3g} {ax.unit}" if math.isfinite(dr.spring_back) else dr.spring_back_reason))
        for r in ax.rings:
            what = (f"omega_n {r.fit.omega_n:.2f} rad/s, zeta {r.fit.zeta:.2f}, amplitude {r.fit.amplitude:.3g}"
                    if r.fit.ok else r.fit.reason)
            lines.append(f"- ring-down at {r.pose:.3f} ({'out' if r.direction > 0 else 'in'}): {what}")
        lines.append("")
    lines.append(f"![velocity curves and ring-downs]({png.name})")
    md = folder / f"{stem}_identify.md"
    md.write_text("\n".join(lines) + "\n")
    return md

"""Paper-like PNG figures from a recording (Jensen et al. 2020, Figs 13-18), matplotlib Agg.

- ``fig13_position_reference.png``: x_ref per actuator (measured x thin, for comparison).
- ``fig14_valve_input.png``: valve input u (eq 34, sent) and controller output u_raw (eq 29).
- ``fig15_position_error.png``: e = x_ref - x at the measurement times.
- ``fig17_velocity.png``: measured velocity (JointState velocity, else d x / dt) and v_ref.
- ``tool_point_path.png``: tool-point path (reference and measured) through a forward-kinematics
  function, when one is available (see :func:`resolve_tool_point`).
- ``payload_sway.png``: the rope's sway (``payload_state``: radial and tangential angle from
  vertical, slew-fixed frame) when the recording has it (a payload on a rope, issue #18).

One subplot per actuator with its own unit: slew [rad] and cylinders [m] differ by two orders
of magnitude, so the paper's single-axes plots would hide the cylinders.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from kbcrane_cli.recording import RunData
from kbcrane_cli.summary import DEFAULT_MAX_GAP, position_error, rate, reference_at

ToolPointFn = Callable[[np.ndarray], np.ndarray]
"""Forward kinematics: actuator positions (N, n) [rad, m, m] -> tool point (N, 3) [m]
(x, y, z; z up) or (N, 2) (radius, height)."""


class ToolPointError(ValueError):
    """The requested forward-kinematics function cannot be imported or gives bad output."""


def sim_tool_point(params_path: str | Path | None = None) -> ToolPointFn | None:
    """The sim package's forward kinematics, ``kbcrane_sim.kinematics.tool_point(SimParams, x)``,
    bound to the crane's parameters (``kbcrane_sim_node`` section of the parameters file).

    :returns: None when kbcrane_sim (or its kinematics) is not installed or the parameters
        do not build: the tool-point plot is optional.
    """
    try:
        from kbcrane_base.params_file import load_node_params
        from kbcrane_sim.kinematics import tool_point
        from kbcrane_sim.sim_params import SimParams

        params = SimParams.from_params(load_node_params("kbcrane_sim_node", params_path))
    except Exception:  # noqa: BLE001 - optional plot: any failure means "not available"
        return None

    def fn(x: np.ndarray) -> np.ndarray:
        return np.asarray(tool_point(params, x), dtype=float)

    return fn


def resolve_tool_point(spec: str | None = None, params_path: str | Path | None = None) -> ToolPointFn | None:
    """Forward kinematics for the tool-point plot.

    :param spec: ``module:function`` taking positions (N, n) (or one position) and returning
        (N, 3)/(N, 2) [m]; None: :func:`sim_tool_point` (None when not available).
    :raises ToolPointError: when an explicit ``spec`` cannot be imported.
    """
    if not spec:
        return sim_tool_point(params_path)
    module_name, _, func_name = spec.partition(":")
    if not func_name:
        raise ToolPointError(f"--tool-point {spec!r}: expected module:function")
    try:
        obj = getattr(importlib.import_module(module_name), func_name)
    except (ImportError, AttributeError) as exc:
        raise ToolPointError(f"--tool-point {spec!r}: {exc}") from None
    if not callable(obj):
        raise ToolPointError(f"--tool-point {spec!r} is not a function")
    return obj


def apply_tool_point(fn: ToolPointFn, x: np.ndarray) -> np.ndarray:
    """Tool-point coordinates for actuator positions ``x`` (N, n): vectorized if the function
    accepts the array, else row by row. :returns: (N, 2) or (N, 3) [m]."""
    x = np.asarray(x, dtype=float)
    try:
        out = np.asarray(fn(x), dtype=float)
        if out.ndim != 2 or out.shape[0] != len(x):
            raise ValueError
    except Exception:  # noqa: BLE001 - a per-point function: fall back to a loop
        try:
            out = np.array([np.asarray(fn(row), dtype=float).reshape(-1) for row in x])
        except Exception as exc:  # noqa: BLE001
            raise ToolPointError(f"tool-point function failed: {exc}") from None
    if out.ndim != 2 or out.shape[1] not in (2, 3):
        raise ToolPointError(f"tool-point function returned shape {out.shape}, expected (N, 2) or (N, 3)")
    return out


def _axes(n: int, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(8, 2.2 * n + 0.8), squeeze=False)
    fig.suptitle(title)
    return fig, [a[0] for a in axes]


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _label(name: str, unit: str, what: str) -> str:
    return f"{name} {what}" + (f" [{unit}]" if unit else "")


def _per_second(unit: str) -> str:
    return f"{unit}/s" if unit else ""


def measured_velocity(run: RunData) -> np.ndarray:
    """JointState velocities when sent, else the finite difference of the positions (N, n)."""
    v = run.state_v
    if len(v) and not np.isnan(v).all():
        return v
    if len(run.state_t) < 2:
        return np.full_like(run.state_x, np.nan)
    t_mid, dx = rate(run.state_t, run.state_x)
    out = np.full_like(run.state_x, np.nan)
    for j in range(run.n):
        out[:, j] = np.interp(run.state_t, t_mid, dx[:, j]) if len(t_mid) else np.nan
    return out


def plot_run(
    run: RunData,
    out_dir: str | Path,
    units: Sequence[str] | None = None,
    tool_point: ToolPointFn | None = None,
    max_gap: float = DEFAULT_MAX_GAP,
) -> list[Path]:
    """Write the figures of :mod:`kbcrane_cli.plots` to ``out_dir``; returns the paths written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    units = list(units) if units is not None else [""] * run.n
    names = run.names
    written: list[Path] = []

    fig, axes = _axes(run.n, "Fig 13: position reference")
    for j, ax in enumerate(axes):
        ax.plot(run.sp_t, run.sp_x[:, j], label="x_ref")
        ax.plot(run.state_t, run.state_x[:, j], lw=0.7, alpha=0.7, label="x measured")
        ax.set_ylabel(_label(names[j], units[j], "x"))
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    written.append(_save(fig, out / "fig13_position_reference.png"))

    if len(run.cmd_t):
        fig, axes = _axes(run.n, "Fig 14: valve input")
        for j, ax in enumerate(axes):
            ax.plot(run.cmd_t, run.cmd_u[:, j], lw=0.8, label="u (eq 34, sent)")
            ax.plot(run.cmd_t, run.cmd_u_raw[:, j], lw=0.8, label="u_raw (eq 29)")
            ax.set_ylabel(f"{names[j]} u [-]")
            ax.set_ylim(-1.05, 1.05)
            ax.grid(True, alpha=0.3)
        axes[0].legend(loc="best", fontsize="small")
        axes[-1].set_xlabel("time [s]")
        written.append(_save(fig, out / "fig14_valve_input.png"))

    t_e, e = position_error(run.sp_t, run.sp_x, run.state_t, run.state_x, max_gap)
    fig, axes = _axes(run.n, "Fig 15: position error e = x_ref - x")
    for j, ax in enumerate(axes):
        ax.plot(t_e, e[:, j], lw=0.8)
        ax.set_ylabel(_label(names[j], units[j], "e"))
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    written.append(_save(fig, out / "fig15_position_error.png"))

    v = measured_velocity(run)
    fig, axes = _axes(run.n, "Fig 17: velocity")
    for j, ax in enumerate(axes):
        ax.plot(run.state_t, v[:, j], lw=0.7, label="measured")
        ax.plot(run.sp_t, run.sp_v[:, j], lw=1.0, label="v_ref")
        ax.set_ylabel(_label(names[j], _per_second(units[j]), "v"))
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    written.append(_save(fig, out / "fig17_velocity.png"))

    if tool_point is not None:
        written.append(plot_tool_point(run, out / "tool_point_path.png", tool_point, max_gap))
    if len(run.payload_t):
        written.append(plot_sway(run, out / "payload_sway.png"))
    return written


def plot_sway(run: RunData, path: Path, title: str = "Payload sway (payload_state)") -> Path:
    """The rope's angle from vertical, radial and tangential [deg] over time; the plan's
    moving spans (setpoints with ``moving``) shaded, so sway left at a waypoint shows."""
    fig, axes = _axes(2, title)
    for j, (ax, name) in enumerate(zip(axes, ("radial", "tangential"))):
        ax.plot(run.payload_t, np.degrees(run.payload_x[:, j]), lw=0.8)
        ax.set_ylabel(f"sway {name} [deg]")
        ax.grid(True, alpha=0.3)
        if len(run.sp_t):
            ax.fill_between(run.sp_t, 0, 1, where=run.sp_moving, transform=ax.get_xaxis_transform(),
                            color="0.9", step="post", label="moving")
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def plot_tool_point(run: RunData, path: Path, fn: ToolPointFn, max_gap: float = DEFAULT_MAX_GAP) -> Path:
    """Tool-point path of the reference and of the measurement: side view (radius vs height)
    and, for 3-D output, top view (x vs y)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    meas = apply_tool_point(fn, run.state_x)
    ref_x = reference_at(run.sp_t, run.sp_x, run.state_t, max_gap)
    ok = ~np.isnan(ref_x).any(axis=1)
    ref = apply_tool_point(fn, ref_x[ok]) if ok.any() else np.empty((0, meas.shape[1]))
    three_d = meas.shape[1] == 3
    fig, axes = plt.subplots(1, 2 if three_d else 1, figsize=(11 if three_d else 6, 5), squeeze=False)
    fig.suptitle("Tool-point path (forward kinematics of the actuator positions)")

    def side(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (np.hypot(p[:, 0], p[:, 1]), p[:, 2]) if three_d else (p[:, 0], p[:, 1])

    ax = axes[0][0]
    if len(ref):
        ax.plot(*side(ref), label="reference")
    ax.plot(*side(meas), lw=0.8, label="measured")
    ax.set_xlabel("radius [m]")
    ax.set_ylabel("height [m]")
    ax.set_title("side view")
    ax.axis("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    if three_d:
        ax = axes[0][1]
        if len(ref):
            ax.plot(ref[:, 0], ref[:, 1], label="reference")
        ax.plot(meas[:, 0], meas[:, 1], lw=0.8, label="measured")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title("top view")
        ax.axis("equal")
        ax.grid(True, alpha=0.3)
    return _save(fig, path)

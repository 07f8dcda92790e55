"""Run summary per actuator: tracking error, valve input and its smoothness (numpy only).

The figures of merit of the paper's tests: position error e = x_ref - x (Figs 15 and 18; its
RMS is the first term of the objective function, eq 30), valve input u (Figs 14 and 16,
peak about u_threshold = 0.8), the time derivative of the control signal (the second term of
eq 30, RMS(du/dt)), and the duration of the run. Shared by ``kbcrane plot``, the demo, the
end-to-end tests and the tuner, so every one of them computes these numbers the same way.

Inputs are plain arrays: times [s] (any common origin, increasing), and per-sample values with
one column per actuator in the configured order (positions [rad or m], valve inputs -1..1).
Imports neither rclpy nor messages.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

#: Largest gap [s] between two setpoints across which the reference is interpolated; across a
#: longer gap (a publisher that only streams while moving, or lost samples) the earlier setpoint
#: is held, as the controller holds a stale setpoint.
DEFAULT_MAX_GAP = 0.05


@dataclass(frozen=True)
class ActuatorSummary:
    """Figures of merit of one actuator over the analysis window.

    Units: ``unit`` for errors [rad or m]; valve inputs are dimensionless (-1..1); ``rms_du_dt``
    is in 1/s; ``duration`` in s. NaN where the input data were missing.
    """

    name: str
    unit: str
    max_abs_e: float  #: max |x_ref - x| [unit]
    rms_e: float  #: RMS(x_ref - x) [unit] (eq 30, first term)
    max_abs_u: float  #: max |u|, the valve input sent (after deadband compensation, eq 34)
    max_abs_u_raw: float  #: max |u_raw|, the controller output of eq 29
    rms_du_dt: float  #: RMS(d u_raw / dt) [1/s] (eq 30, second term: the control signal u of eq 29)
    duration: float  #: length of the analysis window [s]
    final_abs_e: float  #: |x_ref - x| at the last matched sample [unit]


@dataclass(frozen=True)
class RunSummary:
    """Per-actuator summaries over one window ``[t_start, t_end]`` [s]."""

    actuators: tuple[ActuatorSummary, ...]
    t_start: float
    t_end: float

    @property
    def duration(self) -> float:
        """Window length [s]."""
        return self.t_end - self.t_start

    def to_dict(self) -> dict:
        """JSON-ready dict (NaN becomes None)."""

        def clean(v: object) -> object:
            return None if isinstance(v, float) and not math.isfinite(v) else v

        return {
            "t_start": self.t_start,
            "t_end": self.t_end,
            "duration": self.duration,
            "actuators": [{k: clean(v) for k, v in asdict(a).items()} for a in self.actuators],
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    def to_markdown(self) -> str:
        """The summary table (one row per actuator), GitHub Markdown."""
        head = (
            "| actuator | max abs e | RMS e | final abs e | max abs u | max abs u_raw | RMS du/dt [1/s] | duration [s] |\n"
            "|---|---|---|---|---|---|---|---|\n"
        )
        rows = []
        for a in self.actuators:
            unit = f" {a.unit}" if a.unit else ""
            rows.append(
                f"| {a.name} | {_fmt(a.max_abs_e)}{unit} | {_fmt(a.rms_e)}{unit} | {_fmt(a.final_abs_e)}{unit}"
                f" | {_fmt(a.max_abs_u, 3)} | {_fmt(a.max_abs_u_raw, 3)} | {_fmt(a.rms_du_dt, 3)} | {_fmt(a.duration, 2)} |"
            )
        return head + "\n".join(rows) + "\n"


def _fmt(v: float, digits: int = 4) -> str:
    if not math.isfinite(v):
        return "n/a"
    return f"{v:.{digits}g}" if abs(v) < 1e-3 and v != 0 else f"{v:.{digits}f}"


def rms(x: np.ndarray) -> np.ndarray:
    """Root mean square along axis 0 (NaN for no samples)."""
    x = np.asarray(x, dtype=float)
    if x.shape[0] == 0:
        return np.full(x.shape[1:], np.nan)
    return np.sqrt(np.mean(x * x, axis=0))


def max_abs(x: np.ndarray) -> np.ndarray:
    """max |x| along axis 0 (NaN for no samples)."""
    x = np.asarray(x, dtype=float)
    if x.shape[0] == 0:
        return np.full(x.shape[1:], np.nan)
    return np.max(np.abs(x), axis=0)


def rate(t: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Finite-difference derivative du/dt between consecutive samples.

    :param t: times [s], shape (N,), non-decreasing; samples with equal times are dropped.
    :param u: values, shape (N, n).
    :returns: ``(t_mid, du_dt)``: midpoints [s] (N-1,) and derivatives [1/s] (N-1, n).
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float).reshape(len(t), -1)
    dt = np.diff(t)
    keep = dt > 0
    du = np.diff(u, axis=0)[keep]
    return (t[:-1][keep] + dt[keep] / 2), du / dt[keep][:, None]


def valve_entries_per_segment(t: np.ndarray, u: np.ndarray, edges: np.ndarray,
                              open_at: float = 0.1, closed_below: float = 0.05) -> np.ndarray:
    """Valve chatter (issue #17): entries of each valve into open (|u| >= ``open_at``) after being
    closed (|u| < ``closed_below``), counted per segment; a valve that opens once and closes once
    counts 1. A segment runs from ``edges[k]`` to ``edges[k + 1]`` (the last to the end).

    :param t: sample times (T,) [s]; :param u: valve inputs (T, N); :param edges: segment start
        times (S + 1,) [s].
    :returns: (S, N) counts.
    """
    seg = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(edges) - 2)
    out = np.zeros((len(edges) - 1, u.shape[1]), dtype=int)
    for i in range(u.shape[1]):
        closed = True
        for s, v in zip(seg, np.abs(u[:, i])):
            if closed and v >= open_at:
                out[s, i] += 1
                closed = False
            elif not closed and v < closed_below:
                closed = True
    return out


def sway_figures(t: np.ndarray, angle: np.ndarray, rate: np.ndarray, arrivals: Sequence[float],
                 end: float, period: float) -> tuple[float, float]:
    """Issue #18's two figures of a payload on a rope: the worst sway amplitude at the waypoints
    and the worst swing after the goal [rad].

    The amplitude is sqrt(|phi|^2 + |phi'|^2 / omega_p^2) (radial and tangential together; the
    swing's peak angle for a free small-angle pendulum, omega_p = 2 pi / ``period``), taken at
    the first sample at or after each instant the plan reaches a waypoint; after the goal, the
    largest |angle| of either direction from ``end`` on.

    :param t: sample times (T,) [s]; :param angle: rope angles (T, 2) [rad]; :param rate: their
        rates (T, 2) [rad/s]; :param arrivals: the waypoints' arrival times [s] (the plan's
        cumulative segment times after its start); :param end: the plan's end [s];
        :param period: the pendulum period [s].
    """
    omega = 2.0 * math.pi / period
    amp = np.sqrt((angle**2).sum(axis=1) + (rate**2).sum(axis=1) / omega**2)
    idx = np.clip(np.searchsorted(t, np.asarray(arrivals, dtype=float)), 0, t.size - 1)
    after = t >= end
    return float(amp[idx].max()), float(np.abs(angle[after]).max()) if after.any() else 0.0


def reference_at(t_ref: np.ndarray, x_ref: np.ndarray, t: np.ndarray, max_gap: float = DEFAULT_MAX_GAP) -> np.ndarray:
    """Position reference at the times ``t``: linear between setpoints at most ``max_gap`` apart,
    otherwise the earlier setpoint held; NaN before the first setpoint; held after the last.

    :param t_ref: setpoint times [s] (M,), increasing. :param x_ref: (M, n).
    :param t: query times [s] (N,).
    :returns: (N, n).
    """
    t_ref = np.asarray(t_ref, dtype=float)
    x_ref = np.asarray(x_ref, dtype=float).reshape(len(t_ref), -1)
    t = np.asarray(t, dtype=float)
    out = np.full((len(t), x_ref.shape[1]), np.nan)
    if len(t_ref) == 0:
        return out
    k = np.searchsorted(t_ref, t, side="right") - 1  # last setpoint at or before t
    valid = k >= 0
    kv = k[valid]
    held = x_ref[kv]
    nxt = np.minimum(kv + 1, len(t_ref) - 1)
    gap = t_ref[nxt] - t_ref[kv]
    interp = (nxt > kv) & (gap <= max_gap) & (gap > 0)
    frac = np.where(interp, (t[valid] - t_ref[kv]) / np.where(gap > 0, gap, 1.0), 0.0)
    out[valid] = held + frac[:, None] * (x_ref[nxt] - held)
    return out


def position_error(
    t_ref: np.ndarray,
    x_ref: np.ndarray,
    t_meas: np.ndarray,
    x_meas: np.ndarray,
    max_gap: float = DEFAULT_MAX_GAP,
) -> tuple[np.ndarray, np.ndarray]:
    """e = x_ref - x at the measurement times (Figs 15 and 18), where a reference exists.

    :returns: ``(t, e)``: the measurement times [s] at or after the first setpoint, and the
        error there, shape (N, n) [rad or m].
    """
    t_meas = np.asarray(t_meas, dtype=float)
    x_meas = np.asarray(x_meas, dtype=float).reshape(len(t_meas), -1)
    ref = reference_at(t_ref, x_ref, t_meas, max_gap)
    ok = ~np.isnan(ref).any(axis=1)
    return t_meas[ok], ref[ok] - x_meas[ok]


def moving_window(t_setpoint: np.ndarray, moving: np.ndarray, settle: float = 1.0) -> tuple[float, float] | None:
    """Window from the first to the last setpoint flagged ``moving``, plus ``settle`` seconds
    (so the final approach and the error at rest are in); None when nothing moved."""
    t_setpoint = np.asarray(t_setpoint, dtype=float)
    idx = np.flatnonzero(np.asarray(moving, dtype=bool))
    if len(idx) == 0:
        return None
    return float(t_setpoint[idx[0]]), float(t_setpoint[idx[-1]] + settle)


def _in(t: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    return (t >= window[0]) & (t <= window[1])


def summarize(
    names: Sequence[str],
    t_setpoint: np.ndarray,
    x_setpoint: np.ndarray,
    t_state: np.ndarray,
    x_state: np.ndarray,
    t_command: np.ndarray | None = None,
    u: np.ndarray | None = None,
    u_raw: np.ndarray | None = None,
    units: Sequence[str] | None = None,
    window: tuple[float, float] | None = None,
    max_gap: float = DEFAULT_MAX_GAP,
) -> RunSummary:
    """Summarize a run per actuator.

    :param names: actuator names (n).
    :param t_setpoint: setpoint times [s] (M,); ``x_setpoint`` the references (M, n) [rad or m].
    :param t_state: measurement times [s] (N,); ``x_state`` the measured positions (N, n).
    :param t_command: valve command times [s] (K,); ``u`` (eq 34 output) and ``u_raw``
        (eq 29 output), each (K, n) -1..1. Missing -> NaN in the results.
    :param units: per actuator unit labels.
    :param window: ``(t_start, t_end)`` [s] to analyse; default: the span of the
        measurements that have a reference (every sample in it counts).
    :param max_gap: see :func:`reference_at`.
    :returns: one :class:`ActuatorSummary` per actuator. ``rms_du_dt`` uses ``u_raw``
        (eq 30's u is the controller output), or ``u`` when ``u_raw`` is not given.
    """
    n = len(names)
    units = list(units) if units is not None else [""] * n
    t_e, e = position_error(t_setpoint, x_setpoint, t_state, x_state, max_gap)
    if window is None:
        window = (float(t_e[0]), float(t_e[-1])) if len(t_e) else (math.nan, math.nan)
    sel = _in(t_e, window)
    e_w = e[sel].reshape(-1, n)
    nan = np.full(n, np.nan)
    max_u = max_u_raw = rms_du = nan
    if t_command is not None and len(t_command) > 0:
        t_c = np.asarray(t_command, dtype=float)
        sel_c = _in(t_c, window)
        if u is not None:
            max_u = max_abs(np.asarray(u, dtype=float).reshape(len(t_c), -1)[sel_c])
        if u_raw is not None:
            max_u_raw = max_abs(np.asarray(u_raw, dtype=float).reshape(len(t_c), -1)[sel_c])
        signal = u_raw if u_raw is not None else u
        if signal is not None and sel_c.sum() >= 2:
            _, du_dt = rate(t_c[sel_c], np.asarray(signal, dtype=float).reshape(len(t_c), -1)[sel_c])
            rms_du = rms(du_dt)
    max_e, rms_e = max_abs(e_w), rms(e_w)
    final_e = np.abs(e_w[-1]) if len(e_w) else nan
    duration = window[1] - window[0]
    actuators = tuple(
        ActuatorSummary(
            name=str(names[i]),
            unit=str(units[i]),
            max_abs_e=float(max_e[i]),
            rms_e=float(rms_e[i]),
            max_abs_u=float(max_u[i]),
            max_abs_u_raw=float(max_u_raw[i]),
            rms_du_dt=float(rms_du[i]),
            duration=float(duration),
            final_abs_e=float(final_e[i]),
        )
        for i in range(n)
    )
    return RunSummary(actuators, float(window[0]), float(window[1]))

"""Experiment design and its runner: what ``kbcrane identify`` does to each actuator.

Per actuator (the others held neutral), from motion alone:

1. **noise**: every valve neutral for ``noise_time``; position std about the trend.
2. **velocity curve**, per direction: held openings ``u = u_db + (1 - u_db) f`` for the fractions
   ``f`` of :attr:`IdentifyConfig.fractions` (``u_db`` the file's deadband, eq 34), lowest
   first, out and in alternately; each held ``settle`` then ``window`` seconds, the steady
   velocity the slope over the window. Fitted ``v = g (u - u_db)``
   (:func:`~kbcrane_commissioning.estimators.fit_deadband`): the deadband edge is the zero
   crossing; the top speed is the velocity measured at full opening (Table 2's definition), or
   ``g (1 - u_db)`` when ``--speed-cap`` keeps the valve below it.
3. **spring-back**, per direction: a creep just past the fitted edge (``creep_fraction`` of the
   opening, ``creep_run`` seconds), valve neutral, record ``creep_record``; the spring-back is
   how far the actuator then moves back against the motion [rad, m]. A boom lowered through its
   counterbalance valve rises when the valve closes (the pilot line vents and the piston side's
   oil expands, eqs 4-5 and 10-13): the controller option ``rebound_in`` (``rebound_out``) of
   ``beyond_paper.yaml`` aims past it at rest (kbcrane_control.rest_target). At a creep the
   actuator coasts little, so the figure is the spring-back the controller meets at a stop.
4. **ring-down** at two or more poses (:attr:`IdentifyConfig.ring_poses`) in both directions:
   run at ``ring_fraction`` through the pose, valve to neutral, record ``ring_time``; fit the
   free response of a second-order mode, under- or overdamped
   (:func:`~kbcrane_commissioning.estimators.fit_ringdown`). Main and knuckle share the arm's
   coupled modes: a fit whose mode carries more of its energy in the other one's oil column
   (:func:`~kbcrane_commissioning.estimators.energy_share` > 0.5, from both cylinders' strokes in
   the mode and the cylinders' hydraulic stiffness ratio) is the other's and is left out. The
   knuckle rings with the main held retracted (:attr:`IdentifyConfig.partner_pose`): the main's
   oil column is shortest there, so the arm's low mode is the knuckle's own rather than the
   main's (the sim's modal sweep: the knuckle's share of it is largest with the main retracted
   and the knuckle near either end). The lowest fitted frequency is the estimate (Table 1's "low
   estimates" feed eq 17's a_max, so the lowest is the safe one).

Safety, checked on every sample while commanding (:class:`Identifier`): the commanded actuator
stops (neutral) before its predicted position passes the file's position limits minus
``margin``; any actuator outside the limits, a speed above ``overspeed`` times the file's
expected one, or no fresh sample (:class:`~kbcrane_commissioning.plant_io.StaleState`) aborts
the run with every valve neutral. The caller sends neutral on every exit (the command line:
``finally`` and signals). Imports neither rclpy nor messages.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kbcrane_base.limits import ActuatorLimits
from kbcrane_base.param_values import ConfigError

from .estimators import (
    LineFit,
    RingFit,
    energy_share,
    fit_deadband,
    fit_ringdown,
    free_response_start,
    mode_share,
    noise_std,
    slope,
)
from .plant_io import PlantFault, PlantIO

#: Actuators that share the arm's coupled modes (main and knuckle; the slew is decoupled): a
#: ring-down of one whose fitted mode moves the other more is the other's mode (not reported).
COUPLED = {"main": "knuckle", "knuckle": "main"}


class IdentifyAborted(PlantFault):
    """An experiment stopped for safety (the message says why); every valve is neutral."""


class Interrupted(RuntimeError):
    """The interrupt event was set (Ctrl-C / SIGTERM)."""


@dataclass(frozen=True)
class IdentifyConfig:
    """What the experiments need from the crane file, and the experiment's own settings.

    Per-actuator tuples in actuator order; positions [rad, m], speeds per second.
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    position_min: tuple[float, ...]
    position_max: tuple[float, ...]
    v_max_out: tuple[float, ...]  #: the file's Table 2 speeds (expected; safety checks)
    v_max_in: tuple[float, ...]
    deadband_out: tuple[float, ...]  #: the file's eq 34 u+ (where the experiment starts)
    deadband_in: tuple[float, ...]  #: the file's u- (< 0)
    omega_n: tuple[float, ...]  #: the file's Table 1 values (for the report's comparison)
    axes: tuple[int, ...]  #: actuators to identify, in order
    margin: tuple[float, ...]  #: keep this far inside the position limits [rad, m]
    speed_cap: float = 1.0  #: largest |u| commanded (1 = full opening)
    fractions: tuple[float, ...] = (0.25, 0.4, 0.6, 0.8, 1.0)
    settle: tuple[float, ...] = (3.0, 1.5, 1.5)  #: per actuator [s]: spool, acceleration, CB pilot
    window: tuple[float, ...] = (4.0, 2.0, 2.0)  #: per actuator [s] (slew: stick-slip averaged)
    noise_time: float = 1.0
    ring_fraction: float = 0.8
    creep_fraction: float = 0.05  #: opening past the fitted edge for the spring-back [-]
    creep_run: float = 2.0  #: creep before the stop [s]
    creep_record: float = 1.5  #: record after the stop [s]
    ring_run: tuple[float, ...] = (3.0, 1.2, 1.2)  #: run before the stop [s]
    ring_time: tuple[float, ...] = (5.0, 3.0, 3.0)  #: record after the stop [s]
    #: stop poses per actuator as fractions of its guarded range (the knuckle near its ends,
    #: where its share of the low mode is largest)
    ring_poses: tuple[tuple[float, ...], ...] = ((0.3, 0.7), (0.3, 0.7), (0.1, 0.9))
    #: per actuator: where its coupled partner (:data:`COUPLED`) is held during its ring-downs, a
    #: fraction of the partner's guarded range (None: where it is). The main retracted for the
    #: knuckle.
    partner_pose: tuple[float | None, ...] = (None, None, 0.0)
    #: cylinder geometry for the hydraulic stiffness ratio of coupled actuators
    #: (:meth:`stiffness`): the crane file's areas (``/**``) and the sim section's chamber
    #: volumes, stroke ends and counterbalance sides; None: not in the file (stroke ratio alone)
    geometry: Mapping[str, tuple[float, ...]] | None = None
    overspeed: float = 2.0  #: abort above this times the expected speed (+15 % of top speed), over 0.1 s
    #: (the slew's stick-slip through its counterbalance valves peaks near twice its mean speed)
    brake_time: float = 0.25  #: stop this long before the guard at the current speed [s]
    rest_time: float = 0.5  #: neutral between runs [s]

    @property
    def n(self) -> int:
        return len(self.names)

    def partner(self, i: int) -> int | None:
        """The coupled actuator held at :attr:`partner_pose` during ``i``'s ring-downs, or None."""
        other = COUPLED.get(self.names[i])
        if other not in self.names or i >= len(self.partner_pose) or self.partner_pose[i] is None:
            return None
        return self.names.index(other)

    def guard(self, i: int) -> tuple[float, float]:
        """The allowed range of actuator ``i``: position limits minus the margin."""
        return self.position_min[i] + self.margin[i], self.position_max[i] - self.margin[i]

    def validate(self) -> str | None:
        if not self.axes:
            return "no axes to identify"
        if not 0.1 <= self.speed_cap <= 1.0:
            return f"--speed-cap must be in [0.1, 1], got {self.speed_cap}"
        for i in self.axes:
            lo, hi = self.guard(i)
            if not self.margin[i] >= 0 or hi - lo <= 0:
                return f"margin of '{self.names[i]}' ({self.margin[i]}) leaves no range inside its limits"
            if not (0 <= self.deadband_out[i] < 1 and -1 < self.deadband_in[i] <= 0):
                return f"deadbands of '{self.names[i]}' out of range"
        for i in self.axes:
            poses = self.ring_poses[i] if i < len(self.ring_poses) else ()
            if len(poses) < 2 or any(not 0 <= p <= 1 for p in poses):
                return f"ring-downs of '{self.names[i]}' need two or more poses in [0, 1]"
        if any(not 0 < f <= 1 for f in self.fractions) or len(self.fractions) < 2:
            return "fractions must be two or more values in (0, 1]"
        return None

    def stiffness(self, x: Sequence[float]) -> NDArray[np.float64] | None:
        """Hydraulic spring rate per actuator with the valves closed, over the oil's bulk
        modulus (which cancels in a ratio) [m^4/m^3]: ``sum A^2 / V`` over the chambers a
        counterbalance valve traps (eqs 4-6; kbcrane_sim.mechanics.hydraulic_stiffness).
        None without the geometry."""
        g = self.geometry
        if g is None:
            return None
        xa = np.asarray(x, dtype=float)
        va = np.asarray(g["dead_volume_a"]) + np.asarray(g["area_out"]) * (xa - np.asarray(g["stop_min"]))
        vb = np.asarray(g["dead_volume_b"]) + np.asarray(g["area_in"]) * (np.asarray(g["stop_max"]) - xa)
        return (np.asarray(g["cb_side_a"], dtype=float) * np.asarray(g["area_out"]) ** 2 / va
                + np.asarray(g["cb_side_b"], dtype=float) * np.asarray(g["area_in"]) ** 2 / vb)

    def u_for(self, i: int, direction: int, fraction: float) -> float:
        """Eq 34 for an opening fraction above the file's deadband, capped at ``speed_cap``."""
        if direction > 0:
            u = self.deadband_out[i] + (1.0 - self.deadband_out[i]) * fraction
        else:
            u = self.deadband_in[i] - (1.0 + self.deadband_in[i]) * fraction
        return float(np.clip(u, -self.speed_cap, self.speed_cap))

    def expected_speed(self, i: int, u: float) -> float:
        """|v| the file predicts at input ``u`` (eq 8 with the file's deadband) [per s]."""
        if u > 0:
            f = max(0.0, (u - self.deadband_out[i]) / (1.0 - self.deadband_out[i]))
            return f * self.v_max_out[i]
        f = max(0.0, (u - self.deadband_in[i]) / (-1.0 - self.deadband_in[i]))
        return f * self.v_max_in[i]

    @classmethod
    def from_params(cls, params: Mapping[str, Any], control: Mapping[str, Any], axes: Sequence[str] | None = None,
                    sim: Mapping[str, Any] | None = None, **settings: Any) -> IdentifyConfig:
        """From the crane file: ``params`` the ``/**`` values (limits, areas), ``control`` the
        controller's section (deadbands), ``sim`` the sim section (cylinder chamber geometry
        for :meth:`stiffness`; optional). ``axes`` by name (default all).

        :raises ConfigError: naming the bad value.
        """
        lim = ActuatorLimits.from_params(params)
        n = lim.n
        names = list(lim.names)
        chosen = list(axes) if axes else names
        unknown = [a for a in chosen if a not in names]
        if unknown:
            raise ConfigError(f"--axes: unknown actuator(s) {unknown}; the file has {names}")
        db_out = tuple(float(v) for v in control.get("deadband_out", [0.0] * n))
        db_in = tuple(float(v) for v in control.get("deadband_in", [0.0] * n))
        if len(db_out) != n or len(db_in) != n:
            raise ConfigError(f"deadband_out / deadband_in need {n} values")
        span = np.asarray(lim.position_max) - np.asarray(lim.position_min)
        margin = settings.pop("margin", None)
        margin_t = tuple(float(m) for m in (margin if margin is not None else 0.05 * span))
        geometry = None
        keys_sim = ("dead_volume_a", "dead_volume_b", "stop_min", "stop_max", "cb_side_a", "cb_side_b")
        if sim is not None and all(k in sim for k in keys_sim) and all(k in params for k in ("area_out", "area_in")):
            geometry = {k: tuple(float(v) for v in sim[k]) for k in keys_sim}
            geometry.update({k: tuple(float(v) for v in params[k]) for k in ("area_out", "area_in")})
            if any(len(v) != n for v in geometry.values()):
                raise ConfigError(f"cylinder geometry ({', '.join(geometry)}) needs {n} values each")
        cfg = cls(
            names=lim.names, units=lim.units, position_min=lim.position_min, position_max=lim.position_max,
            v_max_out=lim.v_max_out, v_max_in=lim.v_max_in, deadband_out=db_out, deadband_in=db_in,
            omega_n=lim.omega_n, axes=tuple(names.index(a) for a in chosen), margin=margin_t, geometry=geometry,
            **settings,
        )
        reason = cfg.validate()
        if reason is not None:
            raise ConfigError(reason)
        return cfg

    @classmethod
    def from_file(cls, path: str | None = None, axes: Sequence[str] | None = None, **settings: Any) -> IdentifyConfig:
        """From a crane parameters file (default the installed crane file): its ``/**``, control
        and sim sections (:meth:`from_params`).

        :raises ConfigError: naming the bad value; ParamsFileError: the file.
        """
        from kbcrane_base.params_file import load_node_params

        return cls.from_params(load_node_params("kbcrane_identify", path), load_node_params("kbcrane_control_node", path),
                               axes, sim=load_node_params("kbcrane_sim_node", path), **settings)


# ---------------------------------------------------------------- plan (for --dry-run)
@dataclass(frozen=True)
class PlannedMotion:
    """One planned motion of the experiment (what ``--dry-run`` prints)."""

    axis: str
    kind: str  #: noise, velocity, ring
    u: float
    duration: float  #: [s] of commanded motion / recording
    travel: float  #: expected travel [rad, m]
    note: str = ""


def plan_motions(cfg: IdentifyConfig) -> list[PlannedMotion]:
    """The motions the experiment will make, with the file's expected speeds (repositioning
    moves at half opening come on top; the runner inserts them where room runs short)."""
    out: list[PlannedMotion] = []
    for i in cfg.axes:
        name = cfg.names[i]
        out.append(PlannedMotion(name, "noise", 0.0, cfg.noise_time, 0.0, "all valves neutral"))
        for f in cfg.fractions:
            for d in (1, -1):
                u = cfg.u_for(i, d, f)
                t = cfg.settle[i] + cfg.window[i]
                out.append(PlannedMotion(name, "velocity", u, t, d * cfg.expected_speed(i, u) * t,
                                         f"settle {cfg.settle[i]:g} s, window {cfg.window[i]:g} s"))
        for d in (1, -1):
            u = cfg.u_for(i, d, cfg.creep_fraction)
            out.append(PlannedMotion(name, "spring-back", u, cfg.creep_run + cfg.creep_record,
                                     d * cfg.expected_speed(i, u) * cfg.creep_run,
                                     f"creep {cfg.creep_run:g} s just past the fitted edge, record {cfg.creep_record:g} s"))
        lo, hi = cfg.guard(i)
        partner = cfg.partner(i)
        if partner is not None:
            plo, phi = cfg.guard(partner)
            out.append(PlannedMotion(cfg.names[partner], "position", 0.0, 0.0, 0.0,
                                     f"held at {plo + cfg.partner_pose[i] * (phi - plo):.3f} during {name}'s ring-downs"))
        for p in cfg.ring_poses[i]:
            for d in (1, -1):
                u = cfg.u_for(i, d, cfg.ring_fraction)
                out.append(PlannedMotion(name, "ring", u, cfg.ring_run[i] + cfg.ring_time[i],
                                         d * cfg.expected_speed(i, u) * cfg.ring_run[i],
                                         f"stop at {lo + p * (hi - lo):.3f}, record {cfg.ring_time[i]:g} s"))
    return out


def planned_time(cfg: IdentifyConfig) -> float:
    """Plant time of the planned motions plus the rests between them [s] (no repositioning)."""
    motions = plan_motions(cfg)
    return sum(m.duration + cfg.rest_time for m in motions)


# ---------------------------------------------------------------- results
@dataclass
class DirectionResult:
    """One direction of one actuator: the velocity curve and what was fitted to it."""

    direction: int  #: +1 out, -1 in
    u: list[float] = field(default_factory=list)
    v: list[float] = field(default_factory=list)
    fit: LineFit | None = None
    top_speed: float = math.nan  #: at full opening [per s] (a speed, > 0)
    top_speed_measured: bool = False  #: False: extrapolated along the fit (speed cap < 1)
    reason: str = ""
    #: how far the actuator moved back against this direction after its valve closed from a
    #: creep [rad, m] (> 0: back; the controller's rebound_in / rebound_out); NaN: not measured
    spring_back: float = math.nan
    spring_back_reason: str = ""

    @property
    def edge(self) -> float:
        return self.fit.edge if self.fit is not None else math.nan


@dataclass
class RingRecord:
    """One ring-down: the record after the valve stop and its fit."""

    pose: float
    direction: int
    t: NDArray[np.float64]
    x: NDArray[np.float64]
    t_stop: float
    start: int  #: index where the fitted free response begins
    fit: RingFit
    position: tuple[float, ...] = ()  #: every actuator's position where the record ends
    energy_share: float = math.nan  #: the coupled actuator's share of the mode (> 0.5: its mode)


@dataclass
class AxisResult:
    """Everything measured on one actuator."""

    index: int
    name: str
    unit: str
    noise: float = math.nan
    out: DirectionResult = field(default_factory=lambda: DirectionResult(1))
    inward: DirectionResult = field(default_factory=lambda: DirectionResult(-1))
    rings: list[RingRecord] = field(default_factory=list)

    @property
    def omega_n(self) -> float:
        """Lowest fitted natural frequency over the ring-downs [rad/s]; NaN when none fitted."""
        ws = [r.fit.omega_n for r in self.rings if r.fit.ok]
        return min(ws) if ws else math.nan


@dataclass
class IdentifyResult:
    config: IdentifyConfig
    axes: dict[str, AxisResult] = field(default_factory=dict)
    plant_time: float = 0.0  #: [s] from the first to the last sample


# ---------------------------------------------------------------- runner
class Identifier:
    """Runs the experiments on a :class:`~kbcrane_commissioning.plant_io.PlantIO`.

    :param progress: called with one line per step (the command line prints it).
    :param interrupt: set it to stop (Ctrl-C): :class:`Interrupted` from the next sample on.
    """

    def __init__(self, io: PlantIO, cfg: IdentifyConfig, progress: Callable[[str], None] | None = None,
                 interrupt: threading.Event | None = None) -> None:
        reason = cfg.validate()
        if reason is not None:
            raise ConfigError(reason)
        self.io = io
        self.cfg = cfg
        self.progress = progress or (lambda _s: None)
        self.interrupt = interrupt or threading.Event()
        self._zero = np.zeros(cfg.n)
        self._recent: deque[tuple[float, NDArray[np.float64]]] = deque(maxlen=101)  # 0.1 s at 1 kHz
        self._t_first: float | None = None
        self._t_last = 0.0
        self.x = np.full(cfg.n, math.nan)  #: newest measured position

    # -- primitives
    def _sample(self) -> tuple[float, NDArray[np.float64]]:
        if self.interrupt.is_set():
            raise Interrupted("interrupted")
        s = self.io.read()
        x = np.asarray(s.position, dtype=float)
        if x.shape != (self.cfg.n,) or not np.all(np.isfinite(x)):
            raise IdentifyAborted(f"bad actuator_state: {x!r}")
        if self._t_first is None:
            self._t_first = s.t
        self._t_last = s.t
        self._recent.append((s.t, x))
        self.x = x
        lo = np.asarray(self.cfg.position_min)
        hi = np.asarray(self.cfg.position_max)
        out = np.nonzero((x < lo) | (x > hi))[0]
        if out.size:
            j = int(out[0])
            raise IdentifyAborted(f"{self.cfg.names[j]} at {x[j]:.4f} is outside its position limits "
                                  f"[{lo[j]}, {hi[j]}]")
        return s.t, x

    def _velocity(self) -> NDArray[np.float64]:
        if len(self._recent) < 2:
            return np.zeros(self.cfg.n)
        (t0, x0), (t1, x1) = self._recent[0], self._recent[-1]
        return (x1 - x0) / (t1 - t0) if t1 > t0 else np.zeros(self.cfg.n)

    def hold(self, i: int, u_i: float, duration: float, stop_at: float | None = None
             ) -> tuple[NDArray[np.float64], NDArray[np.float64], str]:
        """Hold input ``u_i`` on actuator ``i`` (every other valve neutral) for ``duration``.

        Stops early (neutral) before the guard, or once the predicted position passes
        ``stop_at``. :returns: times, positions of ``i`` and why it ended ("time", "guard",
        "target"). The valve is neutral when it returns.
        """
        cfg = self.cfg
        u = self._zero.copy()
        u[i] = u_i
        lo, hi = cfg.guard(i)
        v_exp = cfg.expected_speed(i, u_i) if u_i != 0 else 0.0
        v_top = cfg.v_max_out[i] if u_i >= 0 else cfg.v_max_in[i]
        v_limit = cfg.overspeed * v_exp + 0.15 * v_top
        ts: list[float] = []
        xs: list[float] = []
        why = "time"
        t_start: float | None = None
        try:
            while True:
                self.io.command(u)
                t, x = self._sample()
                t_start = t if t_start is None else t_start
                ts.append(t)
                xs.append(float(x[i]))
                if u_i != 0:
                    v = self._velocity()
                    if abs(v[i]) > v_limit and len(self._recent) == self._recent.maxlen:
                        raise IdentifyAborted(
                            f"{cfg.names[i]} moves at {v[i]:+.4f} /s, above {v_limit:.4f} (the file expects "
                            f"{v_exp:.4f} at u = {u_i:+.3f}): wrong sign or runaway")
                    # A quarter of top speed the wrong way, once the spool has opened and a swing
                    # left from the last stop has turned (3 / omega_n of the file's Table 1).
                    if v[i] * u_i < 0 and abs(v[i]) > 0.25 * v_top and t - t_start > max(0.3, 3.0 / cfg.omega_n[i]):
                        raise IdentifyAborted(f"{cfg.names[i]} moves at {v[i]:+.4f} /s against u = {u_i:+.3f}: "
                                              "wrong valve sign or a load running away")
                    ahead = x[i] + v[i] * cfg.brake_time
                    if (u_i > 0 and ahead >= hi) or (u_i < 0 and ahead <= lo):
                        why = "guard"
                        break
                    if not lo - cfg.margin[i] / 2 <= ahead <= hi + cfg.margin[i] / 2:
                        raise IdentifyAborted(f"{cfg.names[i]} heads for {ahead:.4f}, outside [{lo:.4f}, {hi:.4f}]")
                    if stop_at is not None and ((u_i > 0 and ahead >= stop_at) or (u_i < 0 and ahead <= stop_at)):
                        why = "target"
                        break
                if t - t_start >= duration:
                    break
        finally:
            self.io.command(self._zero)
        return np.asarray(ts), np.asarray(xs), why

    def _catch_up(self) -> None:
        """After a fit (valves neutral, up to a second of computing): forget the samples that
        queued meanwhile, so the next motion starts from where the actuator is now, not from a
        backlog (a plant that queues them has ``drain``; the sim core steps on demand)."""
        drain = getattr(self.io, "drain", None)
        if callable(drain):
            drain()
        self._recent.clear()

    def rest(self, duration: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Every valve neutral for ``duration`` [s]: times and all positions (K, N)."""
        ts, xs = [], []
        t_start = None
        while True:
            self.io.command(self._zero)
            t, x = self._sample()
            t_start = t if t_start is None else t_start
            ts.append(t)
            xs.append(x.copy())
            if t - t_start >= duration:
                return np.asarray(ts), np.asarray(xs)

    def move_to(self, i: int, target: float) -> None:
        """Bring actuator ``i`` near ``target`` (within the guard) at half opening; then rest."""
        cfg = self.cfg
        lo, hi = cfg.guard(i)
        target = float(np.clip(target, lo, hi))
        if not math.isfinite(self.x[i]):
            self.rest(0.05)
        dist = target - self.x[i]
        tol = 0.02 * (hi - lo)
        if abs(dist) <= tol:
            return
        d = 1 if dist > 0 else -1
        u = cfg.u_for(i, d, 0.5)
        v = cfg.expected_speed(i, u)
        limit = 3.0 * abs(dist) / max(v, 1e-9) + 3.0
        _, _, why = self.hold(i, u, limit, stop_at=target)
        self.rest(cfg.rest_time)
        if why == "time" and abs(target - self.x[i]) > max(tol, 0.5 * abs(dist)):
            raise IdentifyAborted(f"{cfg.names[i]} did not reach {target:.4f} (at {self.x[i]:.4f} after {limit:.1f} s "
                                  f"at u = {u:+.3f}): it does not move as the file expects")

    # -- experiments
    def run(self) -> IdentifyResult:
        """Every experiment on every configured actuator; valves neutral at the end."""
        cfg = self.cfg
        result = IdentifyResult(cfg)
        self.rest(0.1)
        for i in cfg.axes:
            ax = AxisResult(i, cfg.names[i], cfg.units[i])
            result.axes[ax.name] = ax
            self.progress(f"{ax.name}: sensor noise ({cfg.noise_time:g} s neutral)")
            _, xs = self.rest(cfg.noise_time)
            ax.noise = noise_std(xs[:, i])
            self.progress(f"{ax.name}: noise {ax.noise:.3g} {ax.unit}")
            self._velocity_curve(ax)
            self._spring_backs(ax)
            self._ring_downs(ax)
        self.rest(0.1)
        result.plant_time = self._t_last - (self._t_first or self._t_last)
        return result

    def _velocity_curve(self, ax: AxisResult) -> None:
        cfg = self.cfg
        i = ax.index
        lo, hi = cfg.guard(i)
        for f in cfg.fractions:
            for dr in (ax.out, ax.inward):
                d = dr.direction
                u = cfg.u_for(i, d, f)
                v_exp = cfg.expected_speed(i, u)
                run = cfg.settle[i] + cfg.window[i]
                travel = v_exp * (1.3 * run + cfg.brake_time) + 0.02 * (hi - lo)
                room = hi - self.x[i] if d > 0 else self.x[i] - lo
                if room < travel:
                    self.move_to(i, hi - travel if d > 0 else lo + travel)
                ts, xs, _ = self.hold(i, u, run)
                self.rest(cfg.rest_time)
                sel = ts >= ts[0] + cfg.settle[i]
                if sel.sum() < 2 or ts[sel][-1] - ts[sel][0] < 0.5 * cfg.window[i]:
                    self.progress(f"{ax.name}: u = {u:+.3f}: too short a steady window, left out")
                    continue
                v = slope(ts[sel], xs[sel])
                dr.u.append(u)
                dr.v.append(v)
                self.progress(f"{ax.name}: u = {u:+.3f} -> v = {v:+.5f} {ax.unit}/s (file: {d * v_exp:+.5f})")
        for dr in (ax.out, ax.inward):
            self._fit_direction(ax, dr)

    def _fit_direction(self, ax: AxisResult, dr: DirectionResult) -> None:
        cfg = self.cfg
        i = ax.index
        d = dr.direction
        u = np.asarray(dr.u)
        v = np.asarray(dr.v) * d  # speeds, > 0 when moving the commanded way
        moving = v > 5 * ax.noise / max(cfg.window[i], 1e-3)
        try:
            fit = fit_deadband(u[moving] * d, v[moving])
        except ValueError as exc:
            dr.reason = str(exc)
            self.progress(f"{ax.name} {'out' if d > 0 else 'in'}: no fit: {exc}")
            return
        dr.fit = LineFit(edge=d * fit.edge, gain=fit.gain, residual=fit.residual, points=fit.points)
        full = np.isclose(np.abs(u), 1.0)
        if full.any():
            dr.top_speed = float(np.mean(v[full]))
            dr.top_speed_measured = True
        else:
            dr.top_speed = fit.gain * (1.0 - fit.edge)
        self.progress(f"{ax.name} {'out' if d > 0 else 'in'}: deadband {dr.edge:+.3f}, top speed "
                      f"{dr.top_speed:.4f} {ax.unit}/s{'' if dr.top_speed_measured else ' (extrapolated)'}")

    def _spring_backs(self, ax: AxisResult) -> None:
        """Creep just past the fitted edge, valve neutral, and how far the actuator comes back."""
        cfg = self.cfg
        i = ax.index
        lo, hi = cfg.guard(i)
        for dr in (ax.out, ax.inward):
            d = dr.direction
            name = f"{ax.name} {'out' if d > 0 else 'in'}"
            if dr.fit is None:
                dr.spring_back_reason = "no fitted edge to creep past"
                continue
            edge = dr.edge
            u = float(np.clip(edge + d * (1.0 - abs(edge)) * cfg.creep_fraction, -cfg.speed_cap, cfg.speed_cap))
            creep = dr.fit.gain * abs(u - edge)
            travel = creep * 1.5 * cfg.creep_run + 0.02 * (hi - lo)
            room = hi - self.x[i] if d > 0 else self.x[i] - lo
            if room < travel:
                self.move_to(i, hi - travel if d > 0 else lo + travel)
            self.rest(cfg.creep_record)  # the last run's swing dies out before a creep is told from it
            ts, xs, _ = self.hold(i, u, cfg.creep_run)
            x_stop = float(xs[-1])
            _, after = self.rest(cfg.creep_record)
            moved = float(xs[-1] - xs[0])
            if abs(moved) < 10.0 * ax.noise or moved * d <= 0.0:
                dr.spring_back_reason = f"did not creep at u = {u:+.3f} ({moved:+.2g} in {cfg.creep_run:g} s)"
                self.progress(f"{name}: spring-back not measured: {dr.spring_back_reason}")
                continue
            dr.spring_back = float(-d * (after[-1, i] - x_stop))
            self.progress(f"{name}: spring-back {dr.spring_back:+.3g} {ax.unit} after a creep at u = {u:+.3f}")

    def _ring_downs(self, ax: AxisResult) -> None:
        cfg = self.cfg
        i = ax.index
        lo, hi = cfg.guard(i)
        j = cfg.names.index(COUPLED[ax.name]) if COUPLED.get(ax.name) in cfg.names else None
        if j is not None and cfg.geometry is None:
            self.progress(f"{ax.name}: no cylinder geometry in the crane file (sim section): whose coupled mode "
                          "a ring is by the strokes alone (stiffness ratio 1)")
        partner = cfg.partner(i)
        if partner is not None:
            plo, phi = cfg.guard(partner)
            target = plo + cfg.partner_pose[i] * (phi - plo)
            self.progress(f"{ax.name}: {cfg.names[partner]} to {target:.3f} for the ring-downs (its valve closed)")
            self.move_to(partner, target)
        for p in cfg.ring_poses[i]:
            pose = lo + p * (hi - lo)
            for d in (1, -1):
                u = cfg.u_for(i, d, cfg.ring_fraction)
                run_len = cfg.expected_speed(i, u) * cfg.ring_run[i]
                start = float(np.clip(pose - d * run_len, lo, hi))
                self.move_to(i, start)
                ts1, xs1, _ = self.hold(i, u, cfg.ring_run[i] + 2.0, stop_at=pose)
                t_stop = float(ts1[-1])
                ts2, xs2 = self.rest(cfg.ring_time[i])
                t = np.concatenate([ts1, ts2])
                x = np.concatenate([xs1, xs2[:, i]])
                k = free_response_start(t, x, t_stop)
                fit = fit_ringdown(t[k:], x[k:], ax.noise)
                share = math.nan
                if j is not None and fit.ok:
                    kk = max(k, ts1.size)
                    stroke = mode_share(t[kk:], xs2[kk - ts1.size:, j], fit)
                    k_all = cfg.stiffness(xs2[-1])
                    share = energy_share(stroke, 1.0 if k_all is None else float(k_all[j] / k_all[i]))
                    if not share <= 0.5:
                        fit = dataclasses.replace(
                            fit, ok=False, omega_n=math.nan,
                            reason=f"the coupled {cfg.names[j]} mode (omega_n {fit.omega_n:.2f} rad/s, zeta "
                                   f"{fit.zeta:.2f}): {share:.0%} of its energy in {cfg.names[j]}'s oil column "
                                   f"({cfg.names[j]} strokes {stroke:.2f} x as far)")
                ax.rings.append(RingRecord(float(self.x[i]), d, t, x, t_stop, k, fit,
                                           tuple(float(v) for v in xs2[-1]), share))
                self._catch_up()
                what = f"omega_n {fit.omega_n:.2f} rad/s, zeta {fit.zeta:.2f}" if fit.ok else f"no fit: {fit.reason}"
                self.progress(f"{ax.name}: ring-down at {self.x[i]:.3f} ({'out' if d > 0 else 'in'}): {what}")

"""The 1 kHz actuator-space controller: eq 29 + eq 34 behind setpoint extrapolation and watchdogs.

Ruckig-like API: a frozen :class:`ControllerConfig` (``from_params``, ``validate() -> str | None``)
and :meth:`Controller.step` once per cycle, which never raises and returns a :class:`Status`.

Per cycle, for the newest actuator state and setpoint the caller has:

1. Setpoint extrapolation. The latest setpoint (x_sp, v_sp, stamp) is extrapolated to the
   control instant, x_ref = x_sp + v_sp * dt with dt = now - stamp clipped to
   [0, extrapolation_horizon]. Beyond the horizon x_ref stays at x_sp + v_sp * horizon and
   v_ref = 0, so x_ref is continuous and nothing runs away on a late stream.
2. Watchdogs (a small state machine; the states are those of kbcrane_msgs/ValveCommand):

   ========  =====================================================  ===========================
   state     valves                                                 left when
   ========  =====================================================  ===========================
   RUN       eq 29 on the extrapolated setpoint, then eq 34         setpoint older than
                                                                    setpoint_timeout -> HOLD;
                                                                    state stale -> NEUTRAL
   HOLD      P only (eq 29, v_ref = 0) toward the last commanded    fresh setpoint near the
             x_ref (the hold anchor), then eq 34; WARN              anchor or the measured
                                                                    position -> RUN; state
                                                                    stale -> NEUTRAL
   NEUTRAL   exactly 0 on every valve (u and u_raw); ERROR while    fresh state and a fresh
             the state is stale or missing, WARN while waiting      setpoint within
             for a setpoint to resume on                            resume_tolerance of the
                                                                    measured position -> RUN
   ========  =====================================================  ===========================

   The controller starts in NEUTRAL. HOLD is anchored to the last *commanded* setpoint rather
   than to the measured position: hydraulic cylinders track with errors of millimetres, and
   holding where the crane happens to be would bake the tracking error in (ros2_controllers
   PR 2587). NEUTRAL resumes only near the measured position so the valves do not jump.

Times are seconds on one clock chosen by the caller (the node uses a monotonic clock); ages are
measured from ``received`` (when the caller got the sample), extrapolation from ``stamp`` (the
instant the setpoint refers to). Imports neither rclpy nor messages.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kbcrane_base.limits import ActuatorLimits
from kbcrane_base.param_values import ConfigError, number, numbers

from .control_law import control_law, hold_law
from .deadband import U_TILDE, compensate, compensate_beyond, validate_deadband
from .motion_hold import held_adapt_rate, held_input, hold_state, rate_limited
from .rest_target import rest_target
from .sway_feedback import (
    DEFAULT_LIMIT,
    DEFAULT_MAX_ANGLE,
    DEFAULT_TIMEOUT,
    SLEW,
    SwaySample,
    sway_feedback_step,
    validate_sway,
)

#: Node name whose section of the parameters file configures the controller.
NODE_NAME = "kbcrane_control_node"

#: Time base of the acceleration reference a_ref of the acceleration feed-forward [s]: v_ref's
#: difference over this span (the node from its setpoints, the ROS-free loops from the plan).
ACCEL_BASELINE = 0.02

#: The options' defaults (off; the adaptation bound is only used when the rate is on).
_OPTION_DEFAULTS = (("deadband_band", 0.0), ("deadband_adapt_rate", 0.0), ("deadband_adapt_max", 0.05), ("ff_lead", 0.0),
                    ("error_filter", 0.0), ("rebound_in", 0.0), ("rebound_out", 0.0), ("rest_window", 0.0),
                    ("motion_hold", 0.0), ("valve_rate_limit", 0.0), ("motion_hold_retreat", 1.0))

#: Every option beyond the paper at its off value (what the crane file's absent keys give).
OPTIONS_OFF: dict[str, float] = {key: value for key, value in _OPTION_DEFAULTS if key != "deadband_adapt_max"}

#: The options at planned rest (kbcrane_control.rest_target), bounded per actuator by its
#: resume_tolerance: a spring-back or a window that large is a fault, not a setting.
REST_OPTIONS = ("rebound_in", "rebound_out", "rest_window")

#: Largest error_filter [s]: beyond it the filter's lag nears the loop's own time constant.
ERROR_FILTER_MAX = 0.1

#: Largest motion_hold [s]: longer, a valve would stay open long after its reference stood.
MOTION_HOLD_MAX = 5.0

#: Largest motion_hold_retreat [-].
RETREAT_MAX = 20.0

#: Largest valve_rate_limit [1/s] (a spool crosses its whole stroke in 1 ms).
VALVE_RATE_MAX = 1000.0

#: The options beyond the paper (issue 17): parameter name -> description. Absent: off.
OPTION_PARAMS: dict[str, str] = {
    "deadband_band": "beyond the paper: smooth band w of the deadband inverse per actuator [-] (0: eq 34's jump)",
    "deadband_adapt_rate": "beyond the paper: deadband adaptation rate per actuator [1/(rad s), 1/(m s)] (0: off)",
    "deadband_adapt_max": "beyond the paper: bound of the adapted deadband offsets per actuator [-]",
    "ff_lead": "beyond the paper: acceleration feed-forward lead per actuator [s] (0: off)",
    "error_filter": "beyond the paper: time constant of a low-pass on eq 29's position error per actuator [s] (0: off)",
    "rebound_in": "beyond the paper: counterbalance spring-back after a valve closes from moving in, per actuator "
                  "[rad, m]; at planned rest eq 29 aims that far below the reference while the valve is open in (0: off)",
    "rebound_out": "beyond the paper: the same after moving out [rad, m]; eq 29 aims that far above (0: off)",
    "rest_window": "beyond the paper: in-position window at planned rest per actuator [rad, m]; within it the valve "
                   "stays shut (0: off)",
    "motion_hold": "beyond the paper: while the reference moves, the valve stays open in its direction, eq 34's line "
                   "on the adapted edge, never below that edge; once it stands, while the actuator is behind it, at "
                   "most this long [s] (0: off)",
    "valve_rate_limit": "beyond the paper: largest rate of change of the valve input per actuator [1/s] (0: off); "
                        "not in HOLD or NEUTRAL",
    "motion_hold_retreat": "beyond the paper: with motion_hold, the held edge's adaptation this many times faster "
                           "while the actuator is ahead of its reference [-] (1: the same; in [1, 20])",
}


class Status(IntEnum):
    """Controller state; the values are kbcrane_msgs/ValveCommand's STATE_* constants."""

    RUN = 0
    HOLD = 1
    NEUTRAL = 2


class Reason(IntEnum):
    """Why the controller is in its state this cycle."""

    OK = 0  #: RUN on a setpoint within the extrapolation horizon
    EXTRAPOLATION_LIMIT = 1  #: RUN on a setpoint older than the horizon: x_ref held, v_ref = 0
    SETPOINT_STALE = 2  #: HOLD: the setpoint is older than setpoint_timeout
    SETPOINT_FAR = 3  #: HOLD / NEUTRAL: a fresh setpoint is too far away to resume on
    NO_SETPOINT = 4  #: NEUTRAL: no fresh setpoint to resume on
    STATE_STALE = 5  #: NEUTRAL: the actuator state is older than state_timeout
    NO_STATE = 6  #: NEUTRAL: no actuator state yet, or it is invalid (NaN, wrong length)


#: diagnostic_msgs/DiagnosticStatus levels.
LEVEL_OK, LEVEL_WARN, LEVEL_ERROR = 0, 1, 2


def severity(status: Status, reason: Reason) -> int:
    """Diagnostic level of a (status, reason): OK in RUN, ERROR on a state fault, else WARN."""
    if reason in (Reason.STATE_STALE, Reason.NO_STATE):
        return LEVEL_ERROR
    if status == Status.RUN:
        return LEVEL_OK
    return LEVEL_WARN


@dataclass(frozen=True)
class ControllerConfig:
    """Fixed configuration of :class:`Controller`, one value per actuator where a tuple.

    Units: positions [rad] (slew) or [m] (cylinders), times [s].
    """

    names: tuple[str, ...]
    k_p: tuple[float, ...]  #: eq 29 / Table 4 proportional gain [1/rad, 1/m], >= 0
    v_ff_out: tuple[float, ...]  #: eq 29 feed-forward for v_ref > 0: 1 / v_max_out [s/rad, s/m]
    v_ff_in: tuple[float, ...]  #: eq 29 feed-forward for v_ref < 0: 1 / v_max_in [s/rad, s/m]
    deadband_out: tuple[float, ...]  #: eq 34 / Table 5 u+ in [0, 1)
    deadband_in: tuple[float, ...]  #: eq 34 / Table 5 u- in (-1, 0]
    deadband_compensation: tuple[bool, ...]  #: eq 34 on (True) or u passed through (False)
    resume_tolerance: tuple[float, ...]  #: max |x_ref - x| to resume from NEUTRAL [rad, m]
    u_tilde: float = U_TILDE  #: eq 34 small deadband
    extrapolation_horizon: float = 0.005  #: longest setpoint extrapolation [s]
    setpoint_timeout: float = 0.1  #: setpoint older than this: HOLD [s]
    state_timeout: float = 0.02  #: actuator state older than this: NEUTRAL [s]
    # -- options beyond the paper (issue 17); each off at 0, the paper's method the default --
    #: smooth band w of the deadband inverse [-]: for u~ < |u| < w the valve input ramps from 0
    #: to eq 34's line instead of jumping to the deadband edge; <= u~ is eq 34's jump
    deadband_band: tuple[float, ...] = ()
    #: deadband adaptation rate gamma [1/(rad s), 1/(m s)]: the edge in use moves by
    #: gamma * e * dt per cycle (:func:`kbcrane_control.control_step.control_step_beyond`); 0: off
    deadband_adapt_rate: tuple[float, ...] = ()
    #: bound of the adapted edge offsets [-]
    deadband_adapt_max: tuple[float, ...] = ()
    #: acceleration feed-forward lead tau [s]: eq 29's v_ref becomes v_ref + tau * a_ref; 0: off
    ff_lead: tuple[float, ...] = ()
    #: error filter tau [s]: eq 29's P term and the adaptation use a first-order low-pass of
    #: x_ref - x (the sensor noise out of the valve command); 0: off
    error_filter: tuple[float, ...] = ()
    #: counterbalance spring-back moving in / out [rad, m]: at planned rest eq 29 aims that far
    #: past the reference while the valve is open in that direction (kbcrane_control.rest_target)
    rebound_in: tuple[float, ...] = ()
    rebound_out: tuple[float, ...] = ()
    #: in-position window at planned rest [rad, m]: within it the valve stays shut
    rest_window: tuple[float, ...] = ()
    #: hold [s]: while the reference moves, and once it stands while the actuator is behind it
    #: for at most this long, the valve stays open in its direction (kbcrane_control.motion_hold); 0: off
    motion_hold: tuple[float, ...] = ()
    #: largest rate of change of the valve input in RUN [1/s]; 0: off
    valve_rate_limit: tuple[float, ...] = ()
    #: with motion_hold: the held edge's adaptation this many times faster while ahead [-]
    motion_hold_retreat: tuple[float, ...] = ()
    # -- sway feedback (issue 18, kbcrane_control.sway_feedback); off at 0 --
    #: slew velocity reference added per rad of the rope's tangential angle [1/s]
    sway_feedback_gain: float = 0.0
    #: bound of the added slew velocity [rad/s]
    sway_feedback_limit: float = DEFAULT_LIMIT
    #: payload_state older than this: no sway feedback [s]
    sway_timeout: float = DEFAULT_TIMEOUT
    #: a tangential rope angle above this stops the sway feedback until a configuration is set [rad]
    sway_feedback_max_angle: float = DEFAULT_MAX_ANGLE

    def __post_init__(self) -> None:
        # The options default to off for every actuator (an empty tuple: as many zeros as names).
        n = len(self.names)
        for key, default in _OPTION_DEFAULTS:
            if getattr(self, key) == ():
                object.__setattr__(self, key, (default,) * n)

    @property
    def beyond_paper(self) -> bool:
        """True when any option beyond the paper is on."""
        return (any(self.deadband_band) or any(self.deadband_adapt_rate) or any(self.ff_lead) or any(self.error_filter)
                or any(self.rebound_in) or any(self.rebound_out) or any(self.rest_window) or any(self.motion_hold)
                or any(self.valve_rate_limit))

    @property
    def sway_feedback(self) -> bool:
        """True when the sway feedback is on (issue 18)."""
        return self.sway_feedback_gain > 0.0

    @property
    def n(self) -> int:
        """Number of actuators."""
        return len(self.names)

    def validate(self) -> str | None:
        """Return why this configuration is unusable (naming the parameter), or None."""
        n = self.n
        if n == 0:
            return "actuator_names is empty"
        for key in ("k_p", "v_ff_out", "v_ff_in", "deadband_out", "deadband_in",
                    "deadband_compensation", "resume_tolerance", *OPTION_PARAMS):
            if len(getattr(self, key)) != n:
                return f"{key} has {len(getattr(self, key))} values, expected {n} (one per actuator)"
        for name, k in zip(self.names, self.k_p):
            if not (math.isfinite(k) and k >= 0.0):
                return f"k_p of '{name}' must be finite and >= 0, got {k}"
        for key in ("v_ff_out", "v_ff_in", "resume_tolerance"):
            for name, v in zip(self.names, getattr(self, key)):
                if not (math.isfinite(v) and v > 0.0):
                    return f"{key} of '{name}' must be finite and > 0, got {v}"
        if not all(isinstance(b, bool) for b in self.deadband_compensation):
            return f"deadband_compensation must be booleans, got {list(self.deadband_compensation)}"
        reason = validate_deadband(self.deadband_out, self.deadband_in, self.u_tilde)
        if reason is not None:
            return reason
        for key, hi in (("deadband_band", 0.5), ("deadband_adapt_rate", math.inf), ("deadband_adapt_max", 0.3),
                        ("ff_lead", 1.0), ("error_filter", ERROR_FILTER_MAX), ("motion_hold", MOTION_HOLD_MAX),
                        ("valve_rate_limit", VALVE_RATE_MAX), ("motion_hold_retreat", RETREAT_MAX)):
            for name, v in zip(self.names, getattr(self, key)):
                if not (math.isfinite(v) and 0.0 <= v <= hi):
                    return f"{key} of '{name}' must be finite and in [0, {hi}], got {v}"
        for name, v in zip(self.names, self.motion_hold_retreat):
            if not v >= 1.0:
                return f"motion_hold_retreat of '{name}' must be in [1, {RETREAT_MAX}], got {v}"
        for key in REST_OPTIONS:
            for name, v, tol in zip(self.names, getattr(self, key), self.resume_tolerance):
                if not (math.isfinite(v) and 0.0 <= v <= tol):
                    return f"{key} of '{name}' must be finite and in [0, resume_tolerance {tol}], got {v}"
        for name, up, um, m in zip(self.names, self.deadband_out, self.deadband_in, self.deadband_adapt_max):
            if up + m >= 1.0 or um - m <= -1.0:
                return f"deadband_adapt_max of '{name}' lets an adapted edge reach a full valve opening"
        for key in ("setpoint_timeout", "state_timeout"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0.0):
                return f"{key} must be finite and > 0, got {v}"
        h = self.extrapolation_horizon
        if not (math.isfinite(h) and 0.0 <= h <= self.setpoint_timeout):
            return f"extrapolation_horizon must be in [0, setpoint_timeout={self.setpoint_timeout}], got {h}"
        return validate_sway(self.sway_feedback_gain, self.sway_feedback_limit, self.sway_timeout, self.names,
                             self.sway_feedback_max_angle)

    def replace(self, **changes: Any) -> ControllerConfig:
        """A copy with ``changes`` (sequences become tuples); not validated: call validate()."""
        for key, value in changes.items():
            if isinstance(value, (list, np.ndarray)):
                changes[key] = tuple(value.tolist() if isinstance(value, np.ndarray) else value)
        if "names" in changes and len(changes["names"]) != self.n:
            # Options left at their defaults (off) follow the new actuator count.
            for key, default in _OPTION_DEFAULTS:
                if key not in changes and getattr(self, key) == (default,) * self.n:
                    changes[key] = ()
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_params(cls, params: Mapping[str, Any], limits: ActuatorLimits | None = None) -> ControllerConfig:
        """Build from a parameters mapping (``load_node_params(NODE_NAME)`` or the node's).

        v_FF comes from the crane's Table 2 top speeds (``v_max_out`` / ``v_max_in``) through
        ``limits`` (built from the same ``params`` when None), so the path generator and the
        controller share one set of numbers.

        :raises ConfigError: naming the missing or bad parameter.
        """
        if limits is None:
            limits = ActuatorLimits.from_params(params)
        n = limits.n
        comp = params.get("deadband_compensation", [True] * n)
        if isinstance(comp, (str, bytes)) or not isinstance(comp, Sequence) or len(comp) != n \
                or not all(isinstance(b, (bool, np.bool_)) for b in comp):
            raise ConfigError(f"parameter 'deadband_compensation' must be {n} booleans, got {comp!r}")

        def scalar(key: str, default: float) -> float:
            return number(params, key, default)

        cfg = cls(
            names=tuple(limits.names),
            k_p=_floats(params, "k_p", n),
            v_ff_out=tuple(1.0 / v for v in limits.v_max_out),
            v_ff_in=tuple(1.0 / v for v in limits.v_max_in),
            deadband_out=_floats(params, "deadband_out", n),
            deadband_in=_floats(params, "deadband_in", n),
            deadband_compensation=tuple(bool(b) for b in comp),
            resume_tolerance=_floats(params, "resume_tolerance", n),
            u_tilde=scalar("u_tilde", U_TILDE),
            extrapolation_horizon=scalar("extrapolation_horizon", 0.005),
            setpoint_timeout=scalar("setpoint_timeout", 0.1),
            state_timeout=scalar("state_timeout", 0.02),
            sway_feedback_gain=scalar("sway_feedback_gain", 0.0),
            sway_feedback_limit=scalar("sway_feedback_limit", DEFAULT_LIMIT),
            sway_timeout=scalar("sway_timeout", DEFAULT_TIMEOUT),
            sway_feedback_max_angle=scalar("sway_feedback_max_angle", DEFAULT_MAX_ANGLE),
            **{key: _floats(params, key, n) for key in OPTION_PARAMS if key in params},
        )
        reason = cfg.validate()
        if reason is not None:
            raise ConfigError(reason)
        return cfg


def _floats(params: Mapping[str, Any], key: str, n: int) -> tuple[float, ...]:
    """``params[key]`` as n finite floats, or ConfigError naming ``key``."""
    return numbers(params, key, n)


def default_config(path: str | None = None) -> ControllerConfig:
    """The controller configuration of the default crane file (config/hmf2020k4.yaml)."""
    from kbcrane_base.params_file import load_node_params

    return ControllerConfig.from_params(load_node_params(NODE_NAME, path))


@dataclass(slots=True)
class StateSample:
    """Measured actuator positions [rad, m] and when the caller received them [s]."""

    received: float
    position: NDArray[np.float64]


@dataclass(slots=True)
class SetpointSample:
    """A setpoint from the path generator (eqs 27-28).

    ``stamp`` is the instant ``position`` refers to, ``received`` when the caller got it, both
    on the controller's clock [s]. ``stamp`` defaults to ``received`` when NaN.
    """

    received: float
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    stamp: float = math.nan


@dataclass(slots=True)
class ControlOutput:
    """One cycle's result. ``u`` goes to the valves (eq 34); ``u_raw`` is eq 29."""

    u: NDArray[np.float64]
    u_raw: NDArray[np.float64]
    x_ref: NDArray[np.float64]  #: reference used [rad, m]; NaN in NEUTRAL
    v_ref: NDArray[np.float64]  #: velocity reference used (0 in HOLD / NEUTRAL)
    #: e = x_ref - x of eq 29 on the measured position used (before the error filter, the
    #: option error_filter) [rad, m]; NaN in NEUTRAL
    error: NDArray[np.float64]
    status: Status = Status.NEUTRAL
    reason: Reason = Reason.NO_STATE

    @classmethod
    def zeros(cls, n: int) -> ControlOutput:
        """An output for ``n`` actuators, for :meth:`Controller.step`'s ``out``."""
        return cls(np.zeros(n), np.zeros(n), np.full(n, np.nan), np.zeros(n), np.full(n, np.nan))


@dataclass
class WatchdogCounters:
    """Counts since start (for /diagnostics)."""

    state_trips: int = 0  #: RUN/HOLD -> NEUTRAL on a stale or missing state
    setpoint_trips: int = 0  #: RUN -> HOLD on a stale setpoint
    resumes: int = 0  #: NEUTRAL/HOLD -> RUN
    rejected_setpoints: int = 0  #: setpoints with NaN or the wrong length, ignored
    rejected_states: int = 0  #: states with NaN or the wrong length, treated as missing
    config_changes: int = 0  #: configurations applied at runtime
    rejected_sway: int = 0  #: rope angle samples with NaN, ignored
    sway_trips: int = 0  #: sway feedback on -> off in RUN on a stale or missing payload_state
    sway_angle_trips: int = 0  #: sway feedback stopped on a rope angle above sway_feedback_max_angle


class _Arrays:
    """The configuration as numpy arrays, rebuilt once per configuration change."""

    __slots__ = ("adapt", "adapt_max", "band", "beyond", "cfg", "comp", "error_tau", "filtered", "held", "k_p", "lead",
                 "n", "rate", "rest", "slew", "tol", "u_minus", "u_plus", "unfiltered", "v_ff_in", "v_ff_out", "zeros")

    def __init__(self, cfg: ControllerConfig) -> None:
        self.cfg = cfg
        self.n = cfg.n
        self.k_p = np.array(cfg.k_p, dtype=float)
        self.v_ff_out = np.array(cfg.v_ff_out, dtype=float)
        self.v_ff_in = np.array(cfg.v_ff_in, dtype=float)
        self.u_plus = np.array(cfg.deadband_out, dtype=float)
        self.u_minus = np.array(cfg.deadband_in, dtype=float)
        # True when every actuator compensates: compensate() then skips a np.where.
        self.comp: NDArray[np.bool_] | bool = (
            True if all(cfg.deadband_compensation) else np.array(cfg.deadband_compensation, dtype=bool)
        )
        self.zeros = np.zeros(cfg.n)
        self.tol = np.array(cfg.resume_tolerance, dtype=float)
        # The options beyond the paper (issue 17); ``beyond`` False: the paper's eq 29 + eq 34.
        self.beyond = cfg.beyond_paper
        self.band = np.array(cfg.deadband_band, dtype=float)
        self.adapt = np.array(cfg.deadband_adapt_rate, dtype=float)
        self.adapt_max = np.array(cfg.deadband_adapt_max, dtype=float)
        self.lead = np.array(cfg.ff_lead, dtype=float)
        self.error_tau = np.array(cfg.error_filter, dtype=float)
        self.unfiltered = self.error_tau <= 0.0
        self.filtered = not bool(self.unfiltered.all())
        # The options at planned rest: (actuator, rebound_in, rebound_out, window) where any is on.
        self.rest = tuple((i, ri, ro, w) for i, (ri, ro, w) in enumerate(zip(cfg.rebound_in, cfg.rebound_out, cfg.rest_window))
                          if ri or ro or w)
        # The valve held in the direction of motion (where eq 34 is on, as control_step.beyond)
        # and the rate limit: (actuator, hold [s], retreat) and (actuator, rate [1/s]) where on.
        self.held = tuple((i, h, r) for i, (h, r, on) in enumerate(zip(cfg.motion_hold, cfg.motion_hold_retreat,
                                                                         cfg.deadband_compensation))
                          if h > 0.0 and on)
        self.rate = tuple((i, r) for i, r in enumerate(cfg.valve_rate_limit) if r > 0.0)
        # Sway feedback (issue 18): the slew's index.
        self.slew = list(cfg.names).index(SLEW) if SLEW in cfg.names else -1


def _valid(a: Any, n: int) -> bool:
    return isinstance(a, np.ndarray) and a.shape == (n,) and bool(np.isfinite(a).all())


def _near(a: NDArray[np.float64], b: NDArray[np.float64], tol: NDArray[np.float64]) -> bool:
    """Every |a - b| <= tol."""
    return bool((np.abs(a - b) <= tol).all())


class Controller:
    """One crane's controller (N actuators). Single-threaded: call :meth:`step` from one thread;
    :meth:`request_config` may be called from any thread (applied at the next step).
    """

    def __init__(self, cfg: ControllerConfig) -> None:
        """:raises ConfigError: when ``cfg.validate()`` gives a reason (only here, never in step)."""
        reason = cfg.validate()
        if reason is not None:
            raise ConfigError(reason)
        self._a = _Arrays(cfg)
        self._pending: _Arrays | None = None
        self.counters = WatchdogCounters()
        self.reset()

    @property
    def config(self) -> ControllerConfig:
        """The configuration in force (a pending one applies at the next step)."""
        return self._a.cfg

    @property
    def status(self) -> Status:
        """State after the last step."""
        return self._status

    @property
    def hold_anchor(self) -> NDArray[np.float64] | None:
        """Position held in HOLD: the last commanded x_ref (None before the first RUN)."""
        return None if self._x_cmd is None else self._x_cmd.copy()

    def reset(self) -> None:
        """Back to the start: NEUTRAL, no setpoint, no hold anchor (counters kept)."""
        self._status = Status.NEUTRAL
        self._reason = Reason.NO_STATE
        self._sp: SetpointSample | None = None
        self._sp_seen: object = None
        self._state_seen: object = None
        self._state_ok = False
        self._x_cmd: NDArray[np.float64] | None = None
        self._x_hold: NDArray[np.float64] | None = None
        # Beyond the paper: the adapted deadband offsets (N, 2) [-], the setpoint the
        # acceleration reference was formed from, and that reference a_ref [rad/s^2, m/s^2].
        self._d = np.zeros((self._a.n, 2))
        self._sp_prev: SetpointSample | None = None
        self._sp_hist: deque[tuple[float, NDArray[np.float64]]] = deque()
        self._a_ref = np.zeros(self._a.n)
        self._t_prev = math.nan
        self._ef = np.full(self._a.n, np.nan)  # the error filter's state [rad, m]; NaN: restart
        self._u_prev = np.zeros(self._a.n)  # the last valve command (the options at planned rest, the rate limit)
        self._hs = np.zeros(self._a.n)  # the valve holds in the direction of motion [s] (motion_hold)
        self._adapt = np.zeros(self._a.n)  # this cycle's adaptation rates: 0 on the held actuators
        # Sway feedback: the newest valid rope sample, and whether the last cycle applied it.
        self._sway: SwaySample | None = None
        self._sway_seen: object = None
        self._sway_on = False
        self._sway_stopped = False  # latched by an angle above sway_feedback_max_angle
        self._dv = np.zeros(self._a.n)

    @property
    def sway_feedback_active(self) -> bool:
        """True when the last cycle added the sway feedback (RUN, the gain on, payload_state fresh)."""
        return self._sway_on

    @property
    def sway_feedback_stopped(self) -> bool:
        """True when a rope angle above ``sway_feedback_max_angle`` stopped the sway feedback
        (until the next configuration is applied)."""
        return self._sway_stopped

    @property
    def adapted_deadband(self) -> NDArray[np.float64]:
        """The adapted deadband edges (N, 2) [-]: [:, 0] u+ + d+, [:, 1] u- + d- (issue 17)."""
        return np.stack([self._a.u_plus, self._a.u_minus], axis=1) + self._d

    def request_config(self, cfg: ControllerConfig) -> str | None:
        """Validate ``cfg`` and apply it atomically at the start of the next step.

        :returns: why it was refused (the old configuration stays), or None when accepted.
        """
        reason = cfg.validate()
        if reason is None and cfg.n != self._a.n:
            reason = f"configuration has {cfg.n} actuators, the controller runs {self._a.n}"
        if reason is None:
            # One reference assignment: the loop thread sees the old or the new arrays, never a mix.
            self._pending = _Arrays(cfg)
        return reason

    def step(
        self,
        now: float,
        state: StateSample | None,
        setpoint: SetpointSample | None,
        out: ControlOutput | None = None,
        sway: SwaySample | None = None,
    ) -> ControlOutput:
        """Compute one cycle's valve inputs. Never raises on bad input; see the module table.

        :param now: the control instant [s], same clock as the samples' times.
        :param state: the newest actuator state the caller has (None before the first).
        :param setpoint: the newest setpoint the caller has (None before the first). Passing
            the same object again is cheap (validated once).
        :param out: filled in and returned when given (no allocation of the output).
        :param sway: the newest rope angles the caller has (payload_state; None before the first
            or without a sensor). Used only in RUN with ``sway_feedback_gain`` > 0 and when not
            older than ``sway_timeout``: the slew's feed-forward velocity gets
            :func:`~kbcrane_control.sway_feedback.sway_feedback_step` (out.v_ref stays the setpoint's).
        """
        pending = self._pending
        if pending is not None:
            self._pending = None
            self._a = pending
            self.counters.config_changes += 1
            self._sway_stopped = False  # settings set again: the sway feedback may run
        a = self._a
        cfg = a.cfg
        if out is None:
            out = ControlOutput.zeros(a.n)

        # -- inputs -------------------------------------------------------------------------
        if state is not self._state_seen:
            self._state_seen = state
            self._state_ok = state is not None and _valid(state.position, a.n) and math.isfinite(state.received)
            if state is not None and not self._state_ok:
                self.counters.rejected_states += 1
        if setpoint is not None and setpoint is not self._sp_seen:
            self._sp_seen = setpoint
            if (_valid(setpoint.position, a.n) and _valid(setpoint.velocity, a.n)
                    and math.isfinite(setpoint.received)):
                self._sp = setpoint
            else:
                self.counters.rejected_setpoints += 1
        if sway is not None and sway is not self._sway_seen:
            self._sway_seen = sway
            if math.isfinite(sway.tangential) and math.isfinite(sway.received):
                self._sway = sway
            else:
                self.counters.rejected_sway += 1

        if not self._state_ok:
            return self._neutral(out, Reason.NO_STATE)
        assert state is not None
        if not (now - state.received <= cfg.state_timeout):
            return self._neutral(out, Reason.STATE_STALE)
        x = state.position

        sp = self._sp
        sp_fresh = sp is not None and now - sp.received <= cfg.setpoint_timeout
        x_ref = v_ref = None
        reason = Reason.OK
        if sp_fresh:
            assert sp is not None
            stamp = sp.stamp if math.isfinite(sp.stamp) else sp.received
            dt = now - stamp
            if dt <= cfg.extrapolation_horizon:
                x_ref = sp.position + sp.velocity * max(dt, 0.0)
                v_ref = sp.velocity
            else:
                x_ref = sp.position + sp.velocity * cfg.extrapolation_horizon
                v_ref = a.zeros
                reason = Reason.EXTRAPOLATION_LIMIT

        # -- watchdog state machine ---------------------------------------------------------
        status = self._status
        if status == Status.NEUTRAL:
            if x_ref is None:
                return self._neutral(out, Reason.NO_SETPOINT)
            if not _near(x_ref, x, a.tol):
                return self._neutral(out, Reason.SETPOINT_FAR)
            status = Status.RUN
            self.counters.resumes += 1
        elif status == Status.HOLD:
            assert self._x_hold is not None
            if x_ref is not None and (_near(x_ref, x, a.tol)
                                      or _near(x_ref, self._x_hold, a.tol)):
                status = Status.RUN
                self.counters.resumes += 1
            else:
                return self._hold(out, x, Reason.SETPOINT_STALE if x_ref is None else Reason.SETPOINT_FAR)
        elif x_ref is None:  # RUN and the setpoint went stale
            self.counters.setpoint_trips += 1
            self._x_hold = self._x_cmd.copy() if self._x_cmd is not None else x.copy()
            return self._hold(out, x, Reason.SETPOINT_STALE)

        assert x_ref is not None and v_ref is not None
        self._status = Status.RUN
        self._reason = reason
        self._x_cmd = x_ref
        v_ff = self._with_sway(now, v_ref) if cfg.sway_feedback else v_ref
        if a.beyond:
            # Acceleration feed-forward: v_ref + tau * a_ref, a_ref the backward difference of
            # the setpoints' velocities (piecewise constant on eq 28's trapezoids, so exact
            # between the corners); 0 when the setpoint is not extrapolated.
            a_ref = self._acceleration(sp) if reason == Reason.OK else a.zeros
            dt = min(max(now - self._t_prev if math.isfinite(self._t_prev) else 0.0, 0.0), cfg.state_timeout)
            v_eq29 = v_ff + a.lead * a_ref
            e = x_ref - x if not a.rest else self._rest_error(x_ref, v_eq29, x)
            if a.filtered:  # control_step_beyond's error filter, with this cycle's dt
                e = self._filter_error(e, dt)
            # eq 29 on e (x = 0: e - 0 is e exactly, so unfiltered it is eq 29 on x_ref - x bit for bit)
            control_law(e, v_eq29, a.zeros, a.k_p, a.v_ff_out, a.v_ff_in, out=out.u_raw)
            adapt = self._update_holds(v_ref, e, dt) if a.held else a.adapt
            out.u[:] = compensate_beyond(out.u_raw, a.u_plus, a.u_minus, cfg.u_tilde, a.band, self._d,
                                         e, adapt, a.adapt_max, dt, a.comp)
            if a.held:
                self._held_inputs(out, e, dt)
            up = self._u_prev
            for i, r in a.rate:
                out.u[i] = rate_limited(float(out.u[i]), float(up[i]), r * dt)
            up[:] = out.u
            self._t_prev = now
        else:
            control_law(x_ref, v_ff, x, a.k_p, a.v_ff_out, a.v_ff_in, out=out.u_raw)
            out.u[:] = compensate(out.u_raw, a.u_plus, a.u_minus, cfg.u_tilde, a.comp)
        out.x_ref[:] = x_ref
        out.v_ref[:] = v_ref
        np.subtract(x_ref, x, out=out.error)
        out.status = Status.RUN
        out.reason = reason
        return out

    # -- helpers -------------------------------------------------------------------------------
    def _rest_error(self, x_ref: NDArray[np.float64], v_eq29: NDArray[np.float64],
                    x: NDArray[np.float64]) -> NDArray[np.float64]:
        """x_ref - x with the options at planned rest (kbcrane_control.rest_target, the function
        control_step_beyond compiles). ``v_eq29``: the velocity eq 29's feed-forward is formed
        from; 0 exactly where that feed-forward is 0 (planned rest)."""
        e = x_ref - x
        up = self._u_prev
        for i, ri, ro, w in self._a.rest:
            e[i] = rest_target(float(x_ref[i]), float(v_eq29[i]), float(x[i]), float(up[i]), ri, ro, w) - x[i]
        return e

    def _update_holds(self, v_ref: NDArray[np.float64], e: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """This cycle's holds in the direction of motion (option motion_hold; the functions
        control_step_beyond compiles), into ``self._hs``; returns the adaptation rates for
        compensate_beyond, 0 on the held actuators (their edge adapts in :meth:`_held_inputs`)."""
        a = self._a
        adapt = self._adapt
        adapt[:] = a.adapt
        for i, hold_time, _ in a.held:
            h = hold_state(float(self._hs[i]), float(v_ref[i]), float(e[i]), hold_time, dt)
            self._hs[i] = h
            if h != 0.0:
                adapt[i] = 0.0
        return adapt

    def _held_inputs(self, out: ControlOutput, e: NDArray[np.float64], dt: float) -> None:
        """On each held actuator eq 34's line of its direction on the adapted edge (at least its
        least opening while behind, never past the edge while ahead: motion_hold.held_input),
        and the adaptation of that edge alone (``retreat`` times faster while ahead)."""
        a = self._a
        d, u_t = self._d, a.cfg.u_tilde
        for i, _, retreat in a.held:
            h = float(self._hs[i])
            if h == 0.0:
                continue
            side = 0 if h > 0.0 else 1
            if h > 0.0:
                edge, slope = a.u_plus[i] + d[i, 0], 1.0 - a.u_plus[i] - d[i, 0]
            else:
                edge, slope = a.u_minus[i] + d[i, 1], 1.0 + a.u_minus[i] + d[i, 1]
            u_raw = float(out.u_raw[i])
            out.u[i] = held_input(u_raw, h, float(e[i]), u_t, float(edge), float(slope))
            if a.adapt[i] > 0.0 and abs(u_raw) < 1.0:
                m = a.adapt_max[i]
                rate = held_adapt_rate(float(a.adapt[i]), float(e[i]), h, retreat)
                d[i, side] = min(max(d[i, side] + rate * e[i] * dt, -m), m)

    def _filter_error(self, e: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """The error filter (option error_filter), in place: ef += dt / (tau + dt) (e - ef) where
        tau > 0; exactly e where tau is 0 and on the first cycle of a RUN (ef NaN), as
        control_step_beyond. Returns the filter's state (read it within this cycle)."""
        a = self._a
        ef = self._ef
        if dt > 0.0:
            ef += dt / (a.error_tau + dt) * (e - ef)  # NaN stays NaN
        np.copyto(ef, e, where=a.unfiltered | np.isnan(ef))
        return ef

    def _with_sway(self, now: float, v_ref: NDArray[np.float64]) -> NDArray[np.float64]:
        """v_ref plus the sway feedback on the slew (kbcrane_control.sway_feedback), or v_ref
        when payload_state is missing or older than sway_timeout (counted once per outage), or
        once a rope angle above sway_feedback_max_angle has stopped it (latched)."""
        a = self._a
        sw = self._sway
        if sw is None or not (now - sw.received <= a.cfg.sway_timeout):
            if self._sway_on:
                self.counters.sway_trips += 1
            self._sway_on = False
            return v_ref
        was_stopped = self._sway_stopped
        cfg = a.cfg
        added, self._sway_stopped = sway_feedback_step(sw.tangential, cfg.sway_feedback_gain, cfg.sway_feedback_limit,
                                                       cfg.sway_feedback_max_angle, was_stopped)
        if self._sway_stopped:
            # far beyond what the feedback leaves: a sensor with the wrong sign drives the swing
            self.counters.sway_angle_trips += not was_stopped
            self._sway_on = False
            return v_ref
        self._sway_on = True
        dv = self._dv
        dv[:] = v_ref
        dv[a.slew] += added
        return dv

    def _acceleration(self, sp: SetpointSample | None) -> NDArray[np.float64]:
        """a_ref [rad/s^2, m/s^2]: the difference of the setpoints' velocities over the newest
        setpoint and the newest one at least :data:`ACCEL_BASELINE` older, held between new
        setpoints. Over a single 2 ms setpoint period the stamps' jitter shows in a_ref and,
        times ff_lead, in the valve command; over 20 ms it is a tenth. Exact on eq 28's
        constant-acceleration phases; a corner is spread over the baseline."""
        if sp is None or sp is self._sp_prev:
            return self._a_ref
        t1 = sp.stamp if math.isfinite(sp.stamp) else sp.received
        hist = self._sp_hist
        if hist and t1 <= hist[-1][0]:  # a repeat of the same instant: keep a_ref
            return self._a_ref
        self._sp_prev = sp
        hist.append((t1, sp.velocity))
        while len(hist) > 1 and t1 - hist[1][0] >= ACCEL_BASELINE:
            hist.popleft()
        t0, v0 = hist[0]
        if t1 - t0 > self._a.cfg.setpoint_timeout:  # a gap in the stream: no estimate across it
            hist.clear()
            hist.append((t1, sp.velocity))
            self._a_ref = np.zeros(self._a.n)
        elif t1 - t0 >= ACCEL_BASELINE:
            self._a_ref = (sp.velocity - v0) / (t1 - t0)
        return self._a_ref

    def _neutral(self, out: ControlOutput, reason: Reason) -> ControlOutput:
        if self._status != Status.NEUTRAL and reason in (Reason.STATE_STALE, Reason.NO_STATE):
            self.counters.state_trips += 1
        self._status = Status.NEUTRAL
        self._reason = reason
        self._t_prev = math.nan
        self._ef[:] = np.nan
        self._u_prev[:] = 0.0
        self._hs[:] = 0.0
        self._sway_on = False
        out.u[:] = 0.0
        out.u_raw[:] = 0.0
        out.x_ref[:] = np.nan
        out.v_ref[:] = 0.0
        out.error[:] = np.nan
        out.status = Status.NEUTRAL
        out.reason = reason
        return out

    def _hold(self, out: ControlOutput, x: NDArray[np.float64], reason: Reason) -> ControlOutput:
        a = self._a
        assert self._x_hold is not None
        self._status = Status.HOLD
        self._reason = reason
        self._sway_on = False
        out.u_raw[:] = hold_law(self._x_hold, x, a.k_p)
        if a.beyond:  # the smooth band and the adapted edges, the adaptation frozen
            out.u[:] = compensate_beyond(out.u_raw, a.u_plus, a.u_minus, a.cfg.u_tilde, a.band, self._d,
                                         self._x_hold - x, a.zeros, a.adapt_max, 0.0, a.comp)
            self._t_prev = math.nan
            self._ef[:] = np.nan  # HOLD is the paper's P on the raw error; RUN restarts the filter
            self._u_prev[:] = out.u
            self._hs[:] = 0.0
        else:
            out.u[:] = compensate(out.u_raw, a.u_plus, a.u_minus, a.cfg.u_tilde, a.comp)
        out.x_ref[:] = self._x_hold
        out.v_ref[:] = 0.0
        np.subtract(self._x_hold, x, out=out.error)
        out.status = Status.HOLD
        out.reason = reason
        return out

"""Actuator limits of a crane: the constraints the path generator plans within.

Shared by the path generator (eqs 9, 17-28) and the controller (v_FF of eq 29), so both
derive from one set of numbers. Imports neither rclpy nor messages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from kbcrane_base.param_values import ConfigError, numbers

__all__ = ["LIMIT_PARAMS", "ActuatorLimits", "ConfigError"]

#: The shared crane limits (the ``/**`` section of the crane file) with their descriptions, for
#: every node that declares them (units: rad or m, per second for speeds).
LIMIT_PARAMS: dict[str, str] = {
    "actuator_names": "actuator names in configured order (JointState.name)",
    "actuator_units": "unit per actuator",
    "v_max_out": "Table 2 top speed extending per actuator at full valve opening [rad/s, m/s]",
    "v_max_in": "Table 2 top speed retracting per actuator at full valve opening [rad/s, m/s]",
    "u_threshold": "eq 9 derating of the top speeds for the path generator, (0, 1]",
    "omega_n": "Table 1 natural frequencies [rad/s]; a_max = omega_n v / 6 (eq 17)",
    "position_min": "lower position limit per actuator [rad, m]; waypoints outside are rejected",
    "position_max": "upper position limit per actuator [rad, m]; waypoints outside are rejected",
}


def _floats(params: Mapping[str, Any], key: str, n: int | None) -> tuple[float, ...]:
    return numbers(params, key, n)


@dataclass(frozen=True)
class ActuatorLimits:
    """Per-actuator limits, in configured actuator order (paper eq 14).

    Units: [rad] or [m] for positions, per second for velocities, [rad/s] for omega_n.
    "out" = extending / positive velocity, "in" = retracting / negative velocity.
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    v_max_out: tuple[float, ...]  #: Table 2, full valve opening, > 0
    v_max_in: tuple[float, ...]  #: Table 2, full valve opening, > 0 (a speed, not signed)
    u_threshold: float  #: eq 9 safety factor, (0, 1]
    omega_n: tuple[float, ...]  #: Table 1 natural frequencies [rad/s]
    position_min: tuple[float, ...]
    position_max: tuple[float, ...]

    @property
    def n(self) -> int:
        """Number of actuators."""
        return len(self.names)

    def v_ref_max(self, positive: np.ndarray | Sequence[bool]) -> np.ndarray:
        """Derated top speed Q_ref,max / A (eq 9) per actuator for the given direction."""
        pos = np.asarray(positive, dtype=bool)
        return self.u_threshold * np.where(pos, self.v_max_out, self.v_max_in)

    def a_max(self, positive: np.ndarray | Sequence[bool]) -> np.ndarray:
        """Acceleration limit of eq 17 per actuator for the given direction.

        Eq 17 is applied to the *derated* top speed the path actually uses, so the ramp time
        T_r = v / a_max = 6 / omega_n meets eq 15 with equality in both directions. Using the
        underated v_max would give T_r = 0.8 * 6 / omega_n, which violates eq 15.
        """
        return np.asarray(self.omega_n) * self.v_ref_max(positive) / 6.0

    def validate(self) -> str | None:
        """Return why these limits are unusable, or None when they are fine."""
        n = self.n
        if n == 0:
            return "actuator_names is empty"
        if len(set(self.names)) != n:
            return f"actuator_names has duplicates: {list(self.names)}"
        for key in ("units", "v_max_out", "v_max_in", "omega_n", "position_min", "position_max"):
            if len(getattr(self, key)) != n:
                return f"{key} has {len(getattr(self, key))} values, expected {n} (one per actuator)"
        for key in ("v_max_out", "v_max_in", "omega_n"):
            for name, v in zip(self.names, getattr(self, key)):
                if not (math.isfinite(v) and v > 0):
                    return f"{key} of '{name}' must be > 0, got {v}"
        if not (0 < self.u_threshold <= 1):
            return f"u_threshold must be in (0, 1], got {self.u_threshold}"
        for name, lo, hi in zip(self.names, self.position_min, self.position_max):
            if not lo < hi:
                return f"position_min of '{name}' ({lo}) must be below position_max ({hi})"
        return None

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "ActuatorLimits":
        """Build from a parameters mapping (the ``/**`` keys of config/hmf2020k4.yaml).

        :raises ConfigError: naming the bad parameter.
        """
        names = params.get("actuator_names")
        if not isinstance(names, Sequence) or isinstance(names, str) or not all(isinstance(s, str) for s in names):
            raise ConfigError(f"parameter 'actuator_names' must be a list of strings, got {names!r}")
        n = len(names)
        units = params.get("actuator_units", ["" for _ in names])
        if isinstance(units, str) or not isinstance(units, Sequence) or len(units) != n:
            raise ConfigError(f"parameter 'actuator_units' must have {n} strings, got {units!r}")
        try:
            u_threshold = float(params.get("u_threshold", 0.8))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"parameter 'u_threshold' must be a number, got {params.get('u_threshold')!r}") from exc
        limits = cls(
            names=tuple(names),
            units=tuple(str(u) for u in units),
            v_max_out=_floats(params, "v_max_out", n),
            v_max_in=_floats(params, "v_max_in", n),
            u_threshold=u_threshold,
            omega_n=_floats(params, "omega_n", n),
            position_min=_floats(params, "position_min", n),
            position_max=_floats(params, "position_max", n),
        )
        reason = limits.validate()
        if reason is not None:
            raise ConfigError(reason)
        return limits

"""Sway feedback (beyond the paper, issue #18): the slew follows the hanging load.

The rope's angle from vertical in the tangential direction phi_t [rad] (``payload_state``,
slew-fixed frame) adds

    dv_slew = clip(k_sway * phi_t, -limit, limit)                          [rad/s]

to the slew's velocity reference in eq 29's feed-forward term, not to x_ref: the P term keeps
tracking x_ref and pulls the small offset back below the pendulum's frequency (the slew loop's
bandwidth k_p v_max = 0.47 rad/s with Table 4, the pendulum's sqrt(g / L) = 1.8 rad/s on 3 m).
The tool point, at radius R from the slew axis, then moves with R k_sway phi_t, so its
acceleration is R k_sway phi_t'; in the pendulum phi'' + (g / L) phi = -a_tool / L that is a
damper of ratio zeta = R k_sway / (2 L omega_p), omega_p = sqrt(g / L). A fixed k_sway damps over
the working radius: bench_sway.py measured R k_sway = C from 1 to 2.5 m/s per rad alike (C = 4
did worse than none), and k_sway 0.25-0.35 1/s alike; 0.5 (C up to 3.1) left 0.46 of the
paper's sway where 0.4 left 0.25: too much gain stirs the load instead of damping it.

A sensor with the wrong sign turns the damper into a driver: in the closed loop the swing then
grows from 0.02 to 0.45 rad. So the controller stops the feedback for good (until its
configuration is set again) the first time |phi_t| exceeds ``sway_feedback_max_angle``, far
above what the feedback leaves (0.028 rad at worst on the benchmark's lists).

The radial angle is not fed back: through the two cylinders it made the sway worse with the
physical sign, helped with the other at one gain and grew the swing at twice that gain (the
cylinders' response at the pendulum's frequency lags by more than a quarter period): no margin
to build on (bench/results.md, 'Hanging payload').

Pure numpy; imports neither rclpy nor messages.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

#: payload_state's entry the feedback uses (kbcrane_sim publishes [sway_radial, sway_tangential]).
TANGENTIAL = "sway_tangential"

#: The actuator whose velocity reference the feedback adds to.
SLEW = "slew"

#: The parameters, with their descriptions (the control node declares them; off at 0).
SWAY_PARAMS: dict[str, str] = {
    "sway_feedback_gain": (
        "beyond the paper: slew velocity reference added per rad of the rope's tangential angle "
        "(payload_state) [1/s]; 0: off; runtime-changeable"
    ),
    "sway_feedback_limit": "beyond the paper: bound of the added slew velocity [rad/s]; runtime-changeable",
    "sway_feedback_max_angle": (
        "beyond the paper: a tangential rope angle above this stops the sway feedback until its "
        "settings are set again (a sensor with the wrong sign) [rad]; runtime-changeable"
    ),
    "sway_timeout": "payload_state older than this: no sway feedback, WARN while the gain is on [s]",
}

#: Defaults: off; the bound a fifth of the HMF 2020K4's slew top speed (Table 2, 0.1 rad/s);
#: ten samples of payload_state's 100 Hz.
DEFAULT_LIMIT = 0.02
DEFAULT_TIMEOUT = 0.1
#: ASSUMPTION: twice the worst the feedback leaves on the benchmark's lists (0.028 rad).
DEFAULT_MAX_ANGLE = 0.06

#: Largest accepted gain [1/s]: R k = 4 m/s per rad at a 6 m radius did worse than none.
MAX_GAIN = 1.0


@dataclass(slots=True)
class SwaySample:
    """The rope's angle from vertical in the slew-fixed tangential direction [rad]
    (payload_state's ``sway_tangential``), and when the caller received it [s] (the
    controller's clock)."""

    received: float
    tangential: float


def validate_sway(gain: float, limit: float, timeout: float, names: Sequence[str],
                  max_angle: float = DEFAULT_MAX_ANGLE) -> str | None:
    """Why the sway feedback's settings are unusable (naming the parameter), or None."""
    if not (math.isfinite(gain) and 0.0 <= gain <= MAX_GAIN):
        return f"sway_feedback_gain must be finite and in [0, {MAX_GAIN}] 1/s, got {gain}"
    if not (math.isfinite(limit) and limit > 0.0):
        return f"sway_feedback_limit must be finite and > 0 rad/s, got {limit}"
    if not (math.isfinite(max_angle) and 0.0 < max_angle <= 0.5):
        return f"sway_feedback_max_angle must be finite and in (0, 0.5] rad, got {max_angle}"
    if not (math.isfinite(timeout) and timeout > 0.0):
        return f"sway_timeout must be finite and > 0 s, got {timeout}"
    if gain > 0.0 and SLEW not in names:
        return f"sway_feedback_gain needs an actuator named '{SLEW}', the actuators are {list(names)}"
    return None


def sway_velocity(tangential: float, gain: float, limit: float) -> float:
    """The slew velocity reference added for a tangential rope angle [rad] -> [rad/s]."""
    return min(max(gain * tangential, -limit), limit)


def sway_feedback_step(tangential: float, gain: float, limit: float, max_angle: float,
                       stopped: bool) -> tuple[float, bool]:
    """One rope sample through the feedback: (the added slew velocity [rad/s], stopped). Once
    |tangential| exceeds ``max_angle`` it is stopped and adds 0 until the caller clears it."""
    stopped = stopped or abs(tangential) > max_angle
    return (0.0 if stopped else sway_velocity(tangential, gain, limit)), stopped

"""The valve held open in the direction of motion (an option beyond the paper, issue 17).

Why. With the smooth band a slow move needs eq 29's output near the band's width w to hold the
valve at its edge, so the boom lags about w / k_p; and wherever the output wanders back inside
the band the valve closes. A valve that closes while a boom lowers through its counterbalance
valve lets the boom spring back up (kbcrane_control.rest_target), the P term opens it again,
and on a slow lowering the two make a 1-2 Hz relaxation cycle (bench/results.md, 'The preset
on 60 draws'). So while the reference moves (and, once it stands, as below):

- the valve input is eq 34's line of the reference's direction on the adapted edge (no band,
  no reversal across the deadband while the reference moves one way): while the actuator is
  behind, at least eq 34's least opening, ``a + b * max(u_raw, u~)`` moving out, ``a + b *
  min(u_raw, -u~)`` moving in, so that it arrives; while it is ahead, never past the edge,
  ``a + b * max(u_raw, 0)`` (``min`` in), so that where eq 29 asks for the other way the valve
  waits on the edge, where no oil is meant to flow. Held at the least opening also while ahead
  (a + b u~ flows a little), an actuator went on moving away from a slow reference, the knuckle
  by 12 mm on one hanging-load draw; held on the edge also while behind, the main took 2 s past
  the plan to creep into goal_tolerance (bench/results.md, 'Hanging payload');
- the deadband adaptation learns that edge from e whatever e's sign: a boom behind its
  reference opens the edge, one ahead of it (the edge too wide) closes it back;
- the adaptation closes the edge ``motion_hold_retreat`` times faster than it opens it;
- once the reference stands, the hold goes on while the actuator is behind it, at most
  ``motion_hold`` seconds, and ends when it arrives; then the preset's law takes over.

Plain Python, one scalar per call: the node calls these per actuator, and
:mod:`kbcrane_control.control_step` compiles the same functions into the closed loop's and the
tuner's step. Imports neither numba nor rclpy.
"""

from __future__ import annotations


def hold_state(state: float, v_ref: float, e: float, hold_time: float, dt: float) -> float:
    """The hold after this cycle [s]: +hold_time while the reference moves out, -hold_time
    while it moves in; once it stands, counting down to 0 by ``dt`` while the actuator is still
    behind it (``e`` = x_ref - x in the held direction), 0 at once when it has arrived or is
    ahead (held on, an edge adapted too wide would carry it past its goal). The sign is the held
    direction, the magnitude the time left."""
    if v_ref > 0.0:
        return hold_time
    if v_ref < 0.0:
        return -hold_time
    if state * e <= 0.0:
        return 0.0
    if state > 0.0:
        return state - dt if state > dt else 0.0
    if state < 0.0:
        return state + dt if state < -dt else 0.0
    return 0.0


def held_input(u_raw: float, held: float, e: float, u_tilde: float, a: float, b: float) -> float:
    """Eq 34's line of the held direction on the adapted edge ``a`` (slope ``b``) [-]: while the
    actuator is behind its reference (``e`` = x_ref - x in the held direction) at least eq 34's
    least opening, ``a + b * max(u_raw, u~)`` for ``held`` > 0 (out), ``a + b * min(u_raw, -u~)``
    for ``held`` < 0 (in); while it is ahead, never past the edge itself, ``a + b * max(u_raw,
    0)`` (out), ``a + b * min(u_raw, 0)`` (in)."""
    floor = u_tilde if e * held > 0.0 else 0.0
    if held > 0.0:
        return a + b * (u_raw if u_raw > floor else floor)
    return a + b * (u_raw if u_raw < -floor else -floor)


def held_adapt_rate(rate: float, e: float, held: float, retreat: float) -> float:
    """The held edge's adaptation rate [1/(rad s), 1/(m s)]: ``rate`` while the actuator is
    behind its reference (``e`` in the held direction), ``retreat`` times it while ahead. An
    actuator ahead with its valve on the edge shows the edge in use is too wide (flow where
    none was meant); one behind may be held back by stiction or its load."""
    return rate * retreat if e * held < 0.0 else rate


def rate_limited(u: float, u_prev: float, step: float) -> float:
    """``u`` moved at most ``step`` >= 0 from ``u_prev`` (``step`` < 0: as it is) [-]."""
    if step < 0.0:
        return u
    if u > u_prev + step:
        return u_prev + step
    if u < u_prev - step:
        return u_prev - step
    return u

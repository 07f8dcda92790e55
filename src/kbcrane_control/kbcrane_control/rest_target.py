"""Where eq 29 aims at planned rest: counterbalance spring-back and an in-position window
(options beyond the paper, issue 17).

Why. A boom lowered through its counterbalance (CB) valve springs back when its valve closes.
While it lowers, the CB valve meters the load with the fed line's pressure as pilot (eqs
10-13): p_a + rho p_b = p_crack, so the rod side carries p_b = (p_crack - F / A_a) / (rho +
A_b / A_a) even at a crawl. When the spool closes, the motor spool vents that line, the piston
side's pressure falls by p_b A_b / A_a to hold F alone, and its oil expands (eqs 4-5): the boom
rises by about V_a p_b A_b / (beta A_a^2), 1-2 mm on the main here, however slowly it lowered.
A P controller (eq 29) then lowers again to take that error out, and that opening springs back
just as far: the main hunts above its goal (bench/results.md, 'The preset on 60 draws').

So, at planned rest (eq 29's feed-forward exactly 0: no setpoint motion and no acceleration
reference):

- ``rebound_in`` (``rebound_out``): while the valve is open moving in (out), eq 29 aims that far
  beyond the reference, so the valve closes that much low and the spring-back lands the
  actuator on the reference;
- ``rest_window``: otherwise, an actuator within the window of its reference keeps its valve
  shut (eq 29 sees no error): a correction smaller than what one opening achieves is not tried.

Plain Python, one scalar per call: the node calls it per actuator, and
:mod:`kbcrane_control.control_step` compiles the same function into the closed loop's and the
tuner's step (numba, inlined). Imports neither numba nor rclpy.
"""

from __future__ import annotations

#: A valve command beyond this counts as open for the spring-back [-]: the issue's "closed"
#: is |u| < 0.05 (bench/compare_methods.py's valve entries).
VALVE_OPEN = 0.05


def rest_target(x_ref: float, ff: float, x: float, u_prev: float, rebound_in: float, rebound_out: float,
                window: float) -> float:
    """The position eq 29 aims at this cycle [rad, m], for one actuator.

    :param x_ref: the reference [rad, m]; ``x``: the measured position (the filter's input).
    :param ff: eq 29's feed-forward this cycle [-] (or the velocity it is formed from: 0 at the
        same instants); not 0: the reference moves, ``x_ref`` as is.
    :param u_prev: the valve command of the previous cycle [-] (after eq 34).
    :param rebound_in: spring-back after the valve closes from moving in [rad, m] (0: off).
    :param rebound_out: the same moving out [rad, m] (0: off).
    :param window: in-position window at rest [rad, m] (0: off).
    :returns: ``x_ref`` shifted past the spring-back while the valve is open in its direction;
        ``x`` (no error) inside the window; else ``x_ref``.
    """
    if ff != 0.0:
        return x_ref
    if u_prev <= -VALVE_OPEN and rebound_in > 0.0:
        return x_ref - rebound_in
    if u_prev >= VALVE_OPEN and rebound_out > 0.0:
        return x_ref + rebound_out
    if abs(x_ref - x) < window:
        return x
    return x_ref

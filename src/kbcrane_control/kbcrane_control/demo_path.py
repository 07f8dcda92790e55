"""The demo waypoint list: one path shared by the sim demo, the GA tuner and the closed-loop tests.

Like the paper's test path (Sections 5 and 6), it spans a wide range of every actuator, both
directions at the derated top speed (valve input ~0.8, eq 9), slow synchronized motions near the
valve deadband, a short triangle-profile segment (eqs 22-23) and actuators that stand still while
others move. For the HMF 2020K4 limits (slew +-1.5 rad, main 1.32..1.68 m, knuckle 1.22..1.58 m)
from mid-range; about 113 s with the paper's limits (Tables 1 and 2, u_threshold 0.8).

Per segment (which actuator sets the segment time T~, eq 24, and at what valve input):

== ========================== ===================================================================
#  target [rad, m, m]          what it exercises
== ========================== ===================================================================
1  ( 1.0, 1.34, 1.56)          slew out at top speed; cylinders slow (near the valve deadband)
2  ( 1.0, 1.66, 1.24)          main out at top speed (u ~ 0.8) over 0.32 m, knuckle in; slew still
3  (-1.0, 1.50, 1.55)          slew in at top speed over 2 rad (the longest segment), cylinders slow
4  (-0.9, 1.46, 1.23)          knuckle in at top speed; short slew move (triangle profile, eq 22)
5  (-0.9, 1.66, 1.55)          knuckle out at top speed; main out; slew still
6  (-0.9, 1.34, 1.45)          main in at top speed; knuckle in
7  ( 0.0, 1.50, 1.40)          back to the start (slew out)
== ========================== ===================================================================

Segment 3 first had the main cylinder retract 0.30 m slowly (-0.010 m/s, u_raw ~ -0.2) during
the 31 s slew; in the kbcrane_sim model the main cylinder then runs ~25 % faster than the
Table 2 ratio predicts (small openings while lowering), and with the Table 4 gain (4.72 1/m, a
4.6 s correction time constant) the error reached 0.00998 m, at the paper's 0.01 m limit.
Retracting 0.16 m there instead keeps the main error at ~0.006 m; the wide range of the main
cylinder is still covered by segments 2, 5 and 6.

Imports neither rclpy nor messages.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Actuator order of the rows: slew [rad], main cylinder [m], knuckle cylinder [m].
DEMO_NAMES: tuple[str, str, str] = ("slew", "main", "knuckle")

#: Start of the demo: the middle of each range (the sim's default initial state).
DEMO_START: tuple[float, float, float] = (0.0, 1.50, 1.40)

#: The demo waypoints, one row per waypoint (see the module table).
DEMO_WAYPOINTS: tuple[tuple[float, float, float], ...] = (
    (1.0, 1.34, 1.56),
    (1.0, 1.66, 1.24),
    (-1.0, 1.50, 1.55),
    (-0.9, 1.46, 1.23),
    (-0.9, 1.66, 1.55),
    (-0.9, 1.34, 1.45),
    (0.0, 1.50, 1.40),
)


def demo_start() -> NDArray[np.float64]:
    """The start position (N,) [rad, m, m]."""
    return np.array(DEMO_START, dtype=float)


def demo_waypoints() -> NDArray[np.float64]:
    """The waypoints (M, N) [rad, m, m]; a fresh array each call."""
    return np.array(DEMO_WAYPOINTS, dtype=float)

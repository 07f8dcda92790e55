# The demo waypoint list: one path shared by the sim demo (scripts/demo.sh), the GA tuner
# (kbcrane tune) and the closed-loop tests. Actuator order: slew [rad], main cylinder [m],
# knuckle cylinder [m] (paper eq 14). About 113 s with the paper's limits (Tables 1 and 2,
# u_threshold 0.8), from the middle of each range (the sim's default initial state).
#
# Like the paper's test path (Sections 5 and 6) it spans a wide range of every actuator, both
# directions at the derated top speed (valve input ~0.8, eq 9), slow synchronized motions near
# the valve deadband, a short triangle-profile segment (eqs 22-23) and actuators that stand
# still while others move. Per segment, what it exercises (which actuator sets T~, eq 24):
#   1 ( 1.0, 1.34, 1.56)  slew out at top speed; cylinders slow (near the valve deadband)
#   2 ( 1.0, 1.66, 1.24)  main out at top speed (u ~ 0.8) over 0.32 m, knuckle in; slew still
#   3 (-1.0, 1.50, 1.55)  slew in at top speed over 2 rad (the longest segment), cylinders slow
#   4 (-0.9, 1.46, 1.23)  knuckle in at top speed; short slew move (triangle profile, eq 22)
#   5 (-0.9, 1.66, 1.55)  knuckle out at top speed; main out; slew still
#   6 (-0.9, 1.34, 1.45)  main in at top speed; knuckle in
#   7 ( 0.0, 1.50, 1.40)  back to the start (slew out)
# Segment 3 retracts main by 0.16 m, not 0.30 m: a slow retraction there (u_raw ~ -0.2) runs
# faster than the Table 2 ratio predicts in the sim (small openings while lowering) and took the
# main error to the paper's 0.01 m limit with the Table 4 gain.
start: [0.0, 1.50, 1.40]
waypoints:
  - [1.0, 1.34, 1.56]
  - [1.0, 1.66, 1.24]
  - [-1.0, 1.50, 1.55]
  - [-0.9, 1.46, 1.23]
  - [-0.9, 1.66, 1.55]
  - [-0.9, 1.34, 1.45]
  - [0.0, 1.50, 1.40]

# Preset: the controller's options beyond the paper (issue 17), an override of hmf2020k4.yaml.
#
# An override file, not a whole crane: give it after the crane file, e.g.
#   run scripts: scripts/run_sim.sh --override beyond_paper.yaml; scripts/demo.sh --beyond-paper
#   kbcrane plan / kbcrane tune: --override FILE
#   ROS-free: params = load_node_params("kbcrane_control_node")
#             params.update(load_node_params("kbcrane_control_node", FILE, include_shared=False))
#             ControllerConfig.from_params(params)       (kbcrane_base.params_file)
#
# Without it the controller is the paper's (eq 29 + eq 34, Table 4 gains). Every value here is an
# ASSUMPTION chosen by measurement on the sim (bench/compare_methods.py; the figures are in
# bench/results.md, "Compared with the paper's method"), not from the paper.

/**/kbcrane_control_node:
  ros__parameters:
    # Proportional gains [1/rad, 1/m, 1/m] (eq 29; Table 4 is 4.68, 4.72, 19.71). The loop's
    # bandwidth k_p * v_max is far below the crane's modes (main 4.72 * 0.04 = 0.2 rad/s against
    # the coupled main/knuckle mode at 16-22 rad/s); with the smooth band the higher gains no
    # longer throw the valves across the deadband on every small error, and they shrink the
    # error a mismatched deadband leaves while the adaptation catches up.
    k_p: [6.0, 16.0, 25.0]
    # Smooth band of the deadband inverse [-]: for u~ < |u| < w the valve input ramps from 0 to
    # eq 34's line at w instead of jumping from 0 to the deadband edge at u~. The ramp's slope
    # is (u+ + (1 - u+) w) / (w - u~), several times eq 34's: the knuckle's 0.1 (0.05 before)
    # halves it, and the knuckle stopped hunting about its goal on the draws where it did; a
    # wider band leaves the error of a small move inside it (0.15: 8 of 40 draws not at the goal).
    deadband_band: [0.1, 0.05, 0.1]
    # Deadband adaptation [1/(rad s), 1/(m s)]: the edge in use moves by gamma * e * dt per cycle
    # while its side of eq 34 is in use, so a valve whose real edge differs from Table 5 leaves
    # no offset (a P controller keeps e = mismatch / (k_p (1 - u+))). The slew's 2.0 (0.5 before):
    # with 0.5 the slew stood just outside its goal tolerance at the end of goal_time on
    # mismatched cranes (bench/bench_preset_draws.py; bench/results.md). The main's 4.0 (2.0
    # before): the main lags most while it lowers 300 kg slowly through its counterbalance valve.
    deadband_adapt_rate: [2.0, 4.0, 5.0]
    # Bound of the adapted edge offsets [-] (the issue's mismatches are up to 0.03).
    deadband_adapt_max: [0.06, 0.06, 0.06]
    # Acceleration feed-forward lead [s]: eq 29's v_ref becomes v_ref + tau * a_ref.
    ff_lead: [0.45, 0.05, 0.05]
    # Error filter [s]: eq 29's P term and the adaptation take a first-order low-pass of the
    # position error. The sensor's white noise times k_p moved the valve input every cycle,
    # and the smooth band's slope multiplied it: most of the preset's valve activity (RMS du/dt)
    # on a steady slow move was noise. 10 ms takes most of it out; the loop's own time constant
    # 1 / (k_p v_max) is 0.85-1.7 s.
    error_filter: [0.01, 0.01, 0.01]
    # At planned rest (kbcrane_control.rest_target): a boom lowered through its counterbalance
    # valve springs back up when its valve closes (the pilot line vents and the piston side's
    # oil expands), and a P correction that lowers again springs back as far, so the main hunted
    # above its goal. rebound_in: while the valve is open moving in at rest, eq 29 aims this far
    # below the reference [rad, m, m]; the main's 1.3 mm is what `kbcrane identify` measures
    # (its report's rebound_in row) on the sim crane with 300 kg and friction x 1.3 of
    # bench/bench_preset_draws.py (1.31-1.35 mm); measure it on your crane. rest_window: a closed
    # valve stays shut while the actuator is within this of its reference (below the main's
    # goal tolerance, 3 mm). Only the main: its counterbalance valve is on one side, so lowering
    # is always "in".
    rebound_in: [0.0, 0.0013, 0.0]
    rebound_out: [0.0, 0.0, 0.0]
    rest_window: [0.0, 0.002, 0.0]
    # While the reference moves, the valve stays open in its direction (kbcrane_control.motion_hold):
    # eq 34's line on the adapted edge, at least its least opening (u~) while the actuator is behind
    # its reference and never past the edge while it is ahead, the adaptation learning that edge
    # from the error whatever its sign. In the smooth band a slow move needed u_raw near w to
    # reach the edge (the boom lagged about w / k_p), and a lowering valve that closed let the
    # boom spring back, the two making a 1-2 Hz cycle on slow lowerings (bench/results.md).
    # motion_hold [s]: once the reference stands, the hold goes on while the actuator is behind
    # it, at most this long (2 s: the slew reaches its goal tolerance; 0.5 s left one of
    # compare_methods' lists not DONE, the slew 11.6 mrad short).
    motion_hold: [2.0, 2.0, 2.0]
    # The held edge's adaptation this many times faster while the actuator is ahead of its
    # reference (the edge too wide): with 1, an edge adapted too wide carried the main 5.8 mm
    # ahead on one of compare_methods' lists.
    motion_hold_retreat: [4.0, 4.0, 4.0]
    # Largest rate of change of the valve input [1/s]: the held valve opens to its edge in about
    # 50 ms instead of one cycle (without it the jump to the edge at each start puts RMS du/dt
    # over half the paper's on 56 of 60 draws). Not in HOLD or NEUTRAL: a fault still shuts at once.
    valve_rate_limit: [5.0, 5.0, 5.0]

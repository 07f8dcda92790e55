# Preset: a payload hanging on the hook (issue 18), an override of hmf2020k4.yaml.
#
# An override file, not a whole crane: give it after the crane file, with the rope's length
# (rope_length in /**, read by the path generator for the pendulum's period), e.g.
#   scripts/demo.sh --payload-on-rope 3 --override hanging_load.yaml
#   scripts/run_sim.sh --override hanging_load.yaml --override my_rope.yaml
#   ROS-free: load_with_overrides(node_name, None, ["hanging_load.yaml"])  (kbcrane_base.params_file)
#
# It turns on, beyond the paper:
#   - the path generator's sway_suppression with sway_method spacing+zv_fit: each actuator's
#     slow-down a whole number of pendulum periods after its speed-up, then the ZV shaper on
#     every actuator (spacing+zv) while the plan stays within sway_time_factor (1.2) of the
#     paper's time; past that, the shortest segments shape only the booms, within the slew's
#     time (spacing+zv_booms). On a long boom move only ZV on every actuator cancels the radial
#     swing; on a short one it would cost the most time (bench/results.md, 'Hanging payload');
#   - the controller's acceleration feed-forward lead (issue 17's ff_lead): the slew and the
#     booms follow a segment's start instead of being held back by their counterbalance valves;
#   - the controller's sway feedback: the slew follows the load's tangential swing, which damps
#     it (needs payload_state: the sim publishes it with a rope; on the real crane a sensor on
#     the hook, src/kbcrane_hw/README.md);
#   - the controller's valve hold in the direction of motion (issue 17's motion_hold, as in
#     beyond_paper.yaml): a boom lowering slowly no longer closes its valve and springs back.
# Every value here is an ASSUMPTION chosen by measurement on the sim (bench/bench_sway.py,
# 3 m and 200 kg; bench/results.md, 'Hanging payload'), not from the paper.

/**/kbcrane_path_node:
  ros__parameters:
    sway_suppression: true
    sway_method: spacing+zv_fit
    sway_time_factor: 1.2

/**/kbcrane_control_node:
  ros__parameters:
    # Acceleration feed-forward lead [s]: eq 29's v_ref becomes v_ref + tau * a_ref. The booms'
    # 0.3 s (issue 17's preset: 0.05) halved the radial swing a segment's start leaves.
    ff_lead: [0.45, 0.3, 0.3]
    # Slew velocity added per rad of the rope's tangential angle [1/s]: R k = 0.8-1.9 m/s per
    # rad over the working radius R of 2.6-6.2 m (damping ratio R k / (2 L omega_p) about
    # 0.07-0.17 on a 3 m rope). Measured flat from 0.25 to 0.35; 0.5 (R k up to 3.1) left 0.46
    # of the paper's sway where 0.4 left 0.25 (none: 0.81).
    sway_feedback_gain: 0.3
    # Bound of the added slew velocity [rad/s]: a fifth of the slew's top speed (Table 2).
    sway_feedback_limit: 0.02
    # The valve held open in the direction of motion (issue 17's option, kbcrane_control.motion_hold;
    # the values of beyond_paper.yaml): on a slow lowering the smooth band let the valve close and
    # the boom spring back through its counterbalance valve, a jolt at the tool that swung the load
    # radially (bench/results.md, 'Hanging payload'). 16 of 21 draws meet the quarter with it, 14
    # without.
    motion_hold: [2.0, 2.0, 2.0]
    motion_hold_retreat: [4.0, 4.0, 4.0]
    valve_rate_limit: [5.0, 5.0, 5.0]

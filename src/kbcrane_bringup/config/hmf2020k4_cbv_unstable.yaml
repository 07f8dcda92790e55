# Variant of hmf2020k4.yaml: the same crane with badly matched counterbalance valves.
#
# An override file, not a whole crane: give it after the crane file, e.g.
#   kbcrane_sim_node --ros-args --params-file hmf2020k4.yaml --params-file hmf2020k4_cbv_unstable.yaml
#   run scripts: --override FILE
#   ROS-free: params = load_node_params("kbcrane_sim_node")
#             params.update(load_node_params("kbcrane_sim_node", FILE, include_shared=False))
#             SimParams.from_params(params)            (kbcrane_base.params_file)
#
# With the pilot ratio and poppet lag the sim had before issue 16 (3:1, 20 ms), the pilot
# feedback of a metering counterbalance valve (fed-line pressure -> CB opening -> outflow of the
# overrunning chamber) is unstable: whenever main and knuckle move together, the crane falls into
# a self-excited oscillation of the coupled main/knuckle mode (about 15 rad/s, 2.4 Hz) that the
# valves' constant openings do not cause, as real cranes with CB valves of too high a pilot ratio
# for the load do. Kept for the robustness work (controller and path against an oscillating
# plant). docs/sim-fidelity.md has the mechanism and the figures; the test
# src/kbcrane_sim/test/test_steady_motion.py checks that this file still reproduces it.

/**/kbcrane_sim_node:
  ros__parameters:
    cb_pilot_ratio: [3.0, 3.0, 3.0]
    cb_time_constant: 0.02

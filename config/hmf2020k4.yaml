# kbcrane parameters for the HMF 2020K4 loader crane (Jensen, Ebbesen, Hansen 2020).
# One ROS 2 parameters file for the whole graph: "/**" holds what every node shares,
# then one section per node. Every node validates its values at start and names the bad one.
#
# Actuator space (paper eq 14): x = [theta_s, x_m, x_k]
#   slew    [rad] angle of the slew column (rack and pinion; proportional to the slew cylinder)
#   main    [m]   pin-to-pin length of the main cylinder
#   knuckle [m]   pin-to-pin length of the knuckle cylinder
# Sign convention: "out" = extending / positive velocity, "in" = retracting / negative.
#
# Values marked ASSUMPTION are not in the paper; they are plausible for an HMF 2020K4 and must
# be measured on the real crane before use.

/**:
  ros__parameters:
    actuator_names: [slew, main, knuckle]
    actuator_units: [rad, m, m]
    # Table 2: top speed per direction at full valve opening [rad/s, m/s, m/s].
    v_max_out: [0.1, 0.032, 0.036]
    v_max_in: [0.1, 0.046, 0.047]
    # Eq 9: the path generator plans with u_threshold * v_max so the controller has headroom.
    u_threshold: 0.8
    # Table 1: low estimates of the natural frequencies [rad/s]; eq 17 gives a_max from them.
    omega_n: [1.0, 4.0, 5.0]
    # Position limits the path generator enforces [rad, m, m].
    # ASSUMPTION: slew +-1.5 rad; main 1.32..1.68 m and knuckle 1.22..1.58 m (cylinder end
    # stops 0.02 m further out, see kbcrane_sim_node), i.e. +-0.18 m about mid-stroke.
    position_min: [-1.5, 1.32, 1.22]
    position_max: [1.5, 1.68, 1.58]

/**/kbcrane_path_node:
  ros__parameters:
    # Rate of the setpoint stream [Hz] (see README for the measurement behind it).
    publish_rate_hz: 1000.0
    # Goals with more waypoints are rejected.
    max_waypoints: 10000
    # A goal is rejected when no actuator_state arrived within this time [s].
    state_timeout: 0.5
    # Optional pump-flow budget (beyond the paper): 0 disables it.
    # ASSUMPTION: pump 60 L/min = 1.0e-3 m^3/s; cylinder areas below.
    pump_flow_max: 0.0
    # Effective area per direction [m^2 for cylinders; m^3/rad for the slew: flow per rad/s].
    # ASSUMPTION: main bore 125 mm / rod 70 mm, knuckle bore 110 mm / rod 55 mm,
    # slew rack 2 x 80 mm plungers on a 0.1 m pinion radius.
    area_out: [5.03e-4, 1.227e-2, 9.50e-3]
    area_in: [5.03e-4, 8.42e-3, 7.13e-3]

/**/kbcrane_control_node:
  ros__parameters:
    # Table 4: proportional gains [1/rad, 1/m, 1/m] (eq 29).
    k_p: [4.68, 4.72, 19.71]
    # Table 5: valve deadband per direction (eq 34). u+ > 0, u- < 0.
    deadband_out: [0.23, 0.24, 0.21]
    deadband_in: [-0.26, -0.22, -0.31]
    # Eq 34: small deadband u~ so a valve can stay closed.
    u_tilde: 0.01
    # Per actuator: false where the valve driver compensates its own deadband.
    deadband_compensation: [true, true, true]
    # Extrapolate the setpoint with its velocity at most this far [s]; then hold.
    extrapolation_horizon: 0.005
    # Setpoint older than this [s]: hold position (P only) and WARN.
    setpoint_timeout: 0.1
    # Actuator state older than this [s]: every valve exactly 0 and ERROR.
    state_timeout: 0.02
    # A fresh setpoint must be within this distance of the measured position to resume
    # after a state fault [rad, m, m].
    resume_tolerance: [0.02, 0.005, 0.005]
    control_rate_hz: 1000.0
    # Real-time scheduling of the loop thread (applied where the OS permits): 0 = off.
    rt_priority: 0
    # CPU to pin the loop thread to; -1 = no affinity.
    cpu_affinity: -1

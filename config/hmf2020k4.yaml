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

/**/kbcrane_hw_node:
  ros__parameters:
    # python-can bus: interface (socketcan, pcan, kvaser, virtual, udp_multicast, ...), channel
    # and bitrate default to socketcan / can0 / 500000 and are deliberately NOT set here: a
    # node's own section in a params file overrides command-line `-p` values (rcl applies the
    # "/**" overrides first), so run_hw.sh's `-p interface:=... -p channel:=...` would be lost.
    # SocketCAN's bitrate is set with `ip link set can0 type can bitrate 500000` (README).
    # Protocol description ('' = config/kbcrane_io.dbc); frame IDs -1 = as in the DBC.
    dbc_path: ""
    command_id: -1
    sensor_id: -1
    status_id: -1
    # DBC signals per actuator, in actuator_names order.
    command_signals: [ValveSlew, ValveMain, ValveKnuckle]
    position_signals: [SlewAngle, MainStroke, KnuckleStroke]
    valid_signals: [SlewValid, MainValid, KnuckleValid]
    # SENSOR_POS carries sensor-native values (slew angle [rad], cylinder stroke from fully
    # retracted [m]); actuator space is x = position_offset + position_sign * value.
    # ASSUMPTION: retracted pin-to-pin lengths 1.30 m (main) and 1.20 m (knuckle) = the end
    # stops 0.02 m beyond position_min (see /**); measure them on the crane.
    position_offset: [0.0, 1.30, 1.20]
    position_sign: [1.0, 1.0, 1.0]
    # Alive counter: +1..+max_counter_jump accepted (up to max_counter_jump - 1 lost frames).
    # ASSUMPTION: 5 tolerates the few-ms stalls of a loaded 2-core PC; data age is bounded by
    # sensor_timeout anyway.
    max_counter_jump: 5
    # Watchdogs [s] (issue 6): no valve_command for 50 ms, no valid sensor frame for 20 ms.
    command_timeout: 0.05
    sensor_timeout: 0.02
    # The I/O module's sample period [s] (velocity = filtered difference over it).
    sensor_period: 0.001
    velocity_cutoff_hz: 20.0
    # Consecutive good frames / sends that clear a sensor or bus fault.
    recover_frames: 20
    # No IO_STATUS heartbeat this long [s]: WARN.
    status_timeout: 0.5
    # Bus recovery: reopen after this many consecutive send failures, or at once when the
    # interface is gone; then retry every reopen_period [s].
    reopen_after_errors: 20
    reopen_period: 0.5
    # FOREIGN_COMMANDER (VALVE_CMD frames this node did not send) clears after this long [s].
    foreign_timeout: 0.5
    # Loop thread: rate [Hz], real-time priority (0 = off), CPU (-1 = any).
    loop_rate_hz: 1000.0
    rt_priority: 0
    cpu_affinity: -1
    # valve_command publisher count check period [s] (graph query, off the loop).
    publisher_check_period: 0.05
    diagnostics_period: 0.5

/**/kbcrane_can_emulator:
  ros__parameters:
    # CAN-side I/O module emulator (not a ROS node; reads this section itself).
    interface: udp_multicast
    channel: 239.74.163.2
    # Crane model: sim (kbcrane_sim) or ideal (eq 8 with a first-order spool lag).
    plant: sim
    sample_period: 0.001
    # Own command watchdog [s]: valves to 0 without a valid VALVE_CMD; above the node's 50 ms.
    # ASSUMPTION: 100 ms, a common I/O-module setting; set the real module's the same.
    cmd_timeout: 0.1
    status_period: 0.1
    supply_voltage: 24.0

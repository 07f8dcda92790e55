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
    # Effective area per direction: A_a extending, A_b retracting [m^2; slew m^3/rad, the flow
    # per rad/s]. The sim derives Q_max = v_max * area (eq 8 with Table 2); the path generator's
    # optional pump-flow budget uses them too.
    # ASSUMPTION: main bore 125 mm / rod 70 mm, knuckle bore 110 mm / rod 55 mm,
    # slew rack 2 x 80 mm plungers on a 0.1 m pinion radius.
    area_out: [5.03e-4, 1.227e-2, 9.50e-3]
    area_in: [5.03e-4, 8.42e-3, 7.13e-3]
    # Rope from the tool point to a hanging payload [m] (beyond the paper: its future work). The
    # sim swings payload_mass on it as a pendulum (payload_state topic); the path generator's
    # sway_suppression plans segments for its period 2 pi sqrt(L / g). 0 = the payload rigid at
    # the tool point (the paper). May be changed while running (a winch): the sim at once, the
    # path generator from the next goal.
    rope_length: 0.0

/**/kbcrane_path_node:
  ros__parameters:
    # Rate of the setpoint stream [Hz]. Measured (bench/bench_path.py, 2 cores, 1 kHz
    # actuator_state in, node following a goal): 250 Hz: node 8 % CPU, receive gaps p99
    # 5.6 ms; 500 Hz: 12 %, p99 3.4 ms; 1000 Hz: 19 %, p99 2.0 ms. The controller extrapolates a
    # setpoint with its velocity for up to extrapolation_horizon (20 ms, see the controller's
    # section); at 500 Hz the p99 gap (3.4 ms) is far inside it and the extrapolation error is
    # a_max dt^2 / 2 < 1e-7 m, while 1 kHz would cost the 2-core graph 7 % more CPU for no accuracy.
    publish_rate_hz: 500.0
    # Goals with more waypoints are rejected.
    max_waypoints: 10000
    # No actuator_state within this time [s]: a goal is rejected, a running goal is ABORTED
    # (the last setpoint is held, re-anchored to the measured position once state returns).
    state_timeout: 0.5
    # Goal supervision, as joint_trajectory_controller's constraints; per actuator
    # [rad, m, m], an entry of 0 turns that check off for that actuator.
    # path_tolerance: while a goal runs (moving, settling or stopping), |setpoint - measured|
    # above it ends the goal ABORTED and the setpoint holds the *measured* position, so a
    # controller whose state watchdog went neutral (it resumes only from a setpoint near the
    # measured position) takes over again without a jump.
    # ASSUMPTION: 2.5x (slew) and 3x (cylinders) the paper's tracking errors (< 0.04 rad,
    # < 0.01 m, Section 5.2; closed loop on the sim core: 0.016 rad, 0.007 m, 0.003 m): never
    # reached while the crane follows, reached 1.25 s (slew) / 0.8-1.2 s (cylinders) after it
    # stops while the setpoint runs at the derated top speed.
    path_tolerance: [0.1, 0.03, 0.03]
    # goal_tolerance: when the plan's time is over the goal stays MOVING ("settling") until
    # every |last waypoint - measured| is below it, then DONE. It must exceed the controller's
    # closed-valve band |e| < u~ / k_p (eq 34 with Table 4: 2.1 mrad, 2.1 mm, 0.5 mm), where the
    # valves close and the error stops shrinking, plus sensor noise and quantization (0.1 mrad,
    # 0.01 mm). ASSUMPTION: slew 0.01 rad, as the slew still lags or rings about 4 mrad at the
    # plan's end (closed loop on the sim core, kbcrane_control.tuning.closed_loop);
    # cylinders 3 mm = main's band + 0.9 mm, the same for the knuckle (measured at the plan's
    # end: 0.3-0.6 mm on both).
    goal_tolerance: [0.01, 0.003, 0.003]
    # goal_time [s]: not within goal_tolerance this long after the plan's end: ABORTED (the last
    # waypoint stays held either way); 0 = no limit. ASSUMPTION: 3 s. The P loop closes an end
    # error with the time constant 1 / (k_p v_max), slowest on main (4.6-6.6 s), so 3 s allows
    # an end error up to ~1.6 x goal_tolerance; the measured end errors are inside at once, and
    # a crane that cannot get there is reported after 3 s rather than never.
    goal_time: 3.0
    # stopped_velocity_tolerance [rad/s, m/s]: DONE also needs every |measured velocity| below
    # it (joint_trajectory_controller's stopped_velocity_tolerance, one sample as there); 0 = off.
    # Off here because the sim's velocity (the 20 Hz filtered 1 kHz difference, as the I/O
    # module's) is noise at standstill: 3-20 s into a hold, valves closed and the slew within
    # 0.5 mrad, |v| p50 8.3 / p99 31 mrad/s on slew, p99 1.6 mm/s on main and knuckle (measured,
    # sim graph, 2026-12-17). A tolerance below that passes on a lucky sample, and a ringing boom
    # passes at its zero crossings. With a cleaner velocity (an encoder, a flow-based estimate) set
    # it above that sensor's noise.
    stopped_velocity_tolerance: [0.0, 0.0, 0.0]
    # Sway suppression (beyond the paper: its future work): segment profiles that leave a payload
    # on the rope (rope_length, /**) no residual sway; false = the paper's segments. May be
    # changed while running (with rope_length), taking effect at the next goal. README 'Hanging payload'.
    sway_suppression: false
    # How: zvd (default: ZVD shaper, +1 pendulum period per segment), zv (+1/2 period), ramps
    # (ramps of whole periods), ramps+zv, spacing (each actuator's ramps whole periods apart: the
    # least added time, the most sway left), spacing+zv, spacing+zv_booms (spacing on the slew,
    # zv on the booms within the same time), spacing+zv_fit (spacing+zv while the plan stays
    # within sway_time_factor of the paper's time, else spacing+zv_booms on its shortest
    # segments: hanging_load.yaml's); measured in the closed loop: README 'Hanging payload'.
    sway_method: zvd
    # spacing+zv_fit's bound on the plan's time, times the paper's [-], >= 1. ASSUMPTION: 1.2
    # (issue 18's target). May be changed while running, taking effect at the next goal.
    sway_time_factor: 1.2
    # Optional pump-flow budget (beyond the paper): 0 disables it.
    # ASSUMPTION: pump 60 L/min = 1.0e-3 m^3/s; cylinder areas area_out / area_in in /**.
    pump_flow_max: 0.0
    # Real-time scheduling of the setpoint loop thread (applied where the OS permits): 0 = off.
    rt_priority: 0
    # CPU to pin the setpoint loop thread to; -1 = no affinity.
    cpu_affinity: -1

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
    # Options beyond the paper (issue 17: deadband_band, deadband_adapt_rate, deadband_adapt_max,
    # ff_lead) are absent here, i.e. off: this file is the paper's method. beyond_paper.yaml beside
    # it turns them on (--override beyond_paper.yaml; README "Compared with the paper's method").
    # Sway feedback (beyond the paper, issue 18): slew velocity added per rad of the rope's
    # tangential angle on payload_state [1/s], bounded by sway_feedback_limit [rad/s]; 0 = off
    # (the paper). hanging_load.yaml beside it turns it on; README 'Hanging payload'.
    sway_feedback_gain: 0.0
    sway_feedback_limit: 0.02
    # ASSUMPTION: a tangential rope angle above this [rad] stops the feedback until its
    # parameters are set again (ERROR on /diagnostics): a hook sensor with the wrong sign makes
    # the feedback drive the swing (0.45 rad on the sim), the feedback itself leaves <= 0.028.
    sway_feedback_max_angle: 0.06
    # ASSUMPTION: payload_state (100 Hz) older than this [s] drops the feedback (WARN).
    sway_timeout: 0.1
    # Extrapolate the setpoint with its velocity at most this far [s]; beyond it x_ref is held
    # with v_ref = 0. Measured on the sim demo (500 Hz setpoints): 16 setpoint gaps over 5 ms in
    # 115 s, none over 10 ms; with a 5 ms horizon each dropped the feed-forward for a cycle and
    # the valve command dipped from ~0.8 to ~0 and back (36 steps |du| > 0.1). 20 ms rides
    # through them; extrapolating a trapezoid that far errs by a_max t^2 / 2 < 3 um, and a
    # path node that dies mid-move is followed for at most v_max * 20 ms (1.6 mrad, 0.9 mm)
    # before the hold.
    extrapolation_horizon: 0.02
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

/**/kbcrane_sim_node:
  ros__parameters:
    # Hydraulic-mechanical simulation of the crane (paper Section 3, eqs 2-13). Valve flows are
    # derived, not configured: Q_max_out = v_max_out * area_out, Q_max_in = v_max_in * area_in
    # (eq 8 with Table 2), so the simulated top speeds are Table 2's.
    # --- timing
    dt: 0.001                       # fixed step [s]; the node advances one step per tick
    substeps: 1                     # integrator substeps per step (1 is stable, see bench_sim)
    publish_rate_hz: 1000.0         # actuator_state rate [Hz] (real time = 1 / dt)
    command_timeout: 0.05           # valve_command watchdog [s] (as on the hardware node)
    seed: 0                         # sensor-noise seed
    # initial_position: [0.0, 1.5, 1.4]  # default when absent: the middle of each position range
    # Real-time scheduling of the loop thread (applied where the OS permits): 0 = off.
    rt_priority: 0
    cpu_affinity: -1
    # --- valves (eqs 7-8). A_a = area_out, A_b = area_in come from /** (shared with the path
    # generator's flow budget), so Q_max = v_max * area gives Table 2's speeds.
    # Table 5 as the valves' own spool overlap: no flow inside, linear flow beyond (eq 34 undoes it).
    valve_deadband_out: [0.23, 0.24, 0.21]
    valve_deadband_in: [-0.26, -0.22, -0.31]
    # ASSUMPTION: spool first-order lag [s].
    spool_time_constant: [0.05, 0.05, 0.05]
    compensator_pressure: 10.0e5    # p_set of eq 7 [Pa], 10 bar (paper)
    # ASSUMPTION: load-sensing pump top pressure [Pa]; above supply - p_set the flow falls.
    supply_pressure: 250.0e5
    # ASSUMPTION: drop over the return (meter-out) edge at full opening and full flow [Pa].
    meter_out_pressure_drop: 10.0e5
    # ASSUMPTION: motor spool: in neutral A and B vent to tank (so the CB pilots close) through
    # this fraction of the full return-edge conductance (1: a chamber without a CB valve is
    # at tank pressure while holding; much less leaves it half trapped, see bench_sim).
    neutral_vent_ratio: 1.0
    # Orifice law blends from laminar to turbulent around this pressure [Pa] (numerical).
    orifice_transition_pressure: 0.5e5
    # --- cylinders (eqs 3-6)
    # ASSUMPTION: effective bulk modulus of oil, hoses and cylinder walls [Pa].
    bulk_modulus: 0.7e9
    # ASSUMPTION: chamber volume at the stroke end, hoses and fittings included [m^3]
    # (knuckle: about 6 m of 3/4" hose along the main boom per side).
    dead_volume_a: [1.0e-3, 1.5e-3, 2.0e-3]
    dead_volume_b: [1.0e-3, 1.2e-3, 2.0e-3]
    # End stops just beyond the position limits of /** [rad, m, m].
    stop_min: [-1.6, 1.30, 1.20]
    stop_max: [1.6, 1.70, 1.60]
    # ASSUMPTION: piston-seal leakage a -> b [m^3/(s Pa)]; 1e-14 ~ 0.005 L/min at 80 bar.
    internal_leakage: [1.0e-14, 1.0e-14, 1.0e-14]
    # ASSUMPTION: trapped pressure of the lighter chamber behind counterbalance valves at reset.
    rest_pressure: 20.0e5
    # --- counterbalance valves (eqs 10-13): slew and knuckle double, main on chamber a only.
    cb_side_a: [true, true, true]
    cb_side_b: [true, false, true]
    # ASSUMPTION: crack pressures [Pa], 1.3 x the highest holding pressure in the position box
    # with the rated payload (about 500 kg with these areas: knuckle 207 bar at worst).
    # Above crack the CB valve relieves: an overloaded boom sinks.
    cb_crack_pressure_a: [100.0e5, 280.0e5, 280.0e5]
    cb_crack_pressure_b: [100.0e5, 280.0e5, 280.0e5]
    # ASSUMPTION: pilot ratio rho of eqs 10, 12 (the paper gives none). The pilot path (fed
    # line -> CB opening -> outflow of the overrunning chamber) is a pressure feedback whose
    # gain grows with rho; at 3:1 it drives a self-excited oscillation of the metering CB
    # valves that grows into a limit cycle of the coupled main/knuckle mode whenever main and
    # knuckle move together (docs/sim-fidelity.md; hmf2020k4_cbv_unstable.yaml keeps it).
    # Low ratios are the usual choice for unstable loads such as long booms (more stable, at
    # the price of a higher pilot, i.e. pump, pressure when lowering: (p_crack - p_load) /
    # (rho + A_b / A_a), below 130 bar here). Main and knuckle 1.5:1; the slew 1.2:1, whose
    # CB valves meter its inertia whenever it brakes or moves slowly (at 3:1 it moves in
    # stick-slip below ~20 % of top speed, at 1.5:1 its moving mode is barely damped).
    cb_pilot_ratio: [1.2, 1.5, 1.5]
    cb_delta_p: 10.0e5              # closed to fully open [Pa], 10 bar (paper)
    # ASSUMPTION: poppet first-order lag [s] and drop when fully open at full flow [Pa]. The
    # lag is phase lag inside the pilot feedback loop: from ~50 ms on it destabilizes the
    # loop again; 10 ms (a small cartridge poppet) rather than 20 ms gives margin against it
    # with a payload, where a motion started at the upper poses comes closest (docs/sim-fidelity.md).
    cb_time_constant: 0.01
    cb_open_pressure_drop: 5.0e5
    # --- friction in actuator space: stiction, Coulomb [N m, N, N], viscous [N m s/rad, N s/m]
    # ASSUMPTION (seal and slew-bearing friction). The viscous part lumps seal and structural
    # damping (the model's booms are rigid, paper Section 3; seal friction alone, ~1e4 N s/m,
    # leaves the coupled main/knuckle mode and CB lowering oscillating). Set for the modes
    # *while moving*, where the metering CB valves are part of them: main / knuckle 4e5 / 6e5
    # N s/m keep the coupled main/knuckle mode (16-22 rad/s then) at a damping ratio of about
    # 0.05 or more over the workspace, so a started motion rings out in about a second and a
    # payload (250 kg) does not tip it into the CB limit cycle. Main not higher: at 5e5 a main
    # cylinder stopped by stiction after its ring-down kept a force imbalance so close to the
    # stiction that the piston-seal leakage tipped it over, a 0.1-0.4 mm slip 1-3 s after its
    # valve closed. The slew 2e4 N m s/rad (damping ratio
    # ~0.2 with valves closed) damps its ~4 rad/s mode, which the P loop's start from the
    # deadband excites, and it still rings when its valve closes (docs/sim-fidelity.md).
    friction_static: [600.0, 3000.0, 2500.0]
    friction_coulomb: [400.0, 2000.0, 1600.0]
    friction_viscous: [2.0e4, 4.0e5, 6.0e5]
    # --- mechanics: slew column (rack and pinion), main and knuckle booms in the vertical plane
    gravity: 9.81
    column_inertia: 300.0           # ASSUMPTION [kg m^2] about the slew axis
    main_hinge_offset: 0.3          # ASSUMPTION [m] from the slew axis
    main_hinge_height: 2.0          # ASSUMPTION [m] above the base
    main_boom_mass: 700.0           # paper Section 3
    main_boom_length: 2.4           # paper Section 3
    main_boom_cog: 1.2              # ASSUMPTION (uniform boom: 700 * 2.4^2 / 3 = 1344 ~ 1350)
    main_boom_inertia: 1350.0       # paper Section 3, about the main hinge
    # ASSUMPTION: knuckle boom with the telescopic extensions retracted (the paper omits them).
    knuckle_boom_mass: 800.0
    knuckle_boom_length: 3.5        # knuckle hinge to tool point [m]
    knuckle_boom_cog: 1.6
    knuckle_boom_inertia: 2900.0    # about the knuckle hinge [kg m^2]
    # ASSUMPTION: each linkage as an equivalent pin triangle [a, b, phi0]: cylinder length
    # x^2 = a^2 + b^2 - 2 a b cos(phi), joint angle = phi - phi0 [m, m, rad]. Main: elevation
    # 2..74 deg over the stops; knuckle: relative angle -101..+5 deg (extending unfolds).
    main_linkage: [0.35, 1.45, 0.9844]
    knuckle_linkage: [0.25, 1.40, 2.3544]
    payload_mass: 0.0               # payload [kg]: at the tool point, or on the rope (rope_length, /**)
    # ASSUMPTION: damping ratio of the rope pendulum (air drag, rope and hook friction; light).
    rope_damping: 0.005
    # --- sensors (ASSUMPTION): quantization, white noise, delay, filtered-difference velocity
    position_resolution: [1.0e-4, 1.0e-5, 1.0e-5]
    position_noise: [1.0e-4, 5.0e-6, 5.0e-6]
    pressure_resolution: 0.01e5
    pressure_noise: 0.2e5
    sample_delay: 0.001             # [s]
    velocity_filter_hz: 20.0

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
    # Alive counter: +1..+max_counter_jump accepted (up to max_counter_jump - 1 lost frames,
    # counted as sensor_frames_lost); a repeated counter (frozen sender) is always an error.
    # 10 tolerates the stalls of an emulator on a loaded 2-core PC (measured: 5 did not); the
    # data's age is bounded by sensor_timeout (20 ms) anyway.
    max_counter_jump: 10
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

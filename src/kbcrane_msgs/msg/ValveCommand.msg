# Valve inputs from the controller, one per actuator in configured actuator order.
std_msgs/Header header
# Valve input sent to the valves, -1..1 (1 = fully open "out"/extending), after deadband
# compensation (paper eq 34). Exactly 0 means the spool is commanded to neutral.
float64[] u
# Controller output of paper eq 29 before deadband compensation, -1..1.
float64[] u_raw
# Controller state: one of the constants below.
uint8 state
uint8 STATE_RUN=0
uint8 STATE_HOLD=1
uint8 STATE_NEUTRAL=2
# What the controller used this cycle, as joint_trajectory_controller's controller_state shows
# desired and error (for plots and diagnosis; the valve nodes read only u):
# position reference x_ref of eq 29 [rad, m]: the setpoint extrapolated to now (RUN) or the hold
# anchor, the last commanded reference (HOLD); NaN in NEUTRAL.
float64[] position_reference
# Velocity reference v_ref of eq 29, the feed-forward term [rad/s, m/s]; 0 in HOLD and NEUTRAL.
float64[] velocity_reference
# Position error e = x_ref - x of eq 29 on the measured position used [rad, m]; NaN in NEUTRAL.
float64[] position_error

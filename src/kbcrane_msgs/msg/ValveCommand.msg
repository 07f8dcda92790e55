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

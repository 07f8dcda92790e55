# Position and velocity reference for every actuator, from the path generator (paper eqs 27-28).
# header.stamp: the time this setpoint refers to (the controller extrapolates from it).
std_msgs/Header header
# Position reference x_ref per actuator [rad or m], configured actuator order.
float64[] position
# Velocity reference v_ref per actuator [rad/s or m/s]; zero when holding.
float64[] velocity
# Goal this setpoint belongs to (0 = no goal yet, holding the start position).
uint32 goal_id
# Zero-based index of the segment being run (segment k goes from waypoint k-1, or the start, to waypoint k).
uint32 segment
# True while a goal is being followed or a stop is decelerating; false when holding.
bool moving

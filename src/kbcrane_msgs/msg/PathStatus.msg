# State of the path generator.
uint8 IDLE=0
uint8 MOVING=1
uint8 STOPPING=2
uint8 DONE=3
uint8 ABORTED=4
uint8 REJECTED=5
std_msgs/Header header
uint8 state
# Goal the state refers to (0 before the first goal).
uint32 goal_id
# Zero-based segment being run, and the number of segments of the goal.
uint32 segment
uint32 segment_count
# Seconds since the goal started, and its planned total duration [s].
float64 elapsed
float64 planned
# Human-readable reason for the state (why rejected or aborted, etc).
string message

# One point in actuator space.
# position: one value per actuator, in the configured actuator order
#   (default hmf2020k4: slew [rad], main cylinder stroke [m], knuckle cylinder stroke [m]).
float64[] position

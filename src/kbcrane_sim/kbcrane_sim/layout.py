"""Index layout of the packed arrays the compiled kernel works on (one place, named).

``state[k, i, S_*]``: per crane k and actuator i. ``act[k, i, A_*]``: per-actuator
parameters. ``crane[k, C_*]``: per-crane parameters. Packing every copy's parameters lets
each of the K cranes of a batch differ (payload, deadband, friction, ...).
"""

from __future__ import annotations

# --- state per actuator
S_X = 0  #: position [rad or m]
S_V = 1  #: velocity [rad/s or m/s]
S_PA = 2  #: chamber-a pressure [Pa]
S_PB = 3  #: chamber-b pressure [Pa]
S_SPOOL = 4  #: spool position [-1, 1]
S_CBA = 5  #: counterbalance valve a opening [0, 1]
S_CBB = 6  #: counterbalance valve b opening [0, 1]
# The rope pendulum (rope_length > 0), stored per axis j of the slew-fixed frame in the rows
# of the actuator axis: state[k, j, S_ROPE] with j = 0 radial, 1 tangential, 2 vertical.
S_ROPE = 7  #: rope vector tool point -> payload, slew-fixed frame [m] (|rope| = rope_length)
S_ROPE_V = 8  #: its rate relative to the slew-fixed frame [m/s]
S_TOOL_V = 9  #: tool-point velocity in the column plane: j = 0 radial, 2 vertical [m/s] (j = 1 unused)
N_STATE = 10

# --- per-actuator parameters
A_AREA_A = 0
A_AREA_B = 1
A_QMAX_OUT = 2
A_QMAX_IN = 3
A_DB_OUT = 4
A_DB_IN = 5
A_SPOOL_ALPHA = 6  #: 1 - exp(-h / tau) for the substep h
A_V0_A = 7
A_V0_B = 8
A_STOP_MIN = 9
A_STOP_MAX = 10
A_K_RETURN_B = 11  #: full return-edge coefficient B->T (extending) [m^3/(s sqrt(Pa))]
A_K_RETURN_A = 12  #: full return-edge coefficient A->T (retracting)
A_CB_A = 13  #: 1.0 when a CB valve sits on chamber a
A_CB_B = 14
A_PCRACK_A = 15
A_PCRACK_B = 16
A_PILOT = 17
A_K_CB_A = 18  #: fully open CB valve a coefficient
A_K_CB_B = 19
A_F_STATIC = 20
A_F_COULOMB = 21
A_F_VISCOUS = 22
A_LEAK = 23
A_POS_RES = 24
A_POS_NOISE = 25
N_ACT = 26

# --- per-crane parameters
C_BETA = 0
C_P_SUPPLY = 1
C_P_SET = 2
C_VENT = 3
C_P_TRANS = 4
C_CB_DP = 5
C_CB_ALPHA = 6
C_G = 7
C_I_COLUMN = 8
C_R0 = 9
C_H0 = 10
C_M1 = 11
C_L1 = 12
C_C1 = 13
C_I1 = 14
C_M2 = 15
C_L2 = 16
C_C2 = 17
C_I2 = 18
C_MAIN_A = 19
C_MAIN_B = 20
C_MAIN_PHI0 = 21
C_KNUCKLE_A = 22
C_KNUCKLE_B = 23
C_KNUCKLE_PHI0 = 24
C_PAYLOAD = 25  #: payload rigid at the tool point [kg] (0 when it hangs on a rope)
C_P_RES = 26
C_P_NOISE = 27
C_VF_ALPHA = 28
C_MAIN_COS0 = 29  #: cos(phi0) of the main linkage (no trigonometry per step)
C_MAIN_SIN0 = 30
C_KNUCKLE_COS0 = 31
C_KNUCKLE_SIN0 = 32
C_ROPE_L = 33  #: rope length [m]; 0 = payload rigid at the tool point (C_PAYLOAD)
C_ROPE_MASS = 34  #: payload on the rope [kg] (0 when rope_length = 0)
C_ROPE_DAMP = 35  #: 2 zeta omega_p of the pendulum's light damping [1/s]
C_ROPE_INV_L = 36  #: 1 / rope length [1/m] (0 without a rope)
N_CRANE = 37

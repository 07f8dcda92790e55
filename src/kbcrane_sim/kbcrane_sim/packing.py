"""SimParams -> the packed float arrays of :mod:`kbcrane_sim.layout` the kernel reads."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from kbcrane_sim import layout as L

if TYPE_CHECKING:
    from kbcrane_sim.sim_params import SimParams


def substep(params: "SimParams") -> float:
    """Integrator step h = dt / substeps [s]."""
    return params.dt / params.substeps


def pack_actuators(params: "SimParams") -> np.ndarray:
    """Per-actuator parameters (3, N_ACT)."""
    h = substep(params)
    a = np.zeros((params.n, L.N_ACT))
    a[:, L.A_AREA_A] = params.area_out
    a[:, L.A_AREA_B] = params.area_in
    q_out = np.asarray(params.q_max_out)
    q_in = np.asarray(params.q_max_in)
    a[:, L.A_QMAX_OUT] = q_out
    a[:, L.A_QMAX_IN] = q_in
    a[:, L.A_DB_OUT] = params.valve_deadband_out
    a[:, L.A_DB_IN] = params.valve_deadband_in
    a[:, L.A_SPOOL_ALPHA] = [1.0 - math.exp(-h / tau) for tau in params.spool_time_constant]
    a[:, L.A_V0_A] = params.dead_volume_a
    a[:, L.A_V0_B] = params.dead_volume_b
    a[:, L.A_STOP_MIN] = params.stop_min
    a[:, L.A_STOP_MAX] = params.stop_max
    aa = np.asarray(params.area_out)
    ab = np.asarray(params.area_in)
    # Return edges sized for the full return flow at meter_out_pressure_drop: extending, the
    # oil leaving b is Q_max_out * A_b / A_a; retracting, the oil leaving a is Q_max_in * A_a / A_b.
    q_ret_b = q_out * ab / aa
    q_ret_a = q_in * aa / ab
    a[:, L.A_K_RETURN_B] = q_ret_b / math.sqrt(params.meter_out_pressure_drop)
    a[:, L.A_K_RETURN_A] = q_ret_a / math.sqrt(params.meter_out_pressure_drop)
    a[:, L.A_CB_A] = np.asarray(params.cb_side_a, dtype=float)
    a[:, L.A_CB_B] = np.asarray(params.cb_side_b, dtype=float)
    a[:, L.A_PCRACK_A] = params.cb_crack_pressure_a
    a[:, L.A_PCRACK_B] = params.cb_crack_pressure_b
    a[:, L.A_PILOT] = params.cb_pilot_ratio
    a[:, L.A_K_CB_A] = q_ret_a / math.sqrt(params.cb_open_pressure_drop)
    a[:, L.A_K_CB_B] = q_ret_b / math.sqrt(params.cb_open_pressure_drop)
    a[:, L.A_F_STATIC] = params.friction_static
    a[:, L.A_F_COULOMB] = params.friction_coulomb
    a[:, L.A_F_VISCOUS] = params.friction_viscous
    a[:, L.A_LEAK] = params.internal_leakage
    a[:, L.A_POS_RES] = params.position_resolution
    a[:, L.A_POS_NOISE] = params.position_noise
    return a


def pack_crane(params: "SimParams") -> np.ndarray:
    """Per-crane parameters (N_CRANE,)."""
    h = substep(params)
    c = np.zeros(L.N_CRANE)
    c[L.C_BETA] = params.bulk_modulus
    c[L.C_P_SUPPLY] = params.supply_pressure
    c[L.C_P_SET] = params.compensator_pressure
    c[L.C_VENT] = params.neutral_vent_ratio
    c[L.C_P_TRANS] = params.orifice_transition_pressure
    c[L.C_CB_DP] = params.cb_delta_p
    c[L.C_CB_ALPHA] = 1.0 - math.exp(-h / params.cb_time_constant)
    c[L.C_G] = params.gravity
    c[L.C_I_COLUMN] = params.column_inertia
    c[L.C_R0] = params.main_hinge_offset
    c[L.C_H0] = params.main_hinge_height
    c[L.C_M1] = params.main_boom_mass
    c[L.C_L1] = params.main_boom_length
    c[L.C_C1] = params.main_boom_cog
    c[L.C_I1] = params.main_boom_inertia
    c[L.C_M2] = params.knuckle_boom_mass
    c[L.C_L2] = params.knuckle_boom_length
    c[L.C_C2] = params.knuckle_boom_cog
    c[L.C_I2] = params.knuckle_boom_inertia
    c[L.C_MAIN_A], c[L.C_MAIN_B], c[L.C_MAIN_PHI0] = params.main_linkage
    c[L.C_KNUCKLE_A], c[L.C_KNUCKLE_B], c[L.C_KNUCKLE_PHI0] = params.knuckle_linkage
    # rope_length 0: the payload is a point mass at the tool point (the paper); > 0: it hangs
    # on the rope (mechanics.rope_*), and the rigid arm carries none of it.
    rope = params.rope_length > 0.0
    c[L.C_PAYLOAD] = 0.0 if rope else params.payload_mass
    c[L.C_ROPE_L] = params.rope_length
    c[L.C_ROPE_INV_L] = 1.0 / params.rope_length if rope else 0.0
    c[L.C_ROPE_MASS] = params.payload_mass if rope else 0.0
    c[L.C_ROPE_DAMP] = 2.0 * params.rope_damping * math.sqrt(params.gravity / params.rope_length) if rope else 0.0
    c[L.C_P_RES] = params.pressure_resolution
    c[L.C_P_NOISE] = params.pressure_noise
    c[L.C_VF_ALPHA] = 1.0 - math.exp(-2.0 * math.pi * params.velocity_filter_hz * params.dt)
    c[L.C_MAIN_COS0] = math.cos(params.main_linkage[2])
    c[L.C_MAIN_SIN0] = math.sin(params.main_linkage[2])
    c[L.C_KNUCKLE_COS0] = math.cos(params.knuckle_linkage[2])
    c[L.C_KNUCKLE_SIN0] = math.sin(params.knuckle_linkage[2])
    return c

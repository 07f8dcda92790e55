"""Valve flows, counterbalance valves and chamber pressures of one actuator (eqs 3-13).

Circuit per actuator (paper Figs 4, 6, 7): a pressure-compensated proportional valve with a
motor spool (A and B vent to tank in neutral, so the counterbalance pilots close), a
counterbalance (CB) valve on each loaded chamber (slew and knuckle both, main only on
chamber a), and the cylinder chambers with oil compressibility.

- Fed port: ``Q = Q_max * opening * compensator factor`` (eqs 7-8); into a chamber behind
  a CB valve through its check valve.
- Return port: chamber -> CB valve (if any) -> return edge of the spool -> tank, as two
  orifices in series. The CB opening follows eqs 10-13, ``u = clip((p_load + rho p_pilot -
  p_crack) / Delta p, 0, 1)``, through a first-order lag (the paper's first-order transfer
  function), with the fed line's pressure as pilot; in neutral the lines vent and a CB valve
  opens only as a relief (p_load > p_crack).
- Chambers (eqs 4-5): ``p' = beta (Q - V') / V`` with piston-seal leakage a -> b.

Stiffness: orifices near zero pressure drop and small volumes make the pressure equations
stiff, so each chamber is updated linearly implicitly in its own pressure (the orifice and
leakage derivatives), which is unconditionally stable for those terms; the mechanical-
hydraulic mode (tens of rad/s) is well inside the explicit limit at 1 ms.
"""

from __future__ import annotations

import math

import numpy as np

from kbcrane_base.jit import jit
from kbcrane_sim.layout import (
    A_AREA_A,
    A_AREA_B,
    A_CB_A,
    A_CB_B,
    A_K_CB_A,
    A_K_CB_B,
    A_K_RETURN_A,
    A_K_RETURN_B,
    A_LEAK,
    A_PCRACK_A,
    A_PCRACK_B,
    A_PILOT,
    A_QMAX_IN,
    A_QMAX_OUT,
    A_STOP_MAX,
    A_STOP_MIN,
    A_V0_A,
    A_V0_B,
    C_BETA,
    C_CB_ALPHA,
    C_CB_DP,
    C_P_SET,
    C_P_SUPPLY,
    C_P_TRANS,
    C_VENT,
    S_CBA,
    S_CBB,
    S_PA,
    S_PB,
    S_V,
    S_X,
)
from kbcrane_sim.valve import compensator_factor


@jit(inline=True)
def orifice(k: float, dp: float, p_trans: float) -> tuple[float, float]:
    """Flow and its derivative through an orifice ``Q = k sqrt(dp)``, laminar near dp = 0.

    Blended as ``Q = k dp / (dp^2 + p_t^2)^(1/4)``: turbulent for ``|dp| >> p_t``, linear
    (finite conductance) near zero, so the implicit update never divides by zero.

    :returns: ``(Q [m^3/s], dQ/d(dp) [m^3/(s Pa)])``.
    """
    if k <= 0.0:
        return 0.0, 0.0
    r = dp * dp + p_trans * p_trans
    r4 = math.sqrt(math.sqrt(r))
    return k * dp / r4, k * (0.5 * dp * dp + p_trans * p_trans) / (r * r4)


@jit(inline=True)
def series(k1: float, k2: float) -> float:
    """Coefficient of two square-root orifices in series."""
    if k1 <= 0.0 or k2 <= 0.0:
        return 0.0
    return k1 * k2 / math.sqrt(k1 * k1 + k2 * k2)


@jit(inline=True)
def clip01(v: float) -> float:
    if v < 0.0:
        return 0.0
    if v > 1.0:
        return 1.0
    return v


@jit(inline=True)
def update_hydraulics(st: np.ndarray, i: int, pa: np.ndarray, pc: np.ndarray, h: float, e: float) -> None:
    """Advance chamber pressures and CB openings of actuator ``i`` by ``h`` seconds, in place.

    :param st: the crane's state (N, N_STATE); position and velocity already advanced.
    :param pa: the crane's per-actuator parameters (N, N_ACT).
    :param pc: the crane's parameters (N_CRANE,).
    :param e: effective valve opening in [-1, 1] (after the deadband).
    """
    x = st[i, S_X]
    v = st[i, S_V]
    p_a = st[i, S_PA]
    p_b = st[i, S_PB]
    aa = pa[i, A_AREA_A]
    ab = pa[i, A_AREA_B]
    beta = pc[C_BETA]
    p_t = pc[C_P_TRANS]
    p_sup = pc[C_P_SUPPLY]
    va = pa[i, A_V0_A] + aa * (x - pa[i, A_STOP_MIN])
    vb = pa[i, A_V0_B] + ab * (pa[i, A_STOP_MAX] - x)

    # Counterbalance openings, eqs 10-13. The pilot is the fed line; in neutral both lines
    # vent, so only the relief function (load pressure above crack) can open a CB valve.
    has_a = pa[i, A_CB_A] > 0.0
    has_b = pa[i, A_CB_B] > 0.0
    rho = pa[i, A_PILOT]
    dpc = pc[C_CB_DP]
    alpha = pc[C_CB_ALPHA]
    ca = st[i, S_CBA]
    cb = st[i, S_CBB]
    if has_a:
        pilot = p_b if e < 0.0 else 0.0
        ca += (clip01((p_a + rho * pilot - pa[i, A_PCRACK_A]) / dpc) - ca) * alpha
    if has_b:
        pilot = p_a if e > 0.0 else 0.0
        cb += (clip01((p_b + rho * pilot - pa[i, A_PCRACK_B]) / dpc) - cb) * alpha
    st[i, S_CBA] = ca
    st[i, S_CBB] = cb

    q_in_a = 0.0
    q_in_b = 0.0
    if e > 0.0:
        q_in_a = pa[i, A_QMAX_OUT] * e * compensator_factor(p_a, p_sup, pc[C_P_SET])
        k_a = 0.0
        k_b = pa[i, A_K_RETURN_B] * e
        if has_b:
            k_b = series(k_b, pa[i, A_K_CB_B] * cb)
    elif e < 0.0:
        q_in_b = pa[i, A_QMAX_IN] * (-e) * compensator_factor(p_b, p_sup, pc[C_P_SET])
        k_b = 0.0
        k_a = pa[i, A_K_RETURN_A] * (-e)
        if has_a:
            k_a = series(k_a, pa[i, A_K_CB_A] * ca)
    else:
        k_a = pc[C_VENT] * pa[i, A_K_RETURN_A]
        k_b = pc[C_VENT] * pa[i, A_K_RETURN_B]
        if has_a:
            k_a = series(k_a, pa[i, A_K_CB_A] * ca)
        if has_b:
            k_b = series(k_b, pa[i, A_K_CB_B] * cb)

    q_out_a, dq_a = orifice(k_a, p_a, p_t)
    q_out_b, dq_b = orifice(k_b, p_b, p_t)
    leak = pa[i, A_LEAK]
    q_leak = leak * (p_a - p_b)

    # Eqs 4-5, linearly implicit in the chamber's own pressure.
    ga = beta / va
    f_a = ga * (q_in_a - q_out_a - q_leak - aa * v)
    j_a = -ga * (dq_a + leak)
    p_a += h * f_a / (1.0 - h * j_a)
    gb = beta / vb
    f_b = gb * (q_in_b - q_out_b + q_leak + ab * v)
    j_b = -gb * (dq_b + leak)
    p_b += h * f_b / (1.0 - h * j_b)

    # Anti-cavitation: the ports refill from tank (make-up checks), so no chamber goes below
    # tank pressure. A fed chamber cannot exceed the pump's top pressure.
    if p_a < 0.0:
        p_a = 0.0
    if p_b < 0.0:
        p_b = 0.0
    if e > 0.0 and p_a > p_sup:
        p_a = p_sup
    if e < 0.0 and p_b > p_sup:
        p_b = p_sup
    st[i, S_PA] = p_a
    st[i, S_PB] = p_b

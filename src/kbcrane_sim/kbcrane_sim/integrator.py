"""The fixed-step integrator: one compiled kernel advancing K cranes by whole steps.

Per substep h and crane, in this order (semi-implicit / symplectic Euler):

1. spool: exact first-order lag toward the command, then the deadband (valve.py);
2. mechanics: velocities from the forces at the current pressures (eq 3 and the actuator-
   space rigid-body model of mechanics.py), with friction and end stops as velocity-level
   constraints: an actuator whose friction (stiction when at rest, Coulomb when moving) can
   stop it within the step is held at exactly zero velocity; one at an end stop pushing
   into it is held there (inelastic stop). Held actuators are taken out of the coupled
   main/knuckle solve, so a cylinder on its stop does not drag the other one. This is the
   implicit treatment of the friction discontinuity: friction never reverses a velocity,
   so stick-slip is stable at any step;
3. positions from the new velocities, clipped at the end stops;
4. hydraulics with the new velocities (hydraulics.py, linearly implicit pressures);

5. the rope pendulum (rope_length > 0; :func:`rope_substep`) with the tool point's motion of
   this substep;

then the sensors once per step. Measured (tests and bench): stable with one substep at
1 ms for the default crane; ``substeps`` is there for stiffer variants.
"""

from __future__ import annotations

import math

import numpy as np

from kbcrane_base.jit import jit
from kbcrane_sim.hydraulics import update_hydraulics
from kbcrane_sim.layout import (
    A_AREA_A,
    A_AREA_B,
    A_DB_IN,
    A_DB_OUT,
    A_F_COULOMB,
    A_F_STATIC,
    A_F_VISCOUS,
    A_POS_NOISE,
    A_POS_RES,
    A_SPOOL_ALPHA,
    A_STOP_MAX,
    A_STOP_MIN,
    C_G,
    C_P_NOISE,
    C_P_RES,
    C_ROPE_DAMP,
    C_ROPE_INV_L,
    C_ROPE_L,
    C_ROPE_MASS,
    C_VF_ALPHA,
    S_PA,
    S_PB,
    S_ROPE,
    S_ROPE_V,
    S_SPOOL,
    S_TOOL_V,
    S_V,
    S_X,
)
from kbcrane_sim.mechanics import arm_dynamics
from kbcrane_sim.valve import effective_opening


@jit(inline=True)
def _held(v: float, v_trial: float, x: float, pa: np.ndarray, i: int, h_inv_mass: float) -> bool:
    """True when actuator i ends the step at rest: on a stop pushing into it, or stuck."""
    if x <= pa[i, A_STOP_MIN] and v_trial <= 0.0:
        return True
    if x >= pa[i, A_STOP_MAX] and v_trial >= 0.0:
        return True
    f = pa[i, A_F_STATIC] if v == 0.0 else pa[i, A_F_COULOMB]
    return abs(v_trial) <= h_inv_mass * f


@jit(inline=True)
def _integrate_position(st: np.ndarray, i: int, pa: np.ndarray, v_new: float, h: float) -> None:
    x = st[i, S_X] + h * v_new
    lo = pa[i, A_STOP_MIN]
    hi = pa[i, A_STOP_MAX]
    if x <= lo:
        x = lo
        if v_new < 0.0:
            v_new = 0.0
    elif x >= hi:
        x = hi
        if v_new > 0.0:
            v_new = 0.0
    st[i, S_X] = x
    st[i, S_V] = v_new


@jit(inline=True)
def _spool_and_force(ui: float, st: np.ndarray, pa: np.ndarray, i: int) -> tuple[float, float]:
    """Spool lag toward command ``ui`` (in place), the effective opening and eq 3's force."""
    if not (ui == ui):  # NaN: neutral
        ui = 0.0
    elif ui > 1.0:
        ui = 1.0
    elif ui < -1.0:
        ui = -1.0
    s = st[i, S_SPOOL]
    s += (ui - s) * pa[i, A_SPOOL_ALPHA]
    st[i, S_SPOOL] = s
    e = effective_opening(s, pa[i, A_DB_OUT], pa[i, A_DB_IN])
    # Eq 3 plus viscous friction (explicit: b h / m << 1 for any sane crane).
    return e, st[i, S_PA] * pa[i, A_AREA_A] - st[i, S_PB] * pa[i, A_AREA_B] - pa[i, A_F_VISCOUS] * st[i, S_V]


@jit(inline=True)
def rope_substep(
    st: np.ndarray, pc: np.ndarray, h: float, r: float, rd: float, rdd: float, zdd: float, w: float, wd: float
) -> None:
    """Advance the rope pendulum by ``h`` seconds in place (slew-fixed frame, see layout.S_ROPE).

    A spherical pendulum: the payload, a point mass on a massless rope of constant length L
    from the tool point, the rope taut. In the frame turning with the slew (rate w, rate of
    change wd) the rope vector rho (radial, tangential, vertical) obeys

        rho'' = f - u (u . f) - (|rho'|^2 / L) u - c rho',   u = rho / L,
        f = g - A_tool - 2 w x rho' - w' x rho - w x (w x rho),

    with A_tool = (r'' - r w^2, r w' + 2 r' w, z'') the tool point's acceleration in that frame
    (r, z its radius and height in the column plane), g = (0, 0, -g) and c = 2 zeta omega_p the
    light damping on the rope's motion relative to the tool (ASSUMPTION, crane file). The
    tension is m (u . f + |rho'|^2 / L); the booms feel it (:func:`crane_substep`).

    Integrated as SHAKE / RATTLE (the constrained Stormer-Verlet scheme): an unconstrained
    step with f, then the rope's pull along the old direction u that puts the payload back on
    |rho| = L, the rate from the positions, then made normal to the new rope. Symplectic, so
    the undamped pendulum's energy stays bounded instead of drifting (test_rope_pendulum).

    :param r: tool radius [m]; ``rd``, ``rdd``: its rate [m/s] and acceleration [m/s^2];
        ``zdd``: the tool's vertical acceleration [m/s^2]; ``w``, ``wd``: slew rate [rad/s]
        and acceleration [rad/s^2].
    """
    length = pc[C_ROPE_L]
    inv_l = pc[C_ROPE_INV_L]
    pr = st[0, S_ROPE]
    pt = st[1, S_ROPE]
    pz = st[2, S_ROPE]
    vr = st[0, S_ROPE_V]
    vt = st[1, S_ROPE_V]
    vz = st[2, S_ROPE_V]
    w2 = w * w
    c = pc[C_ROPE_DAMP]
    fr = r * w2 - rdd + 2.0 * w * vt + wd * pt + w2 * pr - c * vr
    ft = -(r * wd + 2.0 * rd * w) - 2.0 * w * vr - wd * pr + w2 * pt - c * vt
    fz = -pc[C_G] - zdd - c * vz
    yr = pr + h * (vr + h * fr)
    yt = pt + h * (vt + h * ft)
    yz = pz + h * (vz + h * fz)
    # |y - mu u| = L along u = rho / L: mu = b - sqrt(b^2 - d), b = y . u, d = |y|^2 - L^2,
    # with d = O(h^2) small: the series to O(d^3) needs no sqrt.
    b = (yr * pr + yt * pt + yz * pz) * inv_l
    d = yr * yr + yt * yt + yz * yz - length * length
    inv_b = 1.0 / b
    e = d * inv_b * inv_b
    mu = 0.5 * d * inv_b * (1.0 + 0.25 * e * (1.0 + 0.5 * e))
    mu_l = mu * inv_l
    nr = yr - mu_l * pr
    nt = yt - mu_l * pt
    nz = yz - mu_l * pz
    inv_h = 1.0 / h
    vr = (nr - pr) * inv_h
    vt = (nt - pt) * inv_h
    vz = (nz - pz) * inv_h
    # The rate normal to the new rope (the constraint's velocity level).
    q = (nr * vr + nt * vt + nz * vz) * inv_l * inv_l
    st[0, S_ROPE] = nr
    st[1, S_ROPE] = nt
    st[2, S_ROPE] = nz
    st[0, S_ROPE_V] = vr - q * nr
    st[1, S_ROPE_V] = vt - q * nt
    st[2, S_ROPE_V] = vz - q * nz


@jit(inline=True)
def crane_substep(u: np.ndarray, st: np.ndarray, pa: np.ndarray, pc: np.ndarray, h: float) -> None:
    """Advance one crane (slew, main, knuckle) by ``h`` seconds in place.

    :param u: valve commands (3,), NaN = neutral, clipped to [-1, 1].

    Openings and forces are scalars (no scratch array): the kernel allocates nothing, which
    per-step calls (one advance call per 1 ms) would otherwise pay on every call.
    """
    e0, force0 = _spool_and_force(u[0], st, pa, 0)
    e1, force1 = _spool_and_force(u[1], st, pa, 1)
    e2, force2 = _spool_and_force(u[2], st, pa, 2)

    m11, m12, m22, g1, g2, i_slew, r, dr1, dr2, dz1, dz2 = arm_dynamics(st[1, S_X], st[2, S_X], pc)
    v0 = st[0, S_V]

    rope = pc[C_ROPE_L] > 0.0
    w0 = w1 = w2 = tau0 = mr = inv_h = 0.0
    if rope:
        # The payload on the rope (rope_substep): the tension m (u . f + |rho'|^2 / L) acts on
        # the tool point along u. Its part from the tool's own acceleration, -m u (u . J x''),
        # is the payload's inertia along the rope: taken into the mass matrix (implicit; as a
        # lagged force it would be an added-mass instability), so in actuator space
        # (M + m w w^T) x'' = F + w tau0 with w = J^T u (generalized rope direction) and tau0
        # the tension without the actuators' accelerations (gravity, centripetal, Coriolis).
        # The slew's and the booms' blocks stay separate: the slew takes its own share of
        # m w w^T and the booms the slew's acceleration of this substep; the boom-to-slew
        # cross term (m w0 w_b, with w0 ~ the rope's small tangential angle) is left out.
        mr = pc[C_ROPE_MASS]
        inv_h = 1.0 / h
        inv_l = pc[C_ROPE_INV_L]
        ur = st[0, S_ROPE] * inv_l
        ut = st[1, S_ROPE] * inv_l
        uz = st[2, S_ROPE] * inv_l
        qr = st[0, S_ROPE_V]
        qt = st[1, S_ROPE_V]
        qz = st[2, S_ROPE_V]
        ww = v0 * v0
        f0r = ww * (r + st[0, S_ROPE]) + 2.0 * v0 * qt
        f0t = ww * st[1, S_ROPE] - 2.0 * v0 * qr - 2.0 * st[0, S_TOOL_V] * v0
        tau0 = mr * (ur * f0r + ut * f0t - uz * pc[C_G] + (qr * qr + qt * qt + qz * qz) * inv_l)
        w0 = ut * r
        w1 = ur * dr1 + uz * dz1
        w2 = ur * dr2 + uz * dz2
        i_slew += mr * w0 * w0
        force0 += w0 * tau0

    # Slew: one degree of freedom.
    vt0 = v0 + h * force0 / i_slew
    if _held(v0, vt0, st[0, S_X], pa, 0, h / i_slew):
        n0 = 0.0
    else:
        n0 = vt0 - math.copysign(h * pa[0, A_F_COULOMB] / i_slew, vt0)
    _integrate_position(st, 0, pa, n0, h)

    # Main and knuckle: coupled through the arm's inertia (mechanics.actuator_dynamics).
    f1 = force1 - g1
    f2 = force2 - g2
    if rope:
        c = tau0 - mr * w0 * (n0 - v0) * inv_h
        f1 += w1 * c
        f2 += w2 * c
        m11 += mr * w1 * w1
        m12 += mr * w1 * w2
        m22 += mr * w2 * w2
    det = m11 * m22 - m12 * m12
    i11 = m22 / det
    i22 = m11 / det
    i12 = -m12 / det
    v1 = st[1, S_V]
    v2 = st[2, S_V]
    vt1 = v1 + h * (i11 * f1 + i12 * f2)
    vt2 = v2 + h * (i12 * f1 + i22 * f2)
    held1 = _held(v1, vt1, st[1, S_X], pa, 1, h * i11)
    held2 = _held(v2, vt2, st[2, S_X], pa, 2, h * i22)
    n1 = 0.0
    n2 = 0.0
    if held1 and not held2:
        # Main held: its acceleration is -v1/h; the knuckle moves with its own inertia.
        fr2 = math.copysign(pa[2, A_F_COULOMB], vt2)
        n2 = v2 + h * (f2 - fr2 + m12 * v1 / h) / m22
        if n2 * vt2 <= 0.0:
            n2 = 0.0
    elif held2 and not held1:
        fr1 = math.copysign(pa[1, A_F_COULOMB], vt1)
        n1 = v1 + h * (f1 - fr1 + m12 * v2 / h) / m11
        if n1 * vt1 <= 0.0:
            n1 = 0.0
    elif not held1 and not held2:
        fr1 = math.copysign(pa[1, A_F_COULOMB], vt1)
        fr2 = math.copysign(pa[2, A_F_COULOMB], vt2)
        n1 = v1 + h * (i11 * (f1 - fr1) + i12 * (f2 - fr2))
        n2 = v2 + h * (i12 * (f1 - fr1) + i22 * (f2 - fr2))
        # Friction never reverses a motion within a step (it would inject energy).
        if n1 * vt1 <= 0.0:
            n1 = 0.0
        if n2 * vt2 <= 0.0:
            n2 = 0.0
    _integrate_position(st, 1, pa, n1, h)
    _integrate_position(st, 2, pa, n2, h)

    update_hydraulics(st, 0, pa, pc, h, e0)
    update_hydraulics(st, 1, pa, pc, h, e1)
    update_hydraulics(st, 2, pa, pc, h, e2)

    if rope:
        # The tool point's motion over this substep drives the pendulum: its in-plane
        # velocity J(x) v now against the one stored a substep ago (the difference includes
        # the dJ/dt v terms the booms' model leaves out).
        rd = dr1 * st[1, S_V] + dr2 * st[2, S_V]
        zd = dz1 * st[1, S_V] + dz2 * st[2, S_V]
        rdd = (rd - st[0, S_TOOL_V]) * inv_h
        zdd = (zd - st[2, S_TOOL_V]) * inv_h
        st[0, S_TOOL_V] = rd
        st[2, S_TOOL_V] = zd
        w = st[0, S_V]
        rope_substep(st, pc, h, r, rd, rdd, zdd, w, (w - v0) * inv_h)


@jit(inline=True)
def _quantize(v: float, res: float) -> float:
    return math.floor(v / res + 0.5) * res


@jit(inline=True)
def _noise3(rng: np.ndarray, k: int) -> tuple[float, float, float]:
    """Three zero-mean, unit-variance noise samples from one draw of crane k's xorshift64* stream.

    The draw's four 16-bit parts give one triangular sample (sum of two uniforms, for the
    position) and two uniform ones (for the two pressure transducers). One draw per actuator
    and step costs ~3 ns, where NumPy draws per sample would cost more than the physics; each
    crane has its own stream, so its noise does not depend on the batch around it.
    """
    x = rng[k]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    rng[k] = x
    y = x * np.uint64(0x2545F4914F6CDD1D)
    m = np.uint64(0xFFFF)
    u1 = float(y & m) * (1.0 / 65536.0)
    u2 = float((y >> np.uint64(16)) & m) * (1.0 / 65536.0)
    u3 = float((y >> np.uint64(32)) & m) * (1.0 / 65536.0)
    u4 = float(y >> np.uint64(48)) * (1.0 / 65536.0)
    return (u1 + u2 - 1.0) * 2.449489742783178, (u3 - 0.5) * 3.4641016151377544, (u4 - 0.5) * 3.4641016151377544


@jit
def advance(
    u: np.ndarray,
    n_steps: int,
    state: np.ndarray,
    act: np.ndarray,
    crane: np.ndarray,
    substeps: int,
    h: float,
    dt: float,
    ring: np.ndarray,
    head: int,
    delay: int,
    meas: np.ndarray,
    prev: np.ndarray,
    rng: np.ndarray,
) -> None:
    """Advance every crane by ``n_steps`` steps of ``dt`` with the valve commands held.

    :param u: commands (K, 3), or (1, 3) for all cranes.
    :param state: (K, 3, N_STATE), in place.
    :param ring: (K, delay + 1, 3, 2) measured position and effort history, in place.
    :param head: ring slot of the newest sample before this call (the caller advances it).
    :param meas: (K, 3, 3) latest delayed measurement: position, velocity, effort; in place.
    :param prev: (K, 3) previous delayed position (for the filtered difference), in place.
    :param rng: (K,) uint64 xorshift states, in place.
    """
    n_k = state.shape[0]
    n = state.shape[1]
    depth = ring.shape[1]
    for k in range(n_k):
        uk = u[k] if u.shape[0] > 1 else u[0]
        st = state[k]
        pa = act[k]
        pc = crane[k]
        p_res = pc[C_P_RES]
        p_noise = pc[C_P_NOISE]
        vf_alpha = pc[C_VF_ALPHA]
        for s in range(n_steps):
            for _ in range(substeps):
                crane_substep(uk, st, pa, pc, h)
            slot = (head + 1 + s) % depth
            old = (slot - delay) % depth
            for i in range(n):
                x = st[i, S_X]
                pma = st[i, S_PA]
                pmb = st[i, S_PB]
                sx = pa[i, A_POS_NOISE]
                if sx > 0.0 or p_noise > 0.0:
                    n_x, n_a, n_b = _noise3(rng, k)
                    x += sx * n_x
                    pma += p_noise * n_a
                    pmb += p_noise * n_b
                ring[k, slot, i, 0] = _quantize(x, pa[i, A_POS_RES])
                ring[k, slot, i, 1] = _quantize(pma, p_res) * pa[i, A_AREA_A] - _quantize(pmb, p_res) * pa[i, A_AREA_B]
                pd = ring[k, old, i, 0]
                meas[k, i, 1] += vf_alpha * ((pd - prev[k, i]) / dt - meas[k, i, 1])
                prev[k, i] = pd
                meas[k, i, 0] = pd
                meas[k, i, 2] = ring[k, old, i, 1]

"""The crane simulation: K independent HMF 2020K4 copies advanced in fixed 1 ms steps.

Usage (the API the tuner, the tests and the sim node share)::

    params = SimParams.from_params(load_node_params("kbcrane_sim_node"))
    sim = CraneSim(params, k=64, seed=0, variations={"payload_mass": np.linspace(0, 500, 64)})
    sim.reset()
    sim.step(u)            # u (K, 3) or (3,) valve commands in [-1, 1], NaN = neutral
    sim.measure()          # what the sensors report (quantized, noisy, delayed)
    sim.position           # the true state

The model is paper Section 3 (eqs 2-13) with the pieces the paper names but does not give as
numbers marked ASSUMPTION in the config; see valve.py, hydraulics.py, mechanics.py,
kinematics.py and integrator.py for each part. Imports neither rclpy nor messages.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from kbcrane_base.param_values import ConfigError
from kbcrane_sim import layout as L
from kbcrane_sim.integrator import advance
from kbcrane_sim.mechanics import actuator_dynamics, rope_hanging_terms
from kbcrane_sim.mechanics import arm_geometry as _arm
from kbcrane_sim.packing import pack_actuators, pack_crane, substep
from kbcrane_sim.sim_params import SimParams
from kbcrane_sim.valve import effective_opening_array

__all__ = ["CraneSim", "KernelState", "Measurement", "SimParams", "holding_pressures"]

_MASK64 = (1 << 64) - 1


def _splitmix64(x: int) -> int:
    x = (x + 0x9E3779B97F4A7C15) & _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    return (x ^ (x >> 31)) or 1  # xorshift state must be non-zero


@dataclass(frozen=True)
class Measurement:
    """What the sensors report, per crane and actuator (K, 3) each.

    position [rad, m, m]: quantized, noisy, ``sample_delay`` old. velocity: first-order
    filtered difference of those positions (what a real system computes). effort: cylinder
    force ``p_a A_a - p_b A_b`` from the pressure transducers [N m for the slew, N].
    """

    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class KernelState(NamedTuple):
    """The arguments :func:`kbcrane_sim.integrator.advance` takes after ``(u, n_steps)``, as
    views into a :class:`CraneSim` (the batch entry point for callers with their own compiled
    loop, e.g. the gain tuner, which calls ``advance(u, 1, *ks)`` once per step from numba).

    Arrays are (K, ...) views of the sim's own state (layout :mod:`kbcrane_sim.layout`):
    ``advance`` updates them in place, so the sim sees the result. ``head`` is the sensor
    ring's newest slot: a caller that advances by ``n`` steps itself advances its copy as
    ``head = (head + n) % (delay + 1)`` and calls :meth:`CraneSim.steps_done` ``(n)`` if it
    goes on using the CraneSim afterwards.
    """

    state: np.ndarray  #: (K, 3, N_STATE) true state, in place
    act: np.ndarray  #: (K, 3, N_ACT) per-actuator parameters
    crane: np.ndarray  #: (K, N_CRANE) per-crane parameters
    substeps: int
    h: float  #: integrator step [s]
    dt: float  #: step [s]
    ring: np.ndarray  #: (K, delay + 1, 3, 2) sensor history, in place
    head: int
    delay: int  #: sensor delay [steps]
    meas: np.ndarray  #: (K, 3, 3) delayed measurement: position, velocity, effort
    prev: np.ndarray  #: (K, 3)
    rng: np.ndarray  #: (K,) uint64 noise-stream states, in place

    def part(self, lo: int, hi: int) -> "KernelState":
        """The same for copies ``lo:hi`` (contiguous views, for one thread's slice)."""
        s = slice(lo, hi)
        return self._replace(
            state=self.state[s], act=self.act[s], crane=self.crane[s], ring=self.ring[s],
            meas=self.meas[s], prev=self.prev[s], rng=self.rng[s],
        )


def _measurement(position: np.ndarray, velocity: np.ndarray, effort: np.ndarray) -> Measurement:
    """Measurement(...) without the frozen dataclass's __init__: its three object.__setattr__
    calls are a large part of a per-step measure() (figures: docs/measurements.md, 'Sim sensor
    reads')."""
    m = object.__new__(Measurement)
    m.__dict__.update(position=position, velocity=velocity, effort=effort)
    return m


def holding_pressures(params: SimParams, gravity_force: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Chamber pressures (p_a, p_b) that hold ``gravity_force`` (3,) with closed valves [Pa].

    A chamber behind a counterbalance valve is trapped; one without is vented to tank by the
    neutral spool (0 Pa). With both trapped the lighter one keeps ``rest_pressure``. Used
    by :meth:`CraneSim.reset` so a reset crane starts at rest, not with a pressure transient.
    """
    g = np.asarray(gravity_force, dtype=float)
    aa = np.asarray(params.area_out)
    ab = np.asarray(params.area_in)
    side_a = np.asarray(params.cb_side_a)
    side_b = np.asarray(params.cb_side_b)
    rest = params.rest_pressure
    p_a = np.zeros(3)
    p_b = np.zeros(3)
    for i in range(3):
        if side_a[i] and side_b[i]:
            if g[i] >= 0:
                p_b[i] = rest
                p_a[i] = (g[i] + rest * ab[i]) / aa[i]
            else:
                p_a[i] = rest
                p_b[i] = (rest * aa[i] - g[i]) / ab[i]
        elif side_a[i]:
            p_a[i] = max(g[i], 0.0) / aa[i]
        else:
            p_b[i] = max(-g[i], 0.0) / ab[i]
    return p_a, p_b


class CraneSim:
    """K independent cranes; state arrays are (K, N) with N = 3 (slew, main, knuckle).

    :param params: the crane (validated :class:`SimParams`).
    :param k: number of copies.
    :param seed: seeds each copy's sensor-noise stream (copy i of seed s is the same in any batch).
    :param variations: per-copy values of SimParams fields, e.g. ``{"payload_mass": (K,),
        "valve_deadband_out": (K, 3)}``; each copy is validated.
    :param threads: worker threads for large blocks (the kernel releases the GIL); None = one
        per CPU. Used only when a call covers at least ``THREADED_MIN_WORK`` crane-steps, so
        per-step calls never pay the hand-off.
    :raises ConfigError: when a variation names an unknown field or gives an invalid value.
    """

    #: crane-steps per call from which step() splits the batch across threads.
    THREADED_MIN_WORK = 4000

    def __init__(
        self,
        params: SimParams,
        k: int = 1,
        seed: int = 0,
        variations: Mapping[str, ArrayLike] | None = None,
        threads: int | None = None,
    ) -> None:
        reason = params.validate()
        if reason is not None:
            raise ConfigError(reason)
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        self.params = params
        self.k = int(k)
        self.n = params.n
        self.dt = params.dt
        self._h = substep(params)
        self._substeps = params.substeps
        self.copies: list[SimParams] = self._copies(params, variations or {})
        self._act = np.ascontiguousarray(np.stack([pack_actuators(p) for p in self.copies]))
        self._crane = np.ascontiguousarray(np.stack([pack_crane(p) for p in self.copies]))
        self._delay = int(round(params.sample_delay / params.dt))
        self._state = np.zeros((self.k, self.n, L.N_STATE))
        self._ring = np.zeros((self.k, self._delay + 1, self.n, 2))
        self._meas = np.zeros((self.k, self.n, 3))
        self._prev = np.zeros((self.k, self.n))
        self._rng = np.array([_splitmix64(seed * 1_000_003 + i) for i in range(self.k)], dtype=np.uint64)
        self._head = 0
        self._steps = 0
        self._u = np.zeros((self.k, self.n))
        n_threads = threads if threads is not None else (os.cpu_count() or 1)
        self._threads = max(1, min(int(n_threads), self.k))
        self._pool: ThreadPoolExecutor | None = None
        self._slices = [slice(i * self.k // self._threads, (i + 1) * self.k // self._threads) for i in range(self._threads)]
        # Views made once: per-step calls (a 1 kHz closed loop, the sim node) must not pay
        # for slicing. _meas_t is (3, K, 3): measure() copies it in one go and hands out
        # contiguous rows.
        self._meas_t = self._meas.transpose(2, 0, 1)
        self._meas_pos = self._meas[:, :, 0]
        self._meas_vel = self._meas[:, :, 1]
        self._meas_eff = self._meas[:, :, 2]
        self.reset()

    def kernel_state(self) -> KernelState:
        """The compiled kernel's arguments as views into this sim (see :class:`KernelState`)."""
        return KernelState(
            self._state, self._act, self._crane, self._substeps, self._h, self.dt, self._ring,
            self._head, self._delay, self._meas, self._prev, self._rng,
        )

    def steps_done(self, steps: int) -> None:
        """Account for ``steps`` steps a caller ran on :meth:`kernel_state` itself (time, ring head)."""
        self._head = (self._head + int(steps)) % (self._delay + 1)
        self._steps += int(steps)

    def common_noise(self) -> None:
        """Give every copy the sensor-noise stream of copy 0 (common random numbers: each
        copy's noise then does not depend on its place in the batch; the tuner compares
        gain sets on identical noise). Takes effect from the current state of copy 0's stream."""
        self._rng[:] = self._rng[0]

    def _copies(self, params: SimParams, variations: Mapping[str, ArrayLike]) -> list[SimParams]:
        if not variations:
            return [params] * self.k
        arrays: dict[str, np.ndarray] = {}
        for key, value in variations.items():
            if not hasattr(params, key) or key in ("limits",):
                raise ConfigError(f"variations: '{key}' is not a simulation parameter")
            arr = np.asarray(value)
            if arr.shape[:1] != (self.k,):
                raise ConfigError(f"variations: '{key}' needs one value per copy ({self.k}), got shape {arr.shape}")
            arrays[key] = arr
        copies = []
        for i in range(self.k):
            changes: dict[str, Any] = {}
            for key, arr in arrays.items():
                v = arr[i]
                if np.ndim(v) == 0:
                    changes[key] = v.item() if isinstance(v, np.generic) else v
                else:
                    changes[key] = tuple(x.item() if isinstance(x, np.generic) else x for x in v)
            try:
                copies.append(params.replace(**changes))
            except ConfigError as exc:
                raise ConfigError(f"variations, copy {i}: {exc}") from exc
        return copies

    # ------------------------------------------------------------------ state
    def reset(self, x0: ArrayLike | None = None) -> None:
        """Put every copy at rest at ``x0`` ((3,) or (K, 3); None = the configured initial position).

        Valves neutral, counterbalance valves closed, pressures at load-holding equilibrium
        (:func:`holding_pressures`), sensor history filled with the reset position, time 0.
        Positions are clipped to the end stops. A payload on a rope hangs at rest, plumb.
        """
        if x0 is None:
            x = np.array([p.initial_position for p in self.copies], dtype=float)
        else:
            x = np.broadcast_to(np.asarray(x0, dtype=float), (self.k, self.n)).copy()
            if not np.all(np.isfinite(x)):
                raise ValueError(f"x0 must be finite, got {x0!r}")
        lo = self._act[:, :, L.A_STOP_MIN]
        hi = self._act[:, :, L.A_STOP_MAX]
        x = np.clip(x, lo, hi)
        st = self._state
        st[:] = 0.0
        st[:, :, L.S_X] = x
        for k in range(self.k):
            m = actuator_dynamics(float(x[k, 1]), float(x[k, 2]), self._crane[k])
            rope = rope_hanging_terms(float(x[k, 1]), float(x[k, 2]), self._crane[k])
            p_a, p_b = holding_pressures(self.copies[k], [0.0, m[3] + rope[3], m[4] + rope[4]])
            st[k, :, L.S_PA] = p_a
            st[k, :, L.S_PB] = p_b
        st[:, 2, L.S_ROPE] = -self._crane[:, L.C_ROPE_L]  # plumb; 0 without a rope
        eff = st[:, :, L.S_PA] * self._act[:, :, L.A_AREA_A] - st[:, :, L.S_PB] * self._act[:, :, L.A_AREA_B]
        res = self._act[:, :, L.A_POS_RES]
        xq = np.floor(x / res + 0.5) * res
        self._ring[:, :, :, 0] = xq[:, None, :]
        self._ring[:, :, :, 1] = eff[:, None, :]
        self._meas[:, :, 0] = xq
        self._meas[:, :, 1] = 0.0
        self._meas[:, :, 2] = eff
        self._prev[:] = xq
        self._head = 0
        self._steps = 0
        self._u[:] = 0.0

    def step(self, u: ArrayLike, steps: int = 1) -> None:
        """Advance ``steps`` steps of ``params.dt`` with valve commands ``u`` held.

        :param u: (K, 3) or (3,) in [-1, 1] (clipped; NaN = neutral).
        """
        if steps <= 0:
            return
        # Per-step calls are the closed loop's inner loop: a float64 array goes to the kernel
        # as it is (no copy); only other inputs are converted.
        ua = u if type(u) is np.ndarray and u.dtype == np.float64 else np.asarray(u, dtype=float)
        if ua.ndim == 1 and ua.shape[0] == self.n:
            ua = ua.reshape(1, self.n)
        elif ua.shape != (self.k, self.n):
            raise ValueError(f"u must have shape ({self.n},) or ({self.k}, {self.n}), got {ua.shape}")
        steps = int(steps)
        if self._threads > 1 and self.k * steps >= self.THREADED_MIN_WORK:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(self._threads, thread_name_prefix="kbcrane_sim")
            futures = [self._pool.submit(self._advance, ua if ua.shape[0] == 1 else ua[s], steps, s) for s in self._slices]
            for f in futures:
                f.result()
        else:
            advance(
                ua, steps, self._state, self._act, self._crane, self._substeps, self._h, self.dt,
                self._ring, self._head, self._delay, self._meas, self._prev, self._rng,
            )
        self._head = (self._head + steps) % (self._delay + 1)
        self._steps += steps

    def _advance(self, u: np.ndarray, steps: int, s: slice) -> None:
        advance(
            u, steps, self._state[s], self._act[s], self._crane[s], self._substeps, self._h, self.dt,
            self._ring[s], self._head, self._delay, self._meas[s], self._prev[s], self._rng[s],
        )

    @property
    def time(self) -> float:
        """Seconds since the last reset."""
        return self._steps * self.dt

    @property
    def position(self) -> np.ndarray:
        """True actuator positions (K, 3) [rad, m, m]."""
        return self._state[:, :, L.S_X].copy()

    @property
    def velocity(self) -> np.ndarray:
        """True actuator velocities (K, 3) [rad/s, m/s, m/s]."""
        return self._state[:, :, L.S_V].copy()

    @property
    def pressures(self) -> tuple[np.ndarray, np.ndarray]:
        """True chamber pressures (p_a, p_b), each (K, 3) [Pa gauge]."""
        return self._state[:, :, L.S_PA].copy(), self._state[:, :, L.S_PB].copy()

    @property
    def force(self) -> np.ndarray:
        """True cylinder force ``p_a A_a - p_b A_b`` (K, 3) [N m, N, N] (eq 3)."""
        return (
            self._state[:, :, L.S_PA] * self._act[:, :, L.A_AREA_A]
            - self._state[:, :, L.S_PB] * self._act[:, :, L.A_AREA_B]
        )

    @property
    def spool(self) -> np.ndarray:
        """Spool positions (K, 3) in [-1, 1] (the lagged command)."""
        return self._state[:, :, L.S_SPOOL].copy()

    @property
    def valve_opening(self) -> np.ndarray:
        """Effective flow openings (K, 3) in [-1, 1]: the spool through the deadband."""
        return effective_opening_array(self.spool, self._act[:, :, L.A_DB_OUT], self._act[:, :, L.A_DB_IN])

    @property
    def cb_opening(self) -> tuple[np.ndarray, np.ndarray]:
        """Counterbalance valve openings (a, b), each (K, 3) in [0, 1] (eqs 10-13)."""
        return self._state[:, :, L.S_CBA].copy(), self._state[:, :, L.S_CBB].copy()

    @property
    def rope_length(self) -> np.ndarray:
        """Rope length of each copy (K,) [m]; 0 = payload rigid at the tool point."""
        return self._crane[:, L.C_ROPE_L].copy()

    def sway(self) -> tuple[np.ndarray, np.ndarray]:
        """The rope's angle from vertical and its rate, true values (the ``payload_state`` topic).

        :returns: ``(angle, rate)``, each (K, 2): [radial, tangential] in the slew-fixed frame
            (radial: away from the slew axis in the booms' plane; tangential: the slew's
            positive direction), angle = atan2(horizontal component, depth below the tool
            point) [rad], rate [rad/s] relative to the slew-fixed frame. Zero without a rope.
        """
        st = self._state
        pr, pt, pz = st[:, 0, L.S_ROPE], st[:, 1, L.S_ROPE], st[:, 2, L.S_ROPE]
        vr, vt, vz = st[:, 0, L.S_ROPE_V], st[:, 1, L.S_ROPE_V], st[:, 2, L.S_ROPE_V]
        depth = -pz
        angle = np.stack([np.arctan2(pr, depth), np.arctan2(pt, depth)], axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            rate = np.stack([(vr * depth + pr * vz) / (pr * pr + depth * depth),
                             (vt * depth + pt * vz) / (pt * pt + depth * depth)], axis=-1)
        rate[~np.isfinite(rate)] = 0.0
        return angle, rate

    def set_sway(self, angle: ArrayLike, rate: ArrayLike | None = None) -> None:
        """Put the payload at rope angles ``angle`` [radial, tangential] [rad] ((2,) or (K, 2)),
        with angle rates ``rate`` [rad/s] (default 0), as :meth:`sway` reports them; for tests
        and a start with a swinging load. Copies without a rope are left alone.
        """
        a = np.broadcast_to(np.asarray(angle, dtype=float), (self.k, 2))
        ad = np.zeros((self.k, 2)) if rate is None else np.broadcast_to(np.asarray(rate, dtype=float), (self.k, 2))
        length = self._crane[:, L.C_ROPE_L]
        tr, tt = np.tan(a[:, 0]), np.tan(a[:, 1])
        depth = length / np.sqrt(1.0 + tr * tr + tt * tt)
        st = self._state
        # rho = depth (tan a_r, tan a_t, -1); its rate for the given angle rates, normal to rho.
        dr, dt_ = ad[:, 0] / np.cos(a[:, 0]) ** 2, ad[:, 1] / np.cos(a[:, 1]) ** 2
        # d depth from |rho| = L: depth' = -depth^3 (tr dr + tt dt) / L^2.
        ddepth = np.where(length > 0, -depth**3 * (tr * dr + tt * dt_) / np.where(length > 0, length, 1.0) ** 2, 0.0)
        st[:, 0, L.S_ROPE] = depth * tr
        st[:, 1, L.S_ROPE] = depth * tt
        st[:, 2, L.S_ROPE] = -depth
        st[:, 0, L.S_ROPE_V] = ddepth * tr + depth * dr
        st[:, 1, L.S_ROPE_V] = ddepth * tt + depth * dt_
        st[:, 2, L.S_ROPE_V] = -ddepth

    def set_rope_length(self, length: float) -> None:
        """Change every copy's rope length at run time (a winch) [m]; 0 = rigid at the tool point.

        The rope keeps its direction and the payload its rate relative to the tool; going from
        0 to a rope the payload starts plumb at rest relative to the tool point.
        :raises ConfigError: for a length :meth:`SimParams.validate` refuses.
        """
        length = float(length)
        self.copies = [c.replace(rope_length=length) for c in self.copies]
        self.params = self.params.replace(rope_length=length)
        st = self._state
        old = self._crane[:, L.C_ROPE_L].copy()
        crane = np.stack([pack_crane(p) for p in self.copies])
        self._crane[:] = crane
        for k in range(self.k):
            if old[k] > 0.0 and length > 0.0:
                st[k, :, L.S_ROPE] *= length / old[k]
                st[k, :, L.S_ROPE_V] *= length / old[k]
            else:
                st[k, :, L.S_ROPE] = 0.0
                st[k, :, L.S_ROPE_V] = 0.0
                st[k, 2, L.S_ROPE] = -length
            st[k, :, L.S_TOOL_V] = 0.0
        if length > 0.0:
            # The in-plane tool velocity the rope step differences against (rope_substep).
            for k in range(self.k):
                _, dr1, dr2, dz1, dz2 = _arm(float(st[k, 1, L.S_X]), float(st[k, 2, L.S_X]), self._crane[k])
                st[k, 0, L.S_TOOL_V] = dr1 * st[k, 1, L.S_V] + dr2 * st[k, 2, L.S_V]
                st[k, 2, L.S_TOOL_V] = dz1 * st[k, 1, L.S_V] + dz2 * st[k, 2, L.S_V]

    def measure(self) -> Measurement:
        """The sensors' view of the newest step (copies; see :class:`Measurement`)."""
        m = self._meas_t.copy()  # one copy, (3, K, 3): each field a contiguous (K, 3) row
        return _measurement(m[0], m[1], m[2])

    def measure_into(self, position: np.ndarray, velocity: np.ndarray, effort: np.ndarray) -> None:
        """Like :meth:`measure` into caller-owned (K, 3) arrays (no allocation; the 1 kHz node)."""
        np.copyto(position, self._meas_pos)
        np.copyto(velocity, self._meas_vel)
        np.copyto(effort, self._meas_eff)

    def tool_point(self) -> np.ndarray:
        """Tool point (x, y, z) [m] of each copy (K, 3), from the true positions."""
        c = self._crane
        x = self._state[:, :, L.S_X]
        am, bm, pm = c[:, L.C_MAIN_A], c[:, L.C_MAIN_B], c[:, L.C_MAIN_PHI0]
        ak, bk, pk = c[:, L.C_KNUCKLE_A], c[:, L.C_KNUCKLE_B], c[:, L.C_KNUCKLE_PHI0]
        a1 = np.arccos(np.clip((am**2 + bm**2 - x[:, 1] ** 2) / (2 * am * bm), -1, 1)) - pm
        a2 = a1 + np.arccos(np.clip((ak**2 + bk**2 - x[:, 2] ** 2) / (2 * ak * bk), -1, 1)) - pk
        r = c[:, L.C_R0] + c[:, L.C_L1] * np.cos(a1) + c[:, L.C_L2] * np.cos(a2)
        z = c[:, L.C_H0] + c[:, L.C_L1] * np.sin(a1) + c[:, L.C_L2] * np.sin(a2)
        return np.stack([r * np.cos(x[:, 0]), r * np.sin(x[:, 0]), z], axis=-1)

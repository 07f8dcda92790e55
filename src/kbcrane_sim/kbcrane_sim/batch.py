"""The sim's batch API for compiled callers: K cranes advanced one step at a time from inside
the caller's own numba loop, read through named accessors.

For a closed loop that runs entirely in one compiled function (the gain tuner scores a whole
population on eq 30 of Jensen et al. 2020, ~10^5 steps per individual, so returning to Python
every 1 ms step would cost more than the physics). Per step the caller reads what the sensors
report and the true positions, computes valve inputs, and advances every crane one step with
those inputs held. It never sees the packed state layout (:mod:`kbcrane_sim.layout`) or the
integrator's arguments; those stay free to change with the physics.

Usage::

    sim = CraneSim(params, k=K, seed=0)
    sim.reset(x0=start)
    state = batch_state(sim)                  # views into sim, updated in place

    @jit                                      # kbcrane_base.jit: numba, or plain Python
    def loop(state, u, steps):
        head = state.head
        for t in range(steps):
            x_meas = measured_positions(state)  # (K, 3) [rad, m, m], the sensors' view
            x_true = true_positions(state)      # (K, 3), the true state
            ...                                 # u (K, 3) from them
            head = advance(u, state, head)
        return head

    loop(state, u, steps)
    sim.steps_done(steps)                     # only if the CraneSim is used afterwards

Slices of the batch (one per thread, the functions release the GIL) come from
``state.part(lo, hi)``. Each accessor returns a view of the newest step, valid until the next
:func:`advance`. Every function also runs from plain Python (without numba: far slower, the
same results; figures: docs/measurements.md, 'numba and the sim kernel'). Imports neither
rclpy nor messages.
"""

from __future__ import annotations

import numpy as np

from kbcrane_base.jit import jit
from kbcrane_sim import layout as _layout
from kbcrane_sim.integrator import advance as _advance
from kbcrane_sim.plant import CraneSim, KernelState

__all__ = [
    "BatchState",
    "advance",
    "batch_state",
    "measured_positions",
    "measured_velocities",
    "true_positions",
    "true_velocities",
]

#: The batch's arrays (views into one :class:`~kbcrane_sim.plant.CraneSim`); opaque to callers:
#: pass it to the functions of this module, slice it with ``part(lo, hi)``, start from ``head``.
BatchState = KernelState

# The layout's indices as module constants, so numba folds them into the compiled accessors.
_S_X = _layout.S_X
_S_V = _layout.S_V
_M_POSITION = 0  # the sensor block's columns (CraneSim.measure: position, velocity, effort)
_M_VELOCITY = 1


def batch_state(sim: CraneSim) -> BatchState:
    """The batch of ``sim`` for compiled callers, as views that :func:`advance` updates in place."""
    return sim.kernel_state()


@jit(inline=True)
def advance(u: np.ndarray, state: BatchState, head: int) -> int:
    """Advance every crane of ``state`` one step (``dt``) with valve inputs ``u`` held.

    :param u: (K, 3) or (1, 3) valve inputs in [-1, 1] (NaN = neutral), eq 34's u_hat.
    :param head: the sensor ring's newest slot, ``state.head`` before the first step.
    :returns: the new ``head``, to pass to the next call.
    """
    _advance(u, 1, state.state, state.act, state.crane, state.substeps, state.h, state.dt,
             state.ring, head, state.delay, state.meas, state.prev, state.rng)
    return (head + 1) % (state.delay + 1)


@jit(inline=True)
def true_positions(state: BatchState) -> np.ndarray:
    """True actuator positions (K, 3) [rad, m, m] (a view)."""
    return state.state[:, :, _S_X]


@jit(inline=True)
def true_velocities(state: BatchState) -> np.ndarray:
    """True actuator velocities (K, 3) [rad/s, m/s, m/s] (a view)."""
    return state.state[:, :, _S_V]


@jit(inline=True)
def measured_positions(state: BatchState) -> np.ndarray:
    """The sensors' positions (K, 3) [rad, m, m]: quantized, noisy, ``sample_delay`` old, as
    :meth:`CraneSim.measure` reports them (a view)."""
    return state.meas[:, :, _M_POSITION]


@jit(inline=True)
def measured_velocities(state: BatchState) -> np.ndarray:
    """The sensors' velocities (K, 3): the filtered difference of :func:`measured_positions` (a view)."""
    return state.meas[:, :, _M_VELOCITY]

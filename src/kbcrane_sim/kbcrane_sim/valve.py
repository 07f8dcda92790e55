"""Pressure-compensated proportional valve: spool lag, physical deadband, compensated flow.

Paper eqs 7-8: the compensator keeps the drop over the spool at p_set, so the flow into the
fed port is ``Q = Q_max * opening`` whatever the load, while the pump can deliver
``p_load + p_set``. The spool follows its command as a first-order lag; its lands overlap
(Table 5 as the valve's property): inside ``u- <= s <= u+`` no port opens, beyond it the
opening grows linearly to 1 at full stroke, the inverse of the compensation of eq 34:
``opening = (s - u+) / (1 - u+)`` for ``s > u+``, ``(s - u-) / (1 + u-)`` for ``s < u-``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from kbcrane_base.jit import jit


@jit(inline=True)
def effective_opening(spool: float, u_plus: float, u_minus: float) -> float:
    """Flow opening in [-1, 1] for a spool position in [-1, 1] with overlap u+ > 0 > u-."""
    if spool > u_plus:
        e = (spool - u_plus) / (1.0 - u_plus)
        return 1.0 if e > 1.0 else e
    if spool < u_minus:
        e = (spool - u_minus) / (1.0 + u_minus)
        return -1.0 if e < -1.0 else e
    return 0.0


@jit(inline=True)
def compensator_factor(p_port: float, p_supply: float, p_set: float) -> float:
    """Fraction of the commanded flow the compensator delivers into a port at ``p_port`` [Pa].

    1 while the pump reaches ``p_port + p_set`` (eq 8); beyond, the drop over the spool is
    ``p_supply - p_port`` and the flow falls with its square root, to 0 at the top pressure.
    """
    r = (p_supply - p_port) / p_set
    if r >= 1.0:
        return 1.0
    if r <= 0.0:
        return 0.0
    return math.sqrt(r)


@jit(inline=True)
def spool_alpha(dt: float, tau: float) -> float:
    """Exact discrete gain of a first-order lag over one step: 1 - exp(-dt / tau)."""
    return 1.0 - math.exp(-dt / tau)


def effective_opening_array(u: ArrayLike, u_plus: ArrayLike, u_minus: ArrayLike) -> np.ndarray:
    """Vectorized :func:`effective_opening` (NumPy arrays broadcast)."""
    u = np.asarray(u, dtype=float)
    up = np.broadcast_to(np.asarray(u_plus, dtype=float), u.shape)
    um = np.broadcast_to(np.asarray(u_minus, dtype=float), u.shape)
    out = np.zeros_like(u)
    pos = u > up
    neg = u < um
    out[pos] = (u[pos] - up[pos]) / (1.0 - up[pos])
    out[neg] = (u[neg] - um[neg]) / (1.0 + um[neg])
    return np.clip(out, -1.0, 1.0)

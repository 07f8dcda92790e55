"""The tuning objective of paper eq 30: tracking error plus control-signal oscillation.

    f = sum_i ( C1_i * RMS(e_i) + C2_i * RMS(du_i/dt) )                           (eq 30)

with C1 = [1/rad, 1/m, 1/m] and C2 = [1 s, 1 s, 1 s], so f is unitless.

Choices (tested in ``test_objective.py``):

- **e** = x_ref - x, the position error of eq 29 (reference minus the position the controller
  is fed), per actuator [rad, m].
- **u is u_raw, the eq 29 output before deadband compensation** (eq 34). The paper tuned on a
  simulation (Section 5) and added the compensation only for the laboratory (Section 6); its
  Fig 14 "valve input" peaks at ~0.8 = u_threshold, which is eq 29 with the feed-forward at
  the derated speed, not the compensated signal (which would peak at u+ + (1 - u+) 0.8 ~ 0.85).
  The compensated u jumps by u+ - u- ~ 0.5 every time u_raw crosses the small deadband u~, a
  du/dt of ~500 /s for one 1 ms step; RMS(du/dt) would then count deadband crossings rather
  than oscillation. ``test_objective_uses_u_raw_not_compensated``.
- **du/dt** by first differences at the fixed step dt (1 ms), over the samples recorded: T
  samples give T - 1 differences; nothing is assumed before the first sample.
- **RMS** over time with equal weights (fixed step; the paper used RMS so that its variable
  step would not matter).

:class:`ObjectiveAccumulator` computes the same sums block by block, so a 100 s run of 50
copies need not keep (100 000, 50, 3) arrays in memory. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Eq 30 normalization of the position error [1/rad, 1/m, 1/m].
C1: tuple[float, float, float] = (1.0, 1.0, 1.0)
#: Eq 30 normalization of du/dt [s, s, s].
C2: tuple[float, float, float] = (1.0, 1.0, 1.0)


@dataclass(frozen=True)
class ObjectiveTerms:
    """The parts of eq 30, per copy and actuator: shapes (..., N)."""

    rms_e: NDArray[np.float64]  #: RMS(e_i) [rad, m]
    rms_du: NDArray[np.float64]  #: RMS(du_i/dt) [1/s]
    c1: NDArray[np.float64]
    c2: NDArray[np.float64]

    @property
    def per_actuator(self) -> NDArray[np.float64]:
        """C1_i RMS(e_i) + C2_i RMS(du_i/dt), (..., N)."""
        return self.c1 * self.rms_e + self.c2 * self.rms_du

    @property
    def total(self) -> NDArray[np.float64]:
        """f of eq 30, (...)."""
        return self.per_actuator.sum(axis=-1)


def objective_terms(
    e: ArrayLike, u: ArrayLike, dt: float, c1: ArrayLike = C1, c2: ArrayLike = C2
) -> ObjectiveTerms:
    """Eq 30 terms from whole time series.

    Parameters
    ----------
    e : position error x_ref - x, (T, ..., N) [rad, m], time first.
    u : control signal u_raw of eq 29, same shape, unitless.
    dt : fixed sample step [s] (> 0).
    c1, c2 : normalization vectors (N,) [1/rad or 1/m], [s].
    """
    e = np.asarray(e, dtype=float)
    u = np.asarray(u, dtype=float)
    if e.shape != u.shape or e.ndim < 2 or e.shape[0] < 2:
        raise ValueError(f"e and u need the same shape (T >= 2, ..., N), got {e.shape} and {u.shape}")
    if not dt > 0.0:
        raise ValueError(f"dt must be > 0, got {dt}")
    du = np.diff(u, axis=0) / dt
    return ObjectiveTerms(
        rms_e=np.sqrt(np.mean(e * e, axis=0)),
        rms_du=np.sqrt(np.mean(du * du, axis=0)),
        c1=np.asarray(c1, dtype=float),
        c2=np.asarray(c2, dtype=float),
    )


def objective(e: ArrayLike, u: ArrayLike, dt: float, c1: ArrayLike = C1, c2: ArrayLike = C2) -> NDArray[np.float64]:
    """f of eq 30 from whole time series (see :func:`objective_terms`); shape (...)."""
    return objective_terms(e, u, dt, c1, c2).total


class ObjectiveAccumulator:
    """Eq 30 accumulated block by block; equal to :func:`objective_terms` on the concatenation.

    Feed consecutive blocks (B, ..., N) of e and u; the difference across a block boundary uses
    the last u of the previous block.
    """

    def __init__(self, shape: tuple[int, ...], dt: float, c1: ArrayLike = C1, c2: ArrayLike = C2) -> None:
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        self.dt = float(dt)
        self.c1 = np.asarray(c1, dtype=float)
        self.c2 = np.asarray(c2, dtype=float)
        self._se = np.zeros(shape)
        self._sdu = np.zeros(shape)
        self._n = 0
        self._last_u: NDArray[np.float64] | None = None

    @property
    def samples(self) -> int:
        """Samples accumulated so far."""
        return self._n

    def add(self, e: ArrayLike, u: ArrayLike) -> None:
        """Accumulate a block of samples, time first: (B, ..., N) each."""
        e = np.asarray(e, dtype=float)
        u = np.asarray(u, dtype=float)
        if e.shape != u.shape or e.shape[1:] != self._se.shape:
            raise ValueError(f"blocks need shape (B, {self._se.shape}), got {e.shape} and {u.shape}")
        if e.shape[0] == 0:
            return
        self._se += np.einsum("t...,t...->...", e, e)
        du = np.diff(u, axis=0)
        self._sdu += np.einsum("t...,t...->...", du, du)
        if self._last_u is not None:
            d0 = u[0] - self._last_u
            self._sdu += d0 * d0
        self._last_u = u[-1].copy()
        self._n += e.shape[0]

    def terms(self) -> ObjectiveTerms:
        """The eq 30 terms of everything added (needs at least 2 samples)."""
        if self._n < 2:
            raise ValueError(f"eq 30 needs at least 2 samples, got {self._n}")
        return ObjectiveTerms(
            rms_e=np.sqrt(self._se / self._n),
            rms_du=np.sqrt(self._sdu / (self._n - 1)) / self.dt,
            c1=self.c1,
            c2=self.c2,
        )

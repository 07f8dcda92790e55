"""The GA's genome when the controller's options beyond the paper are tuned too (issue 17).

The paper's genome (Section 5.1) is the gains k_p of eq 29, one gene per actuator. With the
options on (an override such as ``beyond_paper.yaml`` turns them on, or ``kbcrane tune
--tune-options``) the genome also holds the options' own gains, in this order::

    [k_p (N) | deadband_band (M) | deadband_adapt_rate (M) | ff_lead (N)]

where the M actuators of the two deadband options are those with eq 34's compensation on (on
the others :func:`kbcrane_control.control_step.beyond` switches them off, so a gene there would
change nothing). ``deadband_adapt_max`` is not a gene: it stays as the file gives it.

Bounds, per actuator (:func:`option_bounds`; the reasons are in docs/tuning.md, 'Tuning the
options beyond the paper'):

- ``deadband_band`` w [-]: [0, min(u+, -u-)] (Table 5). Any w <= u~ is eq 34's jump (off). In
  the band the valve input ramps from 0 at u~ to eq 34's line at w, so the valve's real edge
  u+ is reached only at |u_raw| ~ u~ + u+ (w - u~) / (u+ + (1 - u+) w): with w = u+ that is
  about u+ / (2 - u+), half the uncompensated deadband; as w -> 1 it tends to u+, no
  compensation at all. Up to the edge the inverse still undoes at least half the deadband.
- ``deadband_adapt_rate`` gamma [1/(rad s), 1/(m s)]: [0, adapt_max * omega_n / goal_tolerance].
  At the upper bound an error of one goal tolerance winds the edge offset through its whole
  range adapt_max within 1 / omega_n, the time constant of the fastest P loop k_p's own upper
  bound allows (k_p v_max <= omega_n, :func:`~kbcrane_control.tuning.tuner.default_bounds`):
  a faster adaptation would chase the P loop's own transients. Whatever gamma, the offset stays
  within adapt_max, so no gene in the bounds can make the valve input run away.
- ``ff_lead`` tau [s]: [0, min(1 / omega_n, 1 s)]: the lead covers the lag from valve command
  to actuator speed (spool plus the actuator's response), which the path generator takes as
  at most 1 / omega_n (Table 1's natural frequency, eq 24's segment timing); a longer lead runs
  the command ahead of what the crane can follow. 1 s is the controller's own limit on it.

Pure numpy; imports neither rclpy nor messages.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..controller import ControllerConfig

#: The options that are genes, in genome order after k_p.
OPTION_GENES = ("deadband_band", "deadband_adapt_rate", "ff_lead")
#: The controller's own upper limit of ``ff_lead`` [s] (ControllerConfig.validate).
FF_LEAD_LIMIT = 1.0


@dataclass(frozen=True)
class Gene:
    """One gene of the genome: a parameter of one actuator and its search bounds."""

    param: str  #: controller parameter: "k_p" or one of :data:`OPTION_GENES`
    actuator: int  #: index into the actuator names
    lower: float
    upper: float
    unit: str  #: e.g. "1/rad", "-", "1/(m s)", "s"

    def label(self, names: Sequence[str]) -> str:
        """E.g. ``ff_lead (slew)``."""
        return f"{self.param} ({names[self.actuator]})"


@dataclass(frozen=True)
class OptionValues:
    """Per-copy values of the options that are genes (K, N); where an option is not a gene
    (an actuator with eq 34 off) the controller's value (0 there) fills in."""

    band: NDArray[np.float64]  #: w [-]
    adapt: NDArray[np.float64]  #: gamma [1/(rad s), 1/(m s)]
    lead: NDArray[np.float64]  #: tau [s]


@dataclass(frozen=True)
class Genome:
    """Layout of an individual: which parameter of which actuator each gene is."""

    genes: tuple[Gene, ...]
    n: int  #: actuators
    #: The controller's option values (N,) each, for the actuators whose option is not a gene.
    fixed_band: tuple[float, ...] = ()
    fixed_adapt: tuple[float, ...] = ()
    fixed_lead: tuple[float, ...] = ()

    @property
    def options(self) -> bool:
        """True when the options' gains are genes (more than k_p)."""
        return len(self.genes) > self.n

    @property
    def lower(self) -> tuple[float, ...]:
        return tuple(g.lower for g in self.genes)

    @property
    def upper(self) -> tuple[float, ...]:
        return tuple(g.upper for g in self.genes)

    def index(self, param: str, actuator: int) -> int | None:
        """Position of a gene in the genome, or None when it is not a gene."""
        for j, g in enumerate(self.genes):
            if g.param == param and g.actuator == actuator:
                return j
        return None

    def k_p(self, population: ArrayLike) -> NDArray[np.float64]:
        """The gains k_p (K, N) of a population (K, genes): always its first N genes."""
        pop = np.atleast_2d(np.asarray(population, dtype=float))
        return np.ascontiguousarray(pop[:, : self.n])

    def option_values(self, population: ArrayLike) -> OptionValues:
        """The options' values (K, N) each of a population (K, genes)."""
        pop = np.atleast_2d(np.asarray(population, dtype=float))
        k = pop.shape[0]
        out = {}
        for param, fixed in zip(OPTION_GENES, (self.fixed_band, self.fixed_adapt, self.fixed_lead)):
            a = np.broadcast_to(np.asarray(fixed, dtype=float), (k, self.n)).copy()
            for j, g in enumerate(self.genes):
                if g.param == param:
                    a[:, g.actuator] = pop[:, j]
            out[param] = np.ascontiguousarray(a)
        return OptionValues(out["deadband_band"], out["deadband_adapt_rate"], out["ff_lead"])

    def params(self, individual: ArrayLike) -> dict[str, list[float]]:
        """The controller parameters of one individual (N,) each: ``k_p`` and, with the options
        as genes, ``deadband_band``, ``deadband_adapt_rate``, ``ff_lead``."""
        x = np.atleast_2d(np.asarray(individual, dtype=float))[:1]
        out = {"k_p": self.k_p(x)[0].tolist()}
        if self.options:
            v = self.option_values(x)
            out.update(deadband_band=v.band[0].tolist(), deadband_adapt_rate=v.adapt[0].tolist(),
                       ff_lead=v.lead[0].tolist())
        return out

    def start(self, cfg: ControllerConfig) -> NDArray[np.float64]:
        """The individual of a controller configuration (its k_p and option values), clipped
        to the bounds: the GA's starting point (e.g. the preset)."""
        values = {"k_p": cfg.k_p, "deadband_band": cfg.deadband_band,
                  "deadband_adapt_rate": cfg.deadband_adapt_rate, "ff_lead": cfg.ff_lead}
        x = np.array([float(values[g.param][g.actuator]) for g in self.genes])
        return np.clip(x, self.lower, self.upper)


def option_bounds(
    cfg: ControllerConfig, omega_n: Sequence[float], goal_tolerance: Sequence[float],
    units: Sequence[str],
) -> dict[str, list[tuple[float, float]]]:
    """Search bounds of the option genes per actuator (module docstring gives the reasons).

    :param omega_n: the path generator's natural frequencies [rad/s] (crane file, Table 1).
    :param goal_tolerance: the path generator's goal tolerance [rad, m]; 0 (check off): the
        paper's simulated error limits (0.04 rad, 0.01 m, Fig 15) stand in.
    :returns: {param: [(lower, upper) per actuator]}.
    """
    from .tuner import ERROR_LIMIT

    band, adapt, lead = [], [], []
    for i in range(cfg.n):
        band.append((0.0, round(min(cfg.deadband_out[i], -cfg.deadband_in[i]), 6)))
        tol = goal_tolerance[i] if goal_tolerance[i] > 0 else ERROR_LIMIT.get(units[i], 0.01)
        adapt.append((0.0, round(cfg.deadband_adapt_max[i] * omega_n[i] / tol, 3)))
        lead.append((0.0, round(min(1.0 / omega_n[i], FF_LEAD_LIMIT), 4)))
    return {"deadband_band": band, "deadband_adapt_rate": adapt, "ff_lead": lead}


def _unit(param: str, unit: str) -> str:
    return {"k_p": f"1/{unit}", "deadband_band": "-", "deadband_adapt_rate": f"1/({unit} s)", "ff_lead": "s"}[param]


def make_genome(
    cfg: ControllerConfig, units: Sequence[str], k_p_lower: Sequence[float], k_p_upper: Sequence[float],
    options: bool = False, bounds: dict[str, list[tuple[float, float]]] | None = None,
) -> Genome:
    """The genome: k_p with its bounds, and with ``options`` the option genes with ``bounds``
    (:func:`option_bounds`); the two deadband options only where eq 34 is on."""
    n = cfg.n
    genes = [Gene("k_p", i, float(k_p_lower[i]), float(k_p_upper[i]), _unit("k_p", units[i])) for i in range(n)]
    if options:
        if bounds is None:
            raise ValueError("option genes need their bounds (option_bounds)")
        for param in OPTION_GENES:
            for i in range(n):
                if param != "ff_lead" and not cfg.deadband_compensation[i]:
                    continue
                lo, hi = bounds[param][i]
                genes.append(Gene(param, i, float(lo), float(hi), _unit(param, units[i])))
    comp = np.asarray(cfg.deadband_compensation, dtype=bool)
    return Genome(
        genes=tuple(genes), n=n,
        fixed_band=tuple(np.where(comp, cfg.deadband_band, 0.0).tolist()),
        fixed_adapt=tuple(np.where(comp, cfg.deadband_adapt_rate, 0.0).tolist()),
        fixed_lead=tuple(float(v) for v in cfg.ff_lead),
    )

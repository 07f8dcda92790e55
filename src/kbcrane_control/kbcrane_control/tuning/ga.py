"""The paper's simplified genetic algorithm (Jensen et al. 2020, Section 5.1, Fig 12).

One generation, from a population sorted best to worst by the objective (eq 30):

1. Parents: pairs of ranks in the Table 3 sequence (1,2), (1,3), (2,3), (1,4), (2,4), (3,4),
   (1,5), ... -- every pair (a, b) with a < b, ordered by b then a -- until there are enough
   pairs for the offspring (:func:`parent_pairs`).
2. Crossover, eq 31: y_ab = x_a * R_ab + x_b * (1 - R_ab), R_ab uniform in [0, 1]
   (:func:`crossover`).
3. Mutation of 20 % of the individuals, randomly selected, eqs 32-33 (:func:`mutate`):
   r_m = (u_b - l_b) * k_m, then z_ab = y_ab + r_m * R - r_m / 2 (see the eq 33 choice below).
4. Bounds: each gene clipped to its [l_b, u_b].
5. Elitism: the best 2 % (at least 1) are copied unchanged into the new generation; they keep
   their objective value, so the best objective never rises from generation to generation.

Choices where the paper is ambiguous (each a :class:`GaConfig` field, each tested in
``test_ga.py``):

- **Eq 31, R per pair** (``crossover_per_gene=False``): eq 31 indexes R by the pair only
  ("R_a,b = random number [0,1] for crossover between a and b"), so one weight per pair, and
  the offspring lies on the segment between its parents. ``test_crossover_weight_is_per_pair``.
- **Eq 33, symmetric** (``symmetric_mutation=True``): as printed, z = y + r_m R + r_m / 2 with
  R in [0, 1] only ever *increases* a gene (by r_m/2 .. 3 r_m/2); with clipping every mutated
  gene would ratchet to its upper bound. That is almost certainly a typo for
  z = y + r_m R - r_m / 2, uniform in [y - r_m/2, y + r_m/2], the usual uniform mutation of
  the paper's reference [30]. ``symmetric_mutation=False`` gives eq 33 exactly as printed.
  ``test_mutation_symmetric_eq33`` and ``test_mutation_as_printed_only_increases``.
- **Eq 33, R per gene** (``mutation_per_gene=True``): one R per gene of the mutated
  individual. A single R per individual would move every gene by the same fraction of its
  range in the same direction, i.e. mutation could only explore along the diagonal of the
  bounds box. ``test_mutation_draws_per_gene``.
- **Which 20 %**: ``round(0.2 * P)`` distinct individuals drawn among the offspring (the
  elites are copied *unchanged*), without replacement.
- **Counting generations**: generation 0 is the initial population, uniform in the bounds;
  ``generations = G`` evaluates G populations (G - 1 steps of this module).

Seedable and reproducible: every random draw comes from the caller's ``numpy.random.Generator``
in a fixed order. Pure numpy; no simulation here (the objective is the caller's callable).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Fraction of the population mutated per generation (Section 5.1: 20 %).
MUTATION_FRACTION = 0.2
#: Fraction of the population copied unchanged (Section 5.1: the best 2 %).
ELITE_FRACTION = 0.02


class GaError(ValueError):
    """A GA configuration or argument is unusable; the message names it."""


@dataclass(frozen=True)
class GaConfig:
    """Fixed configuration of the GA.

    Bounds are per gene, in the gene's unit (for the controller gains: 1/rad, 1/m, 1/m).
    """

    lower: tuple[float, ...]  #: l_b of eq 32, per gene
    upper: tuple[float, ...]  #: u_b of eq 32, per gene
    population: int = 50  #: individuals per generation, >= 2
    #: k_m of eq 32, in [0, 1]. The paper gives no value; 0.2 converged fastest of a sweep of
    #: k_m on the demo path (figures in docs/tuning.md, "the choices where the paper is ambiguous").
    mutation_factor: float = 0.2
    mutation_fraction: float = MUTATION_FRACTION  #: share of individuals mutated
    elite_fraction: float = ELITE_FRACTION  #: share copied unchanged (at least 1)
    crossover_per_gene: bool = False  #: eq 31: one R per pair (False) or per gene (True)
    mutation_per_gene: bool = True  #: eq 33: one R per gene (True) or per individual (False)
    symmetric_mutation: bool = True  #: eq 33: "- r_m/2" (True) or as printed "+ r_m/2" (False)

    @property
    def n_genes(self) -> int:
        """Number of genes per individual."""
        return len(self.lower)

    @property
    def n_elite(self) -> int:
        """Individuals copied unchanged: the best 2 % (at least 1)."""
        # The small epsilon makes 0.02 * 50 count as 1 despite binary rounding.
        return max(1, math.floor(self.elite_fraction * self.population + 1e-9))

    @property
    def n_offspring(self) -> int:
        """Individuals made by crossover each generation."""
        return self.population - self.n_elite

    @property
    def n_mutate(self) -> int:
        """Offspring mutated each generation: 20 % of the population, at most every offspring."""
        return min(self.n_offspring, round(self.mutation_fraction * self.population))

    def validate(self) -> str | None:
        """Why this configuration is unusable (naming the field), or None."""
        if len(self.lower) == 0 or len(self.lower) != len(self.upper):
            return f"lower and upper bounds need one value per gene each, got {len(self.lower)} and {len(self.upper)}"
        for i, (lo, hi) in enumerate(zip(self.lower, self.upper)):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                return f"bounds of gene {i} must be finite with lower < upper, got [{lo}, {hi}]"
        if self.population < 2:
            return f"population must be >= 2 (crossover needs a pair), got {self.population}"
        if not (0.0 <= self.mutation_factor <= 1.0):
            return f"mutation_factor k_m must be in [0, 1], got {self.mutation_factor}"
        if not (0.0 <= self.mutation_fraction <= 1.0):
            return f"mutation_fraction must be in [0, 1], got {self.mutation_fraction}"
        if not (0.0 <= self.elite_fraction < 1.0):
            return f"elite_fraction must be in [0, 1), got {self.elite_fraction}"
        if self.n_elite >= self.population:
            return f"population {self.population} leaves no room for offspring after {self.n_elite} elites"
        return None

    def checked(self) -> GaConfig:
        """Return self, or raise :class:`GaError` with the reason from :meth:`validate`."""
        reason = self.validate()
        if reason is not None:
            raise GaError(reason)
        return self


# -- operators (pure, randomness passed in) ------------------------------------------------------
def parent_pairs(n_pairs: int) -> NDArray[np.intp]:
    """The first ``n_pairs`` parent pairs of Table 3, as 0-based ranks (n_pairs, 2).

    Table 3 (1-based): (1,2), (1,3), (2,3), (1,4), (2,4), (3,4), (1,5), ... i.e. for
    b = 2, 3, ...: (1, b), (2, b), ..., (b-1, b). In 0-based ranks, pair number p has
    b = the largest integer with b (b - 1) / 2 <= p and a = p - b (b - 1) / 2.
    """
    if n_pairs < 0:
        raise GaError(f"n_pairs must be >= 0, got {n_pairs}")
    p = np.arange(n_pairs)
    # b (b - 1) / 2 <= p < (b + 1) b / 2 solved in integers (isqrt is exact, no float rounding).
    b = np.array([(1 + math.isqrt(1 + 8 * int(q))) // 2 for q in p], dtype=np.intp)
    a = p - b * (b - 1) // 2
    return np.stack([a, b], axis=1).astype(np.intp) if n_pairs else np.empty((0, 2), dtype=np.intp)


def ranks_needed(n_pairs: int) -> int:
    """How many best-ranked individuals the first ``n_pairs`` Table 3 pairs use."""
    return 0 if n_pairs == 0 else int(parent_pairs(n_pairs)[-1, 1]) + 1


def crossover(x_a: ArrayLike, x_b: ArrayLike, r: ArrayLike) -> NDArray[np.float64]:
    """Eq 31: y_ab = x_a * R_ab + x_b * (1 - R_ab).

    :param x_a, x_b: parents (n, N).
    :param r: weights R in [0, 1]: (n, 1) for one weight per pair, (n, N) for one per gene.
    :returns: the offspring (n, N).
    """
    xa = np.asarray(x_a, dtype=float)
    xb = np.asarray(x_b, dtype=float)
    r = np.asarray(r, dtype=float)
    return xa * r + xb * (1.0 - r)


def mutation_range(lower: ArrayLike, upper: ArrayLike, k_m: float) -> NDArray[np.float64]:
    """Eq 32: r_m = (u_b - l_b) * k_m per gene."""
    return (np.asarray(upper, dtype=float) - np.asarray(lower, dtype=float)) * k_m


def mutate(y: ArrayLike, r_m: ArrayLike, r: ArrayLike, symmetric: bool = True) -> NDArray[np.float64]:
    """Eq 33: z = y + r_m * R - r_m / 2 (``symmetric``, uniform in y +- r_m / 2).

    Eq 33 as printed, z = y + r_m * R + r_m / 2 (``symmetric=False``), only ever increases a
    gene, almost certainly a sign typo; see the module docstring.

    :param y: individuals to mutate (n, N).
    :param r_m: mutation range of eq 32 (N,).
    :param r: R in [0, 1]: (n, N) per gene or (n, 1) per individual.
    """
    y = np.asarray(y, dtype=float)
    r_m = np.asarray(r_m, dtype=float)
    shift = r_m * np.asarray(r, dtype=float)
    return y + shift - 0.5 * r_m if symmetric else y + shift + 0.5 * r_m


def clip_to_bounds(x: ArrayLike, lower: ArrayLike, upper: ArrayLike) -> NDArray[np.float64]:
    """Each gene clipped to its [l_b, u_b]."""
    return np.minimum(np.maximum(np.asarray(x, dtype=float), lower), upper)


def sort_population(
    population: ArrayLike, objective: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Population and objective sorted best (smallest objective) to worst.

    A stable sort, so ties keep their order (reproducible). A NaN objective (a failed
    simulation) sorts as the worst.
    """
    pop = np.asarray(population, dtype=float)
    f = np.asarray(objective, dtype=float)
    order = np.argsort(np.where(np.isnan(f), np.inf, f), kind="stable")
    return pop[order], f[order]


def initial_population(cfg: GaConfig, rng: np.random.Generator) -> NDArray[np.float64]:
    """Generation 0: every gene uniform in its bounds, (P, N)."""
    lo = np.asarray(cfg.lower)
    hi = np.asarray(cfg.upper)
    return lo + (hi - lo) * rng.random((cfg.population, cfg.n_genes))


@dataclass(frozen=True)
class Offspring:
    """What one GA step made, for tests and logs (ranks are 0-based in the sorted parents)."""

    population: NDArray[np.float64]  #: new generation (P, N): elites first, then offspring
    n_elite: int  #: the first n_elite rows are the unchanged elites
    pairs: NDArray[np.intp]  #: parent ranks of each offspring (P - n_elite, 2)
    weights: NDArray[np.float64]  #: eq 31 R per offspring, (P - n_elite, 1) or (.., N)
    mutated: NDArray[np.intp]  #: offspring rows (0-based among the offspring) that were mutated


def next_generation(sorted_population: ArrayLike, cfg: GaConfig, rng: np.random.Generator) -> Offspring:
    """One GA step from a population already sorted best to worst (see the module docstring).

    Random draws, in this order: the eq 31 weights, the choice of individuals to mutate, the
    eq 33 R values.
    """
    x = np.asarray(sorted_population, dtype=float)
    if x.shape != (cfg.population, cfg.n_genes):
        raise GaError(f"population has shape {x.shape}, expected ({cfg.population}, {cfg.n_genes})")
    lo = np.asarray(cfg.lower)
    hi = np.asarray(cfg.upper)
    n_off = cfg.n_offspring
    pairs = parent_pairs(n_off)
    r = rng.random((n_off, cfg.n_genes if cfg.crossover_per_gene else 1))
    y = crossover(x[pairs[:, 0]], x[pairs[:, 1]], r)
    mutated = np.sort(rng.choice(n_off, size=cfg.n_mutate, replace=False)).astype(np.intp)
    r_mut = rng.random((mutated.size, cfg.n_genes if cfg.mutation_per_gene else 1))
    y[mutated] = mutate(y[mutated], mutation_range(lo, hi, cfg.mutation_factor), r_mut, cfg.symmetric_mutation)
    y = clip_to_bounds(y, lo, hi)
    new = np.concatenate([x[: cfg.n_elite], y], axis=0)
    return Offspring(population=new, n_elite=cfg.n_elite, pairs=pairs, weights=r, mutated=mutated)


# -- the whole run -------------------------------------------------------------------------------
@dataclass
class GaResult:
    """A finished GA run. Per-generation arrays have one row per evaluated generation."""

    best: NDArray[np.float64]  #: best individual of the last generation (N,)
    best_objective: float
    history_best: list[float] = field(default_factory=list)  #: best objective per generation
    history_mean: list[float] = field(default_factory=list)  #: mean objective per generation
    history_best_genes: list[NDArray[np.float64]] = field(default_factory=list)
    population: NDArray[np.float64] | None = None  #: last generation, sorted (P, N)
    objective: NDArray[np.float64] | None = None  #: its objective values, sorted (P,)
    evaluations: int = 0  #: individuals simulated in total


#: evaluate(population (K, N)) -> objective (K,), lower is better.
Evaluate = Callable[[NDArray[np.float64]], NDArray[np.float64]]
#: on_generation(generation index, sorted population, sorted objective).
OnGeneration = Callable[[int, NDArray[np.float64], NDArray[np.float64]], None]


def run_ga(
    evaluate: Evaluate,
    cfg: GaConfig,
    generations: int,
    rng: np.random.Generator,
    on_generation: OnGeneration | None = None,
    initial: ArrayLike | None = None,
) -> GaResult:
    """Run the GA for ``generations`` evaluated populations (generation 0 included).

    Only the offspring are evaluated: the elites keep the objective they had, which both saves
    a simulation per elite and guarantees the best objective never rises.

    :param evaluate: objective of a whole population at once (the closed loop batch).
    :param initial: generation 0 (P, N) instead of the uniform random one.
    """
    cfg.checked()
    if generations < 1:
        raise GaError(f"generations must be >= 1, got {generations}")
    pop = initial_population(cfg, rng) if initial is None else clip_to_bounds(initial, cfg.lower, cfg.upper)
    if pop.shape != (cfg.population, cfg.n_genes):
        raise GaError(f"initial population has shape {pop.shape}, expected ({cfg.population}, {cfg.n_genes})")
    f = np.asarray(evaluate(pop), dtype=float)
    evaluations = pop.shape[0]
    result = GaResult(best=pop[0], best_objective=math.inf)
    for g in range(generations):
        pop, f = sort_population(pop, f)
        result.history_best.append(float(f[0]))
        result.history_mean.append(float(np.mean(f[np.isfinite(f)])) if np.isfinite(f).any() else math.nan)
        result.history_best_genes.append(pop[0].copy())
        if on_generation is not None:
            on_generation(g, pop, f)
        if g == generations - 1:
            break
        step = next_generation(pop, cfg, rng)
        f_new = np.empty(cfg.population)
        f_new[: step.n_elite] = f[: step.n_elite]
        f_new[step.n_elite:] = evaluate(step.population[step.n_elite:])
        evaluations += cfg.population - step.n_elite
        pop, f = step.population, f_new
    result.best = pop[0].copy()
    result.best_objective = float(f[0])
    result.population = pop
    result.objective = f
    result.evaluations = evaluations
    return result


def bounds_from_pairs(pairs: Sequence[Sequence[float]]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """((lo, hi), ...) per gene -> (lower, upper) tuples."""
    return tuple(float(p[0]) for p in pairs), tuple(float(p[1]) for p in pairs)

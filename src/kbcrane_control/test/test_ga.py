"""The GA operators of Section 5.1 against hand-computed cases (Table 3, eqs 31-33, elitism)."""

from __future__ import annotations

import numpy as np
import pytest

from kbcrane_control.tuning.ga import (
    GaConfig,
    GaError,
    clip_to_bounds,
    crossover,
    initial_population,
    mutate,
    mutation_range,
    next_generation,
    parent_pairs,
    ranks_needed,
    run_ga,
    sort_population,
)

LOWER = (0.5, 0.5, 1.0)
UPPER = (20.5, 10.5, 41.0)


def cfg(**kw: object) -> GaConfig:
    base = {"lower": LOWER, "upper": UPPER, "population": 50, "mutation_factor": 0.1}
    base.update(kw)
    return GaConfig(**base).checked()  # type: ignore[arg-type]


# -- Table 3 --------------------------------------------------------------------------------
def test_parent_pairs_table3_order() -> None:
    # Table 3, 1-based: x1 x2, x1 x3, x2 x3, x1 x4, x2 x4, x3 x4, x1 x5, x2 x5, x3 x5, x4 x5
    expected = [(1, 2), (1, 3), (2, 3), (1, 4), (2, 4), (3, 4), (1, 5), (2, 5), (3, 5), (4, 5), (1, 6)]
    got = [(a + 1, b + 1) for a, b in parent_pairs(11).tolist()]
    assert got == expected


def test_parent_pairs_enumerates_every_pair_once() -> None:
    pairs = parent_pairs(45)  # all pairs of the best 10
    assert len({tuple(p) for p in pairs.tolist()}) == 45
    assert np.all(pairs[:, 0] < pairs[:, 1])
    assert pairs.max() == 9
    # 49 offspring of a population of 50 use only the best 11 ranks.
    assert ranks_needed(49) == 11
    assert parent_pairs(0).shape == (0, 2)


# -- eq 31 ----------------------------------------------------------------------------------
def test_crossover_eq31_hand_computed() -> None:
    xa = np.array([[2.0, 10.0, 20.0]])
    xb = np.array([[4.0, 20.0, 40.0]])
    # y = xa R + xb (1 - R), R = 0.25: 0.5 + 3 = 3.5; 2.5 + 15 = 17.5; 5 + 30 = 35
    np.testing.assert_allclose(crossover(xa, xb, [[0.25]]), [[3.5, 17.5, 35.0]])
    np.testing.assert_allclose(crossover(xa, xb, [[1.0]]), xa)
    np.testing.assert_allclose(crossover(xa, xb, [[0.0]]), xb)
    # per gene weights (the alternative reading)
    np.testing.assert_allclose(crossover(xa, xb, [[0.0, 0.5, 1.0]]), [[4.0, 15.0, 20.0]])


def test_crossover_weight_is_per_pair() -> None:
    """Eq 31's R_ab is one number per pair: every unmutated offspring lies on the segment
    between its parents, with the same R for all genes."""
    c = cfg(mutation_fraction=0.0)
    rng = np.random.default_rng(3)
    pop, _ = sort_population(initial_population(c, rng), rng.random(c.population))
    step = next_generation(pop, c, rng)
    assert step.weights.shape == (c.n_offspring, 1)
    y = step.population[step.n_elite:]
    xa, xb = pop[step.pairs[:, 0]], pop[step.pairs[:, 1]]
    r_gene = (y - xb) / (xa - xb)  # R recovered from each gene separately
    np.testing.assert_allclose(r_gene, np.repeat(step.weights, 3, axis=1), rtol=1e-9, atol=1e-9)
    assert np.all((step.weights >= 0.0) & (step.weights <= 1.0))


def test_crossover_per_gene_option() -> None:
    c = cfg(mutation_fraction=0.0, crossover_per_gene=True)
    rng = np.random.default_rng(3)
    pop = initial_population(c, rng)
    step = next_generation(pop, c, rng)
    assert step.weights.shape == (c.n_offspring, 3)


# -- eqs 32, 33 -----------------------------------------------------------------------------
def test_mutation_range_eq32_hand_computed() -> None:
    # r_m = (u_b - l_b) k_m = (20, 10, 40) * 0.1
    np.testing.assert_allclose(mutation_range(LOWER, UPPER, 0.1), [2.0, 1.0, 4.0])
    np.testing.assert_allclose(mutation_range(LOWER, UPPER, 0.0), [0.0, 0.0, 0.0])


def test_mutation_symmetric_eq33() -> None:
    """Eq 33 with the sign read as "- r_m/2": z = y + r_m R - r_m / 2, uniform in y +- r_m/2."""
    y = np.array([[10.0, 5.0, 20.0]])
    r_m = np.array([2.0, 1.0, 4.0])
    # R = 0: y - r_m/2; R = 0.5: y; R = 1: y + r_m/2
    np.testing.assert_allclose(mutate(y, r_m, [[0.0, 0.5, 1.0]]), [[9.0, 5.0, 22.0]])
    rng = np.random.default_rng(0)
    z = mutate(np.zeros((20000, 3)), r_m, rng.random((20000, 3)))
    assert np.all(np.abs(z) <= r_m / 2)
    np.testing.assert_allclose(z.mean(axis=0), 0.0, atol=0.02)  # unbiased


def test_mutation_as_printed_only_increases() -> None:
    """Eq 33 exactly as printed, z = y + r_m R + r_m / 2: every gene rises by r_m/2 .. 3 r_m/2."""
    y = np.array([[10.0, 5.0, 20.0]])
    r_m = np.array([2.0, 1.0, 4.0])
    np.testing.assert_allclose(mutate(y, r_m, [[0.0, 0.5, 1.0]], symmetric=False), [[11.0, 6.0, 26.0]])
    rng = np.random.default_rng(0)
    z = mutate(np.zeros((1000, 3)), r_m, rng.random((1000, 3)), symmetric=False)
    assert np.all(z >= r_m / 2) and np.all(z <= 1.5 * r_m)


def test_printed_eq33_ratchets_genes_to_the_upper_bound() -> None:
    """Why the printed sign is a typo: with it the GA drifts to the upper bounds whatever the
    objective (here the minimum is at the lower bounds)."""
    def f(p: np.ndarray) -> np.ndarray:
        return ((p - np.asarray(LOWER)) ** 2).sum(axis=1)

    printed = run_ga(f, cfg(symmetric_mutation=False, mutation_factor=0.3), 30, np.random.default_rng(1))
    fixed = run_ga(f, cfg(symmetric_mutation=True, mutation_factor=0.3), 30, np.random.default_rng(1))
    assert fixed.best_objective < printed.best_objective
    pop = printed.population
    assert pop is not None
    assert np.mean(pop[:, 1]) > np.mean(fixed.population[:, 1])  # type: ignore[index]


def test_mutation_draws_per_gene_and_exact_draw_order() -> None:
    """The step replayed by hand from the same seed: eq 31 R per pair, then the 20 % chosen,
    then eq 33 R per gene; clipped to the bounds."""
    c = cfg(mutation_factor=0.5)
    pop, _ = sort_population(initial_population(c, np.random.default_rng(5)), np.arange(50.0))
    step = next_generation(pop, c, np.random.default_rng(11))

    rng = np.random.default_rng(11)
    pairs = parent_pairs(49)
    r = rng.random((49, 1))
    y = crossover(pop[pairs[:, 0]], pop[pairs[:, 1]], r)
    idx = np.sort(rng.choice(49, size=10, replace=False))
    r_mut = rng.random((10, 3))
    y[idx] = mutate(y[idx], mutation_range(LOWER, UPPER, 0.5), r_mut)
    expected = np.concatenate([pop[:1], clip_to_bounds(y, LOWER, UPPER)])
    np.testing.assert_array_equal(step.population, expected)
    np.testing.assert_array_equal(step.mutated, idx)
    # per gene: the three genes of one mutated offspring move by different fractions
    assert len(set(np.round(r_mut[0], 12))) == 3


def test_twenty_percent_mutated_and_two_percent_elite() -> None:
    assert (cfg().n_elite, cfg().n_offspring, cfg().n_mutate) == (1, 49, 10)
    assert (cfg(population=100).n_elite, cfg(population=100).n_mutate) == (2, 20)
    assert (cfg(population=10).n_elite, cfg(population=10).n_mutate) == (1, 2)  # at least 1 elite
    assert cfg(population=150).n_elite == 3
    c = cfg()
    step = next_generation(initial_population(c, np.random.default_rng(0)), c, np.random.default_rng(1))
    assert step.mutated.size == 10 and len(set(step.mutated.tolist())) == 10


def test_children_stay_in_bounds() -> None:
    c = cfg(mutation_factor=1.0, mutation_fraction=1.0)
    rng = np.random.default_rng(2)
    pop = initial_population(c, rng)
    for _ in range(5):
        pop = next_generation(pop, c, rng).population
        assert np.all(pop >= np.asarray(LOWER)) and np.all(pop <= np.asarray(UPPER))
    np.testing.assert_allclose(clip_to_bounds([[0.0, 11.0, 5.0]], LOWER, UPPER), [[0.5, 10.5, 5.0]])


# -- elitism --------------------------------------------------------------------------------
def test_elites_copied_unchanged() -> None:
    c = cfg(population=100)
    rng = np.random.default_rng(4)
    pop, _ = sort_population(initial_population(c, rng), rng.random(100))
    step = next_generation(pop, c, rng)
    np.testing.assert_array_equal(step.population[:2], pop[:2])
    assert step.n_elite == 2


def test_sort_population_best_first_nan_last() -> None:
    pop = np.array([[1.0], [2.0], [3.0], [4.0]])
    sp, sf = sort_population(pop, [3.0, np.nan, 1.0, 2.0])
    np.testing.assert_array_equal(sp[:, 0], [3.0, 4.0, 1.0, 2.0])
    assert np.isnan(sf[-1])


def test_elitism_best_objective_never_rises() -> None:
    """Even on a noisy objective (a new noise draw every evaluation) the best never rises:
    the elites keep the objective they were ranked by."""
    noise = np.random.default_rng(99)

    def noisy(p: np.ndarray) -> np.ndarray:
        return ((p - 5.0) ** 2).sum(axis=1) + noise.normal(0.0, 5.0, p.shape[0])

    res = run_ga(noisy, cfg(), 25, np.random.default_rng(0))
    best = np.asarray(res.history_best)
    assert np.all(np.diff(best) <= 0.0)
    assert len(best) == 25 and res.evaluations == 50 + 24 * 49


def test_ga_minimizes_a_quadratic() -> None:
    target = np.array([3.0, 7.0, 11.0])
    res = run_ga(lambda p: ((p - target) ** 2).sum(axis=1), cfg(), 30, np.random.default_rng(0))
    np.testing.assert_allclose(res.best, target, atol=0.3)
    assert res.history_best[-1] < res.history_best[0]


def test_same_seed_same_result_other_seed_differs() -> None:
    def f(p: np.ndarray) -> np.ndarray:
        return ((p - 4.0) ** 2).sum(axis=1)

    a = run_ga(f, cfg(), 10, np.random.default_rng(42))
    b = run_ga(f, cfg(), 10, np.random.default_rng(42))
    c = run_ga(f, cfg(), 10, np.random.default_rng(43))
    np.testing.assert_array_equal(a.best, b.best)
    assert a.history_best == b.history_best
    assert not np.array_equal(a.best, c.best)


def test_initial_population_option_and_one_generation() -> None:
    c = cfg(population=4)
    init = np.array([[1.0, 1.0, 2.0], [2.0, 2.0, 3.0], [3.0, 3.0, 4.0], [99.0, 99.0, 99.0]])
    res = run_ga(lambda p: p.sum(axis=1), c, 1, np.random.default_rng(0), initial=init)
    np.testing.assert_array_equal(res.best, [1.0, 1.0, 2.0])
    assert res.population is not None and res.population.max() <= 41.0  # clipped into the bounds
    assert res.evaluations == 4


@pytest.mark.parametrize(
    ("kw", "word"),
    [
        ({"lower": (1.0,), "upper": (1.0,)}, "lower < upper"),
        ({"lower": (1.0, 2.0), "upper": (3.0,)}, "one value per gene"),
        ({"population": 1}, "population"),
        ({"mutation_factor": 1.5}, "k_m"),
        ({"mutation_fraction": -0.1}, "mutation_fraction"),
        ({"elite_fraction": 1.0}, "elite_fraction"),
    ],
)
def test_config_validation_names_the_field(kw: dict, word: str) -> None:
    base = {"lower": LOWER, "upper": UPPER}
    base.update(kw)
    reason = GaConfig(**base).validate()  # type: ignore[arg-type]
    assert reason is not None and word in reason
    with pytest.raises(GaError):
        GaConfig(**base).checked()  # type: ignore[arg-type]


def test_run_ga_rejects_bad_arguments() -> None:
    with pytest.raises(GaError, match="generations"):
        run_ga(lambda p: p.sum(axis=1), cfg(), 0, np.random.default_rng(0))
    with pytest.raises(GaError, match="shape"):
        next_generation(np.zeros((3, 3)), cfg(), np.random.default_rng(0))

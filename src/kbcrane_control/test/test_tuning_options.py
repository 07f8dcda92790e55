"""The GA with the options beyond the paper as genes (issue 17): genome layout, bounds, the
written file, and one small GA run checked through the independent ROS-free closed loop."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from kbcrane_base.params_file import load_with_overrides
from kbcrane_control.controller import NODE_NAME, ControllerConfig
from kbcrane_control.tuning.closed_loop import run_closed_loop
from kbcrane_control.tuning.ga import GaConfig
from kbcrane_control.tuning.options import OPTION_GENES, make_genome, option_bounds
from kbcrane_control.tuning.report import gains_fragment, write_gains_fragment
from kbcrane_control.tuning.tuner import (
    default_bounds,
    default_genome,
    evaluate_population,
    make_problem,
    tune,
    write_run,
)

PRESET = ("beyond_paper.yaml",)
#: A short move (one segment of every actuator), ~5 s with the settle time (as test_tuning.py).
SHORT = [[0.15, 1.53, 1.37]]


@pytest.fixture(scope="module")
def paper_problem():
    return make_problem(waypoints=SHORT, settle=1.0)


@pytest.fixture(scope="module")
def preset_problem():
    return make_problem(waypoints=SHORT, settle=1.0, overrides=PRESET)


def test_paper_genome_is_k_p_alone(paper_problem) -> None:
    """Without an option on, the genome is the paper's: k_p with default_bounds, nothing else."""
    g = default_genome(paper_problem)
    assert not g.options
    assert [(x.param, x.actuator) for x in g.genes] == [("k_p", 0), ("k_p", 1), ("k_p", 2)]
    assert (g.lower, g.upper) == default_bounds(paper_problem)


def test_preset_genome_layout_and_bounds(preset_problem) -> None:
    """The preset turns the option genes on: k_p, then band, adaptation rate, lead per actuator,
    with the documented bounds from the crane file (HMF 2020K4) and the preset inside them."""
    g = default_genome(preset_problem)
    cfg = preset_problem.controller
    assert g.options and len(g.genes) == 12
    assert [x.param for x in g.genes] == ["k_p"] * 3 + [p for p in OPTION_GENES for _ in range(3)]
    assert [x.actuator for x in g.genes] == [0, 1, 2] * 4
    by = {(x.param, x.actuator): (x.lower, x.upper) for x in g.genes}
    # band: [0, min(u+, -u-)] of Table 5 (0.23/-0.26, 0.24/-0.22, 0.21/-0.31)
    assert [by["deadband_band", i] for i in range(3)] == [(0.0, 0.23), (0.0, 0.22), (0.0, 0.21)]
    # rate: [0, adapt_max * omega_n / goal_tolerance] = 0.06 * [1, 4, 5] / [0.01, 0.003, 0.003]
    np.testing.assert_allclose([by["deadband_adapt_rate", i][1] for i in range(3)], [6.0, 80.0, 100.0])
    # lead: [0, min(1 / omega_n, 1 s)] with omega_n [1, 4, 5] rad/s
    np.testing.assert_allclose([by["ff_lead", i][1] for i in range(3)], [1.0, 0.25, 0.2])
    start = g.start(cfg)
    assert np.all(start >= g.lower) and np.all(start <= g.upper)
    # The start is the preset itself (inside its bounds, nothing clipped).
    p = g.params(start)
    assert p["k_p"] == list(cfg.k_p) and p["deadband_band"] == list(cfg.deadband_band)
    assert p["deadband_adapt_rate"] == list(cfg.deadband_adapt_rate) and p["ff_lead"] == list(cfg.ff_lead)


def test_split_of_a_population_per_copy(preset_problem) -> None:
    """Each row's genes land in its own copy's k_p and option values."""
    g = default_genome(preset_problem)
    pop = np.arange(24, dtype=float).reshape(2, 12)
    np.testing.assert_array_equal(g.k_p(pop), pop[:, :3])
    v = g.option_values(pop)
    np.testing.assert_array_equal(v.band, pop[:, 3:6])
    np.testing.assert_array_equal(v.adapt, pop[:, 6:9])
    np.testing.assert_array_equal(v.lead, pop[:, 9:12])


def test_tune_options_on_the_papers_file_starts_from_off(paper_problem) -> None:
    """--tune-options on the paper's file: the same 12 genes, starting with every option off."""
    g = default_genome(paper_problem, options=True)
    assert g.options and len(g.genes) == 12
    start = g.start(paper_problem.controller)
    np.testing.assert_array_equal(start[3:], 0.0)
    assert not default_genome(make_problem(waypoints=SHORT, settle=1.0, overrides=PRESET), options=False).options


def test_no_deadband_genes_where_eq34_is_off(preset_problem) -> None:
    """An actuator whose valve driver compensates its own deadband (eq 34 off) has no band or
    adaptation gene (beyond() switches them off there); its lead is still a gene."""
    cfg = dataclasses.replace(preset_problem.controller, deadband_compensation=(True, False, True))
    b = option_bounds(cfg, [1.0, 4.0, 5.0], [0.01, 0.003, 0.003], ["rad", "m", "m"])
    g = make_genome(cfg, ["rad", "m", "m"], [1, 1, 1], [10, 80, 100], options=True, bounds=b)
    assert [(x.param, x.actuator) for x in g.genes if x.param != "k_p"] == [
        ("deadband_band", 0), ("deadband_band", 2), ("deadband_adapt_rate", 0), ("deadband_adapt_rate", 2),
        ("ff_lead", 0), ("ff_lead", 1), ("ff_lead", 2)]
    v = g.option_values(np.ones((1, len(g.genes))))
    assert v.band[0, 1] == 0.0 and v.adapt[0, 1] == 0.0 and v.lead[0, 1] == 1.0


def test_fragment_with_options_works_as_an_override(tmp_path: Path) -> None:
    """The written file, alone after the crane file, gives the controller every tuned value."""
    opts = {"deadband_band": [0.12, 0.061, 0.04], "deadband_adapt_rate": [0.7, 3.5, 9.25],
            "ff_lead": [0.5, 0.04, 0.06], "deadband_adapt_max": [0.06, 0.06, 0.06]}
    path = write_gains_fragment(tmp_path / "gains.yaml", [6.5, 17.25, 24.0], ["a header"], options=opts)
    text = path.read_text()
    assert text.startswith("# a header\n/**/kbcrane_control_node:\n  ros__parameters:\n")
    cfg = ControllerConfig.from_params(load_with_overrides(NODE_NAME, None, (str(path),)))
    assert cfg.validate() is None
    assert list(cfg.k_p) == [6.5, 17.25, 24.0]
    for key, values in opts.items():
        assert list(getattr(cfg, key)) == values
    assert cfg.beyond_paper


def test_papers_fragment_has_k_p_only() -> None:
    """The paper's tuning writes k_p alone, as before the option genes."""
    text = gains_fragment([4.68, 4.72, 19.71])
    assert "k_p: [4.68, 4.72, 19.71]" in text
    assert not any(key in text for key in ("deadband_band", "deadband_adapt", "ff_lead"))


@pytest.mark.slow
def test_small_ga_tunes_the_option_genes(preset_problem, tmp_path: Path) -> None:
    """6 individuals x 3 generations from the preset: the file carries tuned option values within
    the bounds, and eq 30 of the file's controller, re-simulated through run_closed_loop (the
    step-by-step ROS-free loop, not the tuner's kernel), is not worse than the preset's there."""
    problem = preset_problem
    genome = default_genome(problem)
    cfg = GaConfig(lower=genome.lower, upper=genome.upper, population=6)
    result = tune(problem, cfg, 3, seed=1, threads=1, genome=genome)
    summary = write_run(tmp_path, problem, result, threads=1)
    # Generation 0's first individual is the preset, so the log starts at most at its eq 30.
    assert summary["baseline"] == "start"
    assert result.log[0].best <= summary["objective_table4"]

    tuned = ControllerConfig.from_params(load_with_overrides(NODE_NAME, None, (summary["gains_file"],)))
    preset = problem.controller
    assert tuned.validate() is None
    best = result.best
    for j, gene in enumerate(genome.genes):
        value = getattr(tuned, gene.param)[gene.actuator]
        assert value == pytest.approx(best[j], rel=1e-5, abs=1e-9)
        assert gene.lower - 1e-9 <= value <= gene.upper + 1e-9
    assert tuned.deadband_adapt_max == preset.deadband_adapt_max and tuned.error_filter == preset.error_filter
    assert (tuned.rebound_in, tuned.rest_window) == (preset.rebound_in, preset.rest_window) and any(tuned.rest_window)
    assert (tuned.motion_hold, tuned.valve_rate_limit) == (preset.motion_hold, preset.valve_rate_limit) and any(tuned.motion_hold)
    assert summary["tuned_options"]["ff_lead"] == pytest.approx(list(tuned.ff_lead), rel=1e-5)

    report = (tmp_path / "report.md").read_text()
    assert "## Option genes (beyond the paper)" in report and "ff_lead (slew)" in report
    assert len(json.loads((tmp_path / "result.json").read_text())["option_genes"]) == 9

    f_tuned = run_closed_loop(controller=tuned, waypoints=SHORT, settle=1.0).objective[0]
    f_preset = run_closed_loop(controller=preset, waypoints=SHORT, settle=1.0).objective[0]
    print(f"eq 30 on the short move: tuned file {f_tuned:.6g}, preset {f_preset:.6g}, GA best {result.ga.best_objective:.6g}")
    assert f_tuned <= f_preset * (1 + 1e-6)
    # The tuner's kernel with per-copy options scores the file's values (rounded to 6 digits) as
    # run_closed_loop does, and the preset as run_closed_loop and the tuner's report do.
    x = np.array([getattr(tuned, g.param)[g.actuator] for g in genome.genes])
    f_kernel = evaluate_population(problem, genome.k_p(x), threads=1, options=genome.option_values(x)).objective[0]
    assert f_kernel == pytest.approx(f_tuned, rel=1e-9)
    assert summary["objective_table4"] == pytest.approx(f_preset, rel=1e-9)


def test_cli_flag_for_the_option_genes() -> None:
    """--tune-options / --no-tune-options; unset: on when the files turn an option on."""
    from kbcrane_control.tuning.cli import build_parser

    parser = build_parser()
    assert parser.parse_args([]).tune_options is None
    assert parser.parse_args(["--tune-options"]).tune_options is True
    assert parser.parse_args(["--no-tune-options"]).tune_options is False

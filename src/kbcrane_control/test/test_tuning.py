"""The tuner on the sim: batch closed loop, eq 30 choices, the GA's result, the gains file, the CLI.

The whole file runs in well under a minute: the population runs use the compiled batch loop;
the one GA run on the full demo path is small (population 20 x 8 generations, ~10 s); the full
50 x 30 run is bench/bench_tune.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kbcrane_base.params_file import load_node_params
from kbcrane_control.controller import NODE_NAME, ControllerConfig
from kbcrane_control.tuning.closed_loop import run_closed_loop
from kbcrane_control.tuning.ga import GaConfig
from kbcrane_control.tuning.objective import objective_terms
from kbcrane_control.tuning.report import GAINS_FILE, write_gains_fragment
from kbcrane_control.tuning.tuner import (
    INFEASIBLE,
    check_max_error,
    compare_gains,
    constrained_objective,
    default_bounds,
    error_violation,
    evaluate_population,
    make_problem,
    table4_gains,
    tune,
    write_run,
)

TABLE4 = [4.68, 4.72, 19.71]
#: A short move (one triangle-profile segment of every actuator), ~5 s with the settle time.
SHORT = [[0.15, 1.53, 1.37]]


@pytest.fixture(scope="module")
def short_problem():
    return make_problem(waypoints=SHORT, settle=1.0)


@pytest.fixture(scope="module")
def demo_problem():
    return make_problem()


def test_batch_loop_equals_the_numpy_closed_loop(short_problem) -> None:
    """The compiled batch loop gives run_closed_loop's figures (copy 0's noise stream in both)."""
    gains = np.array([TABLE4, [2.0, 30.0, 8.0]])
    res = evaluate_population(short_problem, gains)
    for c in range(2):
        ref = run_closed_loop(gains[c], k=1, waypoints=SHORT, settle=1.0)
        assert ref.steps == short_problem.steps
        np.testing.assert_allclose(res.objective[c], ref.objective[0], rtol=1e-9)
        np.testing.assert_allclose(res.terms.rms_du[c], ref.rms_du_raw_dt[0], rtol=1e-9)
        np.testing.assert_allclose(res.max_abs_e[c], ref.max_abs_e[0], rtol=1e-9)
        np.testing.assert_allclose(res.max_abs_u_raw[c], ref.max_abs_u_raw[0], rtol=1e-9)


def test_objective_uses_u_raw_not_compensated(short_problem) -> None:
    """Eq 30's du/dt is of u_raw (eq 29, before eq 34): recomputed from the recorded u_raw at
    every step it matches; the compensated u's figure is far larger (deadband crossings)."""
    res = evaluate_population(short_problem, [TABLE4], stride=1)
    assert res.u_raw is not None and res.x is not None
    assert res.u_raw.shape[0] == short_problem.steps
    from_trace = objective_terms(short_problem.x_ref[:, None, :] - res.x, res.u_raw, short_problem.dt)
    np.testing.assert_allclose(res.terms.rms_du, from_trace.rms_du, rtol=1e-9)
    ref = run_closed_loop(TABLE4, k=1, waypoints=SHORT, settle=1.0)
    np.testing.assert_allclose(res.terms.rms_du[0], ref.rms_du_raw_dt[0], rtol=1e-9)
    assert np.all(ref.rms_du_dt[0] > 3.0 * res.terms.rms_du[0])  # what eq 34's u would give


def test_common_random_numbers_and_threads(short_problem) -> None:
    """An individual's objective depends on its gains only: not on its place in the batch,
    not on how the batch is split over threads."""
    g = np.array([TABLE4, [1.0, 10.0, 50.0], [6.0, 2.0, 3.0], TABLE4, [8.0, 60.0, 90.0]])
    one = evaluate_population(short_problem, g, threads=1).objective
    two = evaluate_population(short_problem, g, threads=2).objective
    np.testing.assert_array_equal(one, two)
    assert one[0] == one[3]
    assert evaluate_population(short_problem, g[::-1], threads=1).objective[1] == one[3]


def test_default_bounds_from_the_crane_file(short_problem) -> None:
    lower, upper = default_bounds(short_problem)
    # u~ / goal_tolerance (0.01 rad, 3 mm, 3 mm) and omega_n / max(v_max_out, v_max_in) (Tables 1, 2)
    np.testing.assert_allclose(lower, [1.0, 0.01 / 0.003, 0.01 / 0.003], rtol=1e-5)
    np.testing.assert_allclose(upper, [1.0 / 0.1, 4.0 / 0.046, 5.0 / 0.047], rtol=1e-4)
    assert np.all(np.asarray(lower) < table4_gains()) and np.all(table4_gains() < np.asarray(upper))


def test_lower_bound_falls_back_to_the_papers_error_limits(short_problem, tmp_path: Path) -> None:
    """With the goal-tolerance check off (0), u~ / (0.04 rad, 0.01 m) bounds the gains."""
    import dataclasses

    import yaml

    from kbcrane_base.share import default_crane_file

    doc = yaml.safe_load(Path(short_problem.params_file or default_crane_file()).read_text())
    doc["/**/kbcrane_path_node"]["ros__parameters"]["goal_tolerance"] = [0.0, 0.0, 0.0]
    f = tmp_path / "crane.yaml"
    f.write_text(yaml.safe_dump(doc))
    lower, _ = default_bounds(dataclasses.replace(short_problem, params_file=str(f)))
    np.testing.assert_allclose(lower, [0.25, 1.0, 1.0])


def test_same_seed_same_gains_on_the_closed_loop(short_problem) -> None:
    cfg = GaConfig(*default_bounds(short_problem), population=6).checked()
    a = tune(short_problem, cfg, 3, seed=5)
    b = tune(short_problem, cfg, 3, seed=5)
    c = tune(short_problem, cfg, 3, seed=6)
    np.testing.assert_array_equal(a.best, b.best)
    assert a.ga.history_best == b.ga.history_best
    assert not np.array_equal(a.best, c.best)
    assert np.all(np.diff(a.ga.history_best) <= 0.0)


@pytest.mark.slow  # a small GA run on the full demo path: about 8.4 s
def test_tuned_gains_beat_table4_on_the_demo_path(demo_problem, tmp_path: Path) -> None:
    """A small GA run on the full demo path: its gains give a lower eq 30 objective than
    Table 4's, measured in the sim on identical noise; the report says by how much."""
    # 20 x 8 beat Table 4 for each of seeds 0-3 when measured (by 30 % for seed 0, 5 % at
    # worst); 10 x 6 did not for every seed: too few runs to rely on.
    cfg = GaConfig(*default_bounds(demo_problem), population=20).checked()
    lines = []
    res = tune(demo_problem, cfg, 8, seed=0, on_generation=lambda line, total: lines.append(line))
    assert [ln.generation for ln in lines] == list(range(8))
    summary = write_run(tmp_path, demo_problem, res)
    assert summary["objective_tuned"] < summary["objective_table4"]
    # The re-run for the report is the GA's own evaluation (deterministic, any batch place).
    assert summary["objective_tuned"] == pytest.approx(res.ga.best_objective, rel=1e-12)
    check = compare_gains(demo_problem, [TABLE4], stride=0).objective[0]
    assert summary["objective_table4"] == pytest.approx(check, rel=1e-12)
    report = (tmp_path / "report.md").read_text()
    pct = 100.0 * (1.0 - summary["objective_tuned"] / summary["objective_table4"])
    assert f"**{pct:.1f} % lower**" in report
    for png in ("convergence.png", "fig13_position_reference.png", "fig14_valve_input.png",
                "fig15_position_error.png"):
        assert (tmp_path / png).stat().st_size > 1000
    data = json.loads((tmp_path / "result.json").read_text())
    assert data["tuned"]["k_p"] == pytest.approx(res.best.tolist())
    assert data["demo_check"] is None  # the GA ran on the demo path itself


def test_gains_fragment_is_loaded_by_the_node_reader(tmp_path: Path) -> None:
    path = write_gains_fragment(tmp_path / GAINS_FILE, [3.25, 12.5, 7.125], ["a header line"])
    text = path.read_text()
    assert "/**/kbcrane_control_node:" in text and "\nkbcrane_control_node:" not in text
    params = load_node_params(NODE_NAME, path)
    assert params == {"k_p": [3.25, 12.5, 7.125]}
    # Loaded after the crane file (--params-file crane --params-file fragment), k_p wins.
    merged = {**load_node_params(NODE_NAME), **params}
    assert ControllerConfig.from_params(merged).k_p == (3.25, 12.5, 7.125)


def _run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``kbcrane tune ARGS`` as the command line runs it: TUNE's arguments, then TUNE.run."""
    import argparse
    import threading

    from kbcrane_control.tuning.cli import TUNE

    parser = argparse.ArgumentParser(prog="kbcrane tune")
    TUNE.add_arguments(parser)
    code = TUNE.run(parser.parse_args(args), threading.Event())
    out, err = capsys.readouterr()
    return code, out, err


def test_tune_is_an_offline_kbcrane_command() -> None:
    """Registered in the kbcrane.command entry-point group (setup.py), offline."""
    from importlib.metadata import entry_points

    from kbcrane_base.command import ENTRY_POINT_GROUP, Command
    from kbcrane_control.tuning.cli import TUNE

    assert isinstance(TUNE, Command) and not TUNE.uses_graph
    (ep,) = [ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == "tune"]
    assert ep.value == "kbcrane_control.tuning.cli:TUNE" and ep.load() is TUNE


def test_cli_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    wp = tmp_path / "short.csv"
    wp.write_text("slew,main,knuckle\n" + ",".join(str(v) for v in SHORT[0]) + "\n")
    out_dir = tmp_path / "run"
    code, out, err = _run_cli(
        ["--population", "4", "--generations", "2", "--seed", "1", "--waypoints", str(wp), "--settle", "0.5",
         "--bounds", "1,8", "2:40", "1,60", "--mutation-factor", "0.2", "--out", str(out_dir)], capsys)
    assert code == 0, err
    assert "generation 1/2: best" in err and "generation 2/2: best" in err and "[" in err
    last = out.strip().splitlines()[-1]
    assert last.startswith("tuned k_p=[") and "lower_by=" in last
    gains = load_node_params(NODE_NAME, out_dir / GAINS_FILE)["k_p"]
    assert len(gains) == 3 and 1.0 <= gains[0] <= 8.0 and 2.0 <= gains[1] <= 40.0
    data = json.loads((out_dir / "result.json").read_text())
    assert data["lower"] == [1.0, 2.0, 1.0] and data["upper"] == [8.0, 40.0, 60.0]
    assert data["demo_check"]["tuned"] > 0 and data["demo_check"]["table4"] > 0  # full demo path too
    assert "On the full demo path" in (out_dir / "report.md").read_text()


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["--bounds", "1,8", "2,40"], "needs 3 LO,HI pairs"),
        (["--population", "1"], "--population"),
        (["--generations", "0"], "--generations"),
        (["--mutation-factor", "2"], "k_m"),
        (["--segments", "0"], "--segments"),
        (["--waypoints", "/nonexistent/w.yaml"], "cannot read"),
        (["--params", "/nonexistent/p.yaml"], "cannot read"),
        (["--max-error", "0.04", "0.01"], "--max-error: max_error has 2 values, expected 3"),
        (["--max-error", "0.04", "0", "0.01"], "--max-error: max_error must be finite and > 0"),
    ],
)
def test_cli_usage_errors(args: list[str], word: str, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _out, err = _run_cli([*args, "--out", str(tmp_path / "r"), "--quiet"], capsys)
    assert code == 2
    assert word in err
    assert not (tmp_path / "r").exists()


def test_cli_bad_bounds_text_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        _run_cli(["--bounds", "8,1", "1,2", "1,2"], capsys)
    assert exc.value.code == 2


def test_standalone_module_help() -> None:
    r = subprocess.run([sys.executable, "-m", "kbcrane_control.tuning.cli", "--help"],
                       capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 0
    for opt in ("--population", "--generations", "--seed", "--bounds", "--mutation-factor", "--out",
                "--params", "--waypoints", "--segments"):
        assert opt in r.stdout


def test_kbcrane_cli_dispatches_tune(capsys: pytest.CaptureFixture[str]) -> None:
    cli = pytest.importorskip("kbcrane_cli.main")
    with pytest.raises(SystemExit) as exc:
        cli.main(["tune", "--help"])
    assert exc.value.code == 0
    assert "--mutation-factor" in capsys.readouterr().out


# -- --max-error: eq 30 over the gain sets within a tracking limit (beyond the paper) ----------------
def test_violation_and_the_constrained_ranking() -> None:
    max_e = np.array([[0.01, 0.005, 0.002], [0.05, 0.005, 0.002], [0.05, 0.02, 0.002]])
    limit = [0.04, 0.01, 0.01]
    v = error_violation(max_e, limit)
    np.testing.assert_allclose(v, [0.0, 0.25, 0.25 + 1.0])
    f = constrained_objective([9.0, 0.1, 0.05], v)
    # The set within the limits ranks first whatever its eq 30; then by violation, not by eq 30.
    np.testing.assert_allclose(f, [9.0, INFEASIBLE + 0.25, INFEASIBLE + 1.25])
    assert list(np.argsort(f)) == [0, 1, 2]
    # eq 30 cannot reach INFEASIBLE: u_raw in [-1, 1] bounds RMS(du/dt) by 2 / dt per actuator.
    assert 3 * 2.0 / 1e-3 + 3 * 10.0 < INFEASIBLE
    assert check_max_error([0.04, 0.01, 0.01], 3) == (0.04, 0.01, 0.01)


def test_max_error_keeps_the_ga_within_the_limit(short_problem) -> None:
    """On the short move the lowest gains leave the knuckle 3.1 mm behind, Table 4 2.4 mm, high
    gains 1.6 mm (measured): a 2 mm knuckle limit cuts the search space in two."""
    limit = (1.0, 1.0, 0.002)
    lower, upper = default_bounds(short_problem)
    cfg = GaConfig(lower, upper, population=8).checked()
    # Generation 0 holds the lowest gains, eq 30's optimum here, and Table 4's neighbourhood.
    initial = np.random.default_rng(5).uniform(lower, upper, (8, 3))
    initial[0] = lower
    free = tune(short_problem, cfg, 3, seed=3, initial=initial)
    np.testing.assert_allclose(free.best, lower)  # eq 30 alone keeps the lowest gains
    res = tune(short_problem, cfg, 3, seed=3, initial=initial, max_error=limit)
    assert res.max_error == limit and not np.allclose(res.best, lower)
    best = evaluate_population(short_problem, [res.best])
    assert best.max_abs_e[0, 2] <= 0.002
    assert res.ga.best_objective == pytest.approx(best.objective[0], rel=1e-12)  # plain eq 30 when within
    final = evaluate_population(short_problem, res.ga.population)
    within = error_violation(final.max_abs_e, limit) == 0.0
    assert res.log[-1].feasible == int(within.sum()) and all(line.feasible is not None for line in res.log)
    np.testing.assert_allclose(res.ga.objective, constrained_objective(
        final.objective, error_violation(final.max_abs_e, limit)), rtol=1e-12)
    # The lowest gains, the eq-30-only optimum here, break the limit: a real constraint.
    lowest = evaluate_population(short_problem, [default_bounds(short_problem)[0]])
    assert lowest.max_abs_e[0, 2] > 0.002 and lowest.objective[0] < best.objective[0]


def test_no_gain_set_within_the_limit_is_reported(short_problem, tmp_path: Path) -> None:
    cfg = GaConfig(*default_bounds(short_problem), population=4).checked()
    res = tune(short_problem, cfg, 2, seed=1, max_error=(1e-6, 1e-6, 1e-6))
    assert all(line.feasible == 0 and line.best >= INFEASIBLE for line in res.log)
    summary = write_run(tmp_path, short_problem, res)
    assert summary["within_max_error"] is False and summary["max_error"] == [1e-6, 1e-6, 1e-6]
    report = (tmp_path / "report.md").read_text()
    assert "No gain set within --max-error was found" in report and "none within --max-error yet" in report
    assert "within --max-error" in report.split("## Findings")[0]
    data = json.loads((tmp_path / "result.json").read_text())
    assert all(b != b for b in data["history_best"])  # NaN: no eq 30 best in any generation


def test_cli_max_error_defaults_to_the_papers_limits(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_dir = tmp_path / "run"
    code, out, err = _run_cli(
        ["--population", "4", "--generations", "2", "--segments", "1", "--settle", "0.5", "--max-error",
         "--out", str(out_dir)], capsys)
    assert code == 0, err
    assert "max |e| within [0.04, 0.01, 0.01]" in err and "within --max-error " in err
    last = out.strip().splitlines()[-1]
    assert "within_max_error=true" in last or "within_max_error=false" in last
    assert "max error (constraint, beyond the paper) | 0.04 rad, 0.01 m, 0.01 m" in (out_dir / "report.md").read_text()

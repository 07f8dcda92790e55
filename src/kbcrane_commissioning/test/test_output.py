"""The identified crane file: the source crane file with the measured values in place, a
``--params FILE`` for ``kbcrane plan`` and ``kbcrane tune`` as it is (issue #15). ROS-free and
fast: a made-up identification result, no experiment run."""

from __future__ import annotations

import argparse
import json
import threading
from pathlib import Path

import pytest
import yaml

from kbcrane_base.share import default_crane_file
from kbcrane_commissioning.estimators import LineFit
from kbcrane_commissioning.experiment import AxisResult, IdentifyConfig, IdentifyResult
from kbcrane_commissioning.output import substitute, write_parameters

#: made-up measurements of slew and main (the knuckle not identified: --axes slew,main)
MEASURED = {"slew": (0.21, -0.24, 0.12, 0.11), "main": (0.26, -0.2, 0.05, 0.06)}


@pytest.fixture()
def identified(tmp_path: Path) -> tuple[Path, IdentifyConfig]:
    cfg = IdentifyConfig.from_file(axes=list(MEASURED))
    res = IdentifyResult(cfg)
    for name, (db_out, db_in, v_out, v_in) in MEASURED.items():
        i = cfg.names.index(name)
        ax = AxisResult(i, name, cfg.units[i])
        ax.out.fit, ax.out.top_speed = LineFit(db_out, 0.1, 0.0, 5), v_out
        ax.inward.fit, ax.inward.top_speed = LineFit(db_in, 0.1, 0.0, 5), v_in
        res.axes[name] = ax
    out = tmp_path / "identified.yaml"
    kept = write_parameters(res, out, default_crane_file())
    assert "v_max_out[knuckle]" in kept and "omega_n[main]" in kept
    return out, cfg


def test_it_is_the_crane_file_with_the_measured_values(identified: tuple[Path, IdentifyConfig]) -> None:
    out, cfg = identified
    text = out.read_text()
    source = default_crane_file().read_text()
    # The source's text, comments included (the ASSUMPTION marks), and a header.
    assert text.count("ASSUMPTION") == source.count("ASSUMPTION")
    assert text.startswith("# Identified by kbcrane identify") and str(default_crane_file()) in text
    want = {"v_max_out": [0.12, 0.05, cfg.v_max_out[2]], "v_max_in": [0.11, 0.06, cfg.v_max_in[2]],
            "deadband_out": [0.21, 0.26, cfg.deadband_out[2]], "deadband_in": [-0.24, -0.2, cfg.deadband_in[2]]}
    want["valve_deadband_out"], want["valve_deadband_in"] = want["deadband_out"], want["deadband_in"]
    new_doc, old_doc = yaml.safe_load(text), yaml.safe_load(source)
    assert new_doc.keys() == old_doc.keys()
    changed = set()
    for section, body in new_doc.items():
        new, old = body["ros__parameters"], old_doc[section]["ros__parameters"]
        assert new.keys() == old.keys(), section
        for key in new:
            if key in want:
                assert new[key] == pytest.approx(want[key]), (section, key)
                changed.add(key)
            else:
                assert new[key] == old[key], (section, key)
    assert changed == set(want)
    # omega_n: nothing measured (no ring-downs in this made-up result), so its line is untouched.
    assert [ln for ln in text.splitlines() if ln.strip().startswith("omega_n:")] == \
        [ln for ln in source.splitlines() if ln.strip().startswith("omega_n:")]
    assert "# identified (was [0.1, 0.032, 0.036])" in text


def test_a_key_off_its_line_is_not_substituted() -> None:
    doc = {"/**": {"ros__parameters": {"v_max_out": [1.0, 2.0]}}}
    assert substitute("/**:\n  ros__parameters:\n    v_max_out: [0.1, 0.2]\n", doc) is not None
    assert substitute("/**:\n  ros__parameters:\n    v_max_out:\n      - 0.1\n      - 0.2\n", doc) is None
    assert substitute("/**/x:\n  ros__parameters:\n    v_max_out: [0.1, 0.2]\n", doc) is None


def test_kbcrane_plan_takes_it_as_params(identified: tuple[Path, IdentifyConfig], capsys) -> None:  # noqa: ANN001
    from kbcrane_path.plan_command import PLAN

    def plan(params: Path | None) -> dict:
        p = argparse.ArgumentParser()
        PLAN.add_arguments(p)
        args = p.parse_args(["0.0,1.60,1.40", "--from", "0.0,1.40,1.40", "--json"]
                            + ([] if params is None else ["--params", str(params)]))
        assert PLAN.run(args, threading.Event()) == 0
        return json.loads(capsys.readouterr().out)

    out, _ = identified
    before, after = plan(None), plan(out)
    # A main-only move: identified main 0.05 m/s out against the file's 0.032 (eq 25's v_max).
    seg_b, seg_a = before["segments"][0], after["segments"][0]
    assert seg_b["limited_by"] == seg_a["limited_by"] == "main"
    assert seg_a["peak_velocity"][1] > seg_b["peak_velocity"][1]


def test_kbcrane_tune_loads_its_settings_from_it(identified: tuple[Path, IdentifyConfig]) -> None:
    from kbcrane_control.tuning.tuner import make_problem

    out, cfg = identified
    problem = make_problem(out, segments=1)
    assert problem.controller.deadband_out[:2] == pytest.approx((0.21, 0.26))
    assert problem.controller.deadband_in[:2] == pytest.approx((-0.24, -0.2))
    assert problem.controller.v_ff_out[1] == pytest.approx(1 / 0.05)  # eq 29: 1 / v_max_out
    assert problem.sim_params.valve_deadband_out[:2] == pytest.approx((0.21, 0.26))
    assert problem.controller.deadband_out[2] == cfg.deadband_out[2]  # the knuckle: the source's
    assert yaml.safe_load(out.read_text())["/**"]["ros__parameters"]["actuator_names"] == list(cfg.names)


def test_identify_refuses_to_write_over_its_crane_file(tmp_path: Path) -> None:
    """--out is the --params file: refused before anything moves (no ROS needed to say so)."""
    from kbcrane_base.command import UsageError
    from kbcrane_commissioning.identify_command import cmd_identify

    crane = tmp_path / "crane.yaml"
    crane.write_text(default_crane_file().read_text())
    args = argparse.Namespace(axes=None, params=str(crane), speed_cap=1.0, dry_run=False, out=str(crane))
    with pytest.raises(UsageError, match="is the crane file identify reads"):
        cmd_identify(args, threading.Event())
    assert crane.read_text() == default_crane_file().read_text()

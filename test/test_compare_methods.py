"""bench/compare_methods.py (issue 17): its smoke mode runs every method on the mismatched
crane, and its batch-API loop (the paper's method) gives the ROS-free closed loop's figures."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("kbcrane_sim.plant")

REPO = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location("compare_methods", REPO / "bench" / "compare_methods.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["compare_methods"] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_smoke_run_writes_every_method(tmp_path: Path) -> None:
    cm = _module()
    out = tmp_path / "c.json"
    assert cm.main(["--smoke", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    sec = res["mismatched_random"]
    assert list(sec) == ["paper", "smooth band", "adaptation", "accel FF", "error filter", "at rest", "motion hold",
                         "preset"]
    for a in sec.values():
        assert len(a["max_abs_e"]) == 3 and a["runs"] == 1
        assert all(np.isfinite(a["rms_dudt"])) and all(v >= 0 for v in a["entries_per_segment_max"])
    # The planner is the paper's for every method: the same plan time.
    assert len({a["plan_time_s"] for a in sec.values()}) == 1
    assert set(res["checks"]) >= {"preset_all_done", "preset_entries_per_segment_at_most_2"}


@pytest.mark.slow
def test_batch_loop_equals_the_closed_loop_for_the_papers_method() -> None:
    """compare_methods' compiled loop on the sim's batch API against run_closed_loop (the sim's
    step API) on the same mismatched crane and path: the same max |e| and RMS du/dt."""
    from kbcrane_base.params_file import load_node_params
    from kbcrane_control.tuning.closed_loop import run_closed_loop
    from kbcrane_path.planner import PlannerConfig
    from kbcrane_sim.plant import SimParams

    cm = _module()
    paper = cm.controllers()["paper"]
    pp = load_node_params("kbcrane_path_node")
    planner = PlannerConfig.from_params(pp)
    sp = cm.crane(SimParams.from_params(load_node_params("kbcrane_sim_node")), 300.0, 1.3,
                  np.full(3, 0.03), np.full(3, -0.03))
    start, wps = cm.random_paths(np.random.default_rng(3), planner, 1, (2, 2))[0]
    r = cm.run(paper, sp, planner, pp, start, wps, seed=0)
    ref = run_closed_loop(controller=paper, sim_params=sp, start=start, waypoints=wps, planner=planner,
                          seed=0, settle=float(pp.get("goal_time", 3.0)))
    np.testing.assert_allclose(r.max_e, ref.max_abs_e[0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r.rms_dudt, ref.rms_du_dt[0], rtol=1e-3)

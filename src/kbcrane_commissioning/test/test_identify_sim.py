"""``kbcrane identify``'s experiments on the ROS-free sim core, against hidden-parameter cranes.

The sim plays a crane whose deadbands, top speeds, oil stiffness, payload and friction differ
from the crane file the experiments read (kbcrane_commissioning.testing.hidden_crane, seeded).
Tolerances are the issue's: top speeds within 5 %, deadbands within 0.02, natural frequencies
within the range the sim's own modal analysis (kbcrane_sim.mechanics.natural_frequencies) gives
over the workspace. Every draw is ``slow`` (the whole suite runs them, the developer tier not).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kbcrane_commissioning.experiment import Identifier, IdentifyConfig, IdentifyResult
from kbcrane_commissioning.plant_io import SimPlantIO
from kbcrane_commissioning.testing import hidden_sim_params
from kbcrane_sim.mechanics import natural_frequencies


def _config(**kw: object) -> IdentifyConfig:
    return IdentifyConfig.from_file(**kw)  # type: ignore[arg-type]


def modal_range(sp: object) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest natural frequency per actuator over the position box (9 x 9 poses)."""
    lim = sp.limits  # type: ignore[attr-defined]
    ws = np.array([
        natural_frequencies(sp, [0.0, a, b])
        for a in np.linspace(lim.position_min[1], lim.position_max[1], 9)
        for b in np.linspace(lim.position_min[2], lim.position_max[2], 9)
    ])
    return ws.min(axis=0), ws.max(axis=0)


_cache: dict[int, tuple[object, IdentifyResult]] = {}


def identified(seed: int) -> tuple[object, IdentifyResult]:
    if seed not in _cache:
        sp = hidden_sim_params(seed)
        _cache[seed] = (sp, Identifier(SimPlantIO(sp, seed=seed), _config()).run())
    return _cache[seed]


#: Each draw is a whole three-axis identification on the core (about 30 s): slow, all of them.
SEEDS = [pytest.param(seed, marks=pytest.mark.slow) for seed in (1, 2, 3)]


@pytest.mark.parametrize("seed", SEEDS)
def test_hidden_crane_is_identified(seed: int) -> None:
    sp, res = identified(seed)
    lo, hi = modal_range(sp)
    for ax in res.axes.values():
        i = ax.index
        assert ax.out.top_speed == pytest.approx(sp.limits.v_max_out[i], rel=0.05), ax.name
        assert ax.inward.top_speed == pytest.approx(sp.limits.v_max_in[i], rel=0.05), ax.name
        assert ax.out.top_speed_measured and ax.inward.top_speed_measured
        assert abs(ax.out.edge - sp.valve_deadband_out[i]) < 0.02, ax.name
        assert abs(ax.inward.edge - sp.valve_deadband_in[i]) < 0.02, ax.name
        assert len({round(r.pose, 2) for r in ax.rings}) >= 2
        # Every actuator's own natural frequency, the knuckle's too (its ring-downs with the main
        # retracted, where the arm's low mode is the knuckle's), within the modal range.
        assert math.isfinite(ax.omega_n), [r.fit.reason for r in ax.rings]
        assert lo[i] <= ax.omega_n <= hi[i], (ax.name, ax.omega_n, lo[i], hi[i])
        # The reported (lowest) ring is the mode the sim's modal analysis gives this actuator at
        # the pose it rang at, not the coupled one (the knuckle's coupled main mode is 2-4 x off):
        # within 10 %.
        fitted = [r for r in ax.rings if r.fit.ok]
        assert len(fitted) >= 2, [r.fit.reason for r in ax.rings]
        low = min(fitted, key=lambda r: r.fit.omega_n)
        own = natural_frequencies(sp, low.position)[i]
        assert low.fit.omega_n == pytest.approx(own, rel=0.10), (ax.name, low.position, low.fit.omega_n, own)
    assert res.plant_time < 600.0, "three axes in under 10 minutes of plant time"


def test_a_speed_cap_extrapolates_the_top_speed() -> None:
    sp = hidden_sim_params(4)
    res = Identifier(SimPlantIO(sp, seed=4), _config(axes=["main"], speed_cap=0.8)).run()
    ax = res.axes["main"]
    assert not ax.out.top_speed_measured
    assert max(abs(u) for u in ax.out.u + ax.inward.u) <= 0.8
    assert ax.out.top_speed == pytest.approx(sp.limits.v_max_out[1], rel=0.05)
    assert abs(ax.out.edge - sp.valve_deadband_out[1]) < 0.02


@pytest.mark.slow
def test_a_lowered_mains_spring_back_is_measured_and_falls_with_the_payload() -> None:
    """The spring-back after a creep in (rebound_in of beyond_paper.yaml): the main, lowered
    through its counterbalance valve, comes back up 0.5-3 mm, less with a heavier payload (the
    pilot pressure that lowering needs, (p_crack - F / A_a) / (rho + A_b / A_a), falls as the
    load's pressure rises); raised, it moves on instead (a negative spring-back). The report
    has a row for each."""
    from kbcrane_commissioning.output import comparison_rows

    back = {}
    for mass in (0.0, 500.0):
        sp = hidden_sim_params(1).replace(payload_mass=mass)
        res = Identifier(SimPlantIO(sp, seed=1), _config(axes=["main"])).run()
        main = res.axes["main"]
        back[mass] = main.inward.spring_back
        assert main.out.spring_back < 0.0, main.out.spring_back
    print("main spring-back in [m], 0 / 500 kg:", back)
    assert 0.0005 < back[500.0] < back[0.0] < 0.003
    labels = [row[0] for row in comparison_rows(res)]
    assert "main spring-back in [m] (rebound_in)" in labels and "main spring-back out [m] (rebound_out)" in labels

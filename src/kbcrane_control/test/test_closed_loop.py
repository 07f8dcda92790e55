"""closed_loop on a small stand-in plant (valve deadband + spool lag + integrator): the loop
mechanics, batches with per-copy gains, agreement with Controller.step, the figures.

The acceptance run on the real sim core (paper's max |e| figures) is in test/test_closed_loop_sim.py.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from kbcrane_control.control_law import TABLE4_K_P
from kbcrane_control.controller import (
    Controller,
    SetpointSample,
    StateSample,
    Status,
    default_config,
)
from kbcrane_control.deadband import TABLE5_U_MINUS, TABLE5_U_PLUS
from kbcrane_control.sway_feedback import SwaySample
from kbcrane_control.tuning.closed_loop import SWAY_EVERY, run_closed_loop

V_OUT = np.array([0.1, 0.032, 0.036])
V_IN = np.array([0.1, 0.046, 0.047])


class StandInPlant:
    """Pressure-compensated valve (flow = opening beyond the Table 5 deadband), 20 ms spool
    lag, velocity integrated to position. K copies; measure() returns the true position."""

    def __init__(self, k: int, tau: float = 0.02, dt: float = 0.001, deadband: bool = True, speed: float = 1.0) -> None:
        self.k, self.tau, self.dt, self.speed = k, tau, dt, speed
        self.up = np.array(TABLE5_U_PLUS) if deadband else np.zeros(3)
        self.um = np.array(TABLE5_U_MINUS) if deadband else np.zeros(3)
        self.inputs: list[np.ndarray] = []
        self.reset()

    def reset(self, x0: np.ndarray | None = None) -> None:
        x0 = np.array([0.0, 1.5, 1.4]) if x0 is None else np.asarray(x0)
        self.position = np.broadcast_to(x0, (self.k, 3)).copy()
        self.spool = np.zeros((self.k, 3))
        self.time = 0.0

    def step(self, u: np.ndarray) -> None:
        assert u.shape == (self.k, 3)
        self.spool += (np.clip(u, -1, 1) - self.spool) * (self.dt / self.tau)
        s = self.spool
        opening = np.where(s > self.up, (s - self.up) / (1 - self.up), np.where(s < self.um, (s - self.um) / (1 + self.um), 0.0))
        self.position = self.position + np.where(opening > 0, opening * V_OUT, opening * V_IN) * self.dt * self.speed
        self.time += self.dt

    def measure(self) -> SimpleNamespace:
        return SimpleNamespace(position=self.position.copy(), velocity=None, effort=None)


SHORT_WPS = np.array([[0.1, 1.55, 1.35], [0.05, 1.45, 1.45]])
#: With the sway feedback on (issue 18).
SWAY_CFG = default_config().replace(sway_feedback_gain=0.33)


def test_tracks_on_stand_in_plant() -> None:
    res = run_closed_loop(waypoints=SHORT_WPS, plant=StandInPlant(1), settle=1.0, record_every=10)
    assert res.k == 1
    assert res.max_abs_e[0, 0] < 0.04 and np.all(res.max_abs_e[0, 1:] < 0.01)
    assert np.all(res.final_abs_e < 2e-3)
    assert np.all(res.max_abs_u_raw <= 1.0)
    assert res.trace is not None and res.trace.t.shape[0] == res.trace.u_raw.shape[0]
    assert res.trace.u_raw.shape[1:] == (1, 3)
    s = res.summary()
    assert set(s["max_abs_e"]) == {"slew", "main", "knuckle"}
    assert s["objective_eq30"] == pytest.approx(float(res.objective[0]))


def test_batch_per_copy_gains_match_single_runs() -> None:
    gains = np.array([TABLE4_K_P, [2.0, 2.0, 8.0], [8.0, 10.0, 30.0]])
    batch = run_closed_loop(gains, waypoints=SHORT_WPS[:1], plant=StandInPlant(3), settle=0.5)
    assert batch.k == 3 and batch.objective.shape == (3,)
    for i in range(3):
        single = run_closed_loop(gains[i], waypoints=SHORT_WPS[:1], plant=StandInPlant(1), settle=0.5)
        np.testing.assert_allclose(batch.max_abs_e[i], single.max_abs_e[0], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(batch.objective[i], single.objective[0], rtol=1e-9)
    # Copies with different gains give different results (the batch is not one copy repeated).
    assert len(set(np.round(batch.objective, 9))) == 3


def test_same_as_controller_step_in_run() -> None:
    """The closed loop's law is Controller.step's with fresh inputs: same u on the same run."""
    plant = StandInPlant(1)
    res = run_closed_loop(waypoints=SHORT_WPS[:1], plant=plant, settle=0.0, record_every=1, block=97)
    assert res.trace is not None
    ctl = Controller(default_config())
    for i in range(0, len(res.trace.t), 37):
        t = float(res.trace.t[i])
        x = res.trace.x[i, 0]
        xr, vr = res.trace.x_ref[i], res.trace.v_ref[i]
        out = ctl.step(t, StateSample(t, x.copy()), SetpointSample(t, xr.copy(), vr.copy(), stamp=t))
        assert out.status == Status.RUN
        np.testing.assert_allclose(out.u_raw, res.trace.u_raw[i, 0], atol=1e-12)
        np.testing.assert_allclose(out.u, res.trace.u[i, 0], atol=1e-12)


def test_deadband_switch_and_saturation_figures() -> None:
    # Without compensation on a plant with a deadband, u passes through (u == u_raw).
    res = run_closed_loop(waypoints=SHORT_WPS[:1], plant=StandInPlant(1), settle=0.2, record_every=1,
                          deadband_compensation=False)
    assert res.trace is not None
    np.testing.assert_array_equal(res.trace.u, res.trace.u_raw)
    # A plant at a tenth of the expected speed cannot keep up: with high gains the valves saturate, and the
    # saturation time and the longest run are reported.
    hot = run_closed_loop([50.0, 200.0, 200.0], waypoints=SHORT_WPS[:1], plant=StandInPlant(1, speed=0.1), settle=0.2)
    assert hot.longest_saturation.max() > 0.0
    assert np.all(hot.saturated_time >= hot.longest_saturation - 1e-12)


def test_running_saturation_matches_brute_force() -> None:
    from kbcrane_control.tuning.closed_loop import _Running

    rng = np.random.default_rng(3)
    sat_all = rng.random((1000, 2, 3)) < 0.9  # long runs, some crossing block boundaries
    u = np.where(sat_all, 1.0, 0.5)
    run = _Running(2, 3, 0.001)
    for b0 in range(0, 1000, 128):
        blk = u[b0:b0 + 128]
        run.add(np.zeros_like(blk), blk, blk)
    cur = np.zeros((2, 3))
    longest = np.zeros((2, 3))
    for b in range(1000):
        cur = np.where(sat_all[b], cur + 0.001, 0.0)
        longest = np.maximum(longest, cur)
    np.testing.assert_allclose(run.longest, longest, atol=1e-12)
    np.testing.assert_allclose(run.sat, sat_all.sum(axis=0) * 0.001)


# -- the sway feedback (issue 18) -----------------------------------------------------------------
class SwingingStandIn(StandInPlant):
    """The stand-in plant with a rope angle that is a known function of time (no physics: the
    agreement test needs the same input on both sides)."""

    def sway(self) -> tuple[np.ndarray, np.ndarray]:
        phi = 0.03 * math.sin(1.8 * self.time)
        return np.full((self.k, 2), phi), np.zeros((self.k, 2))


def test_closed_loop_adds_the_feedback_as_controller_step_does() -> None:
    plant = SwingingStandIn(1)
    res = run_closed_loop(waypoints=SHORT_WPS[:1], plant=plant, controller=SWAY_CFG, settle=0.0, record_every=1, block=97)
    assert res.trace is not None
    dt = res.dt
    for i in range(3, len(res.trace.t), 41):
        t = float(res.trace.t[i])
        held = (i // SWAY_EVERY) * SWAY_EVERY * dt  # the rope sample in use: taken every 10th step
        ctl = Controller(SWAY_CFG)
        x = res.trace.x[i, 0]
        out = ctl.step(t, StateSample(t, x.copy()), SetpointSample(t, res.trace.x_ref[i].copy(),
                                                                   res.trace.v_ref[i].copy(), stamp=t),
                       sway=SwaySample(t, 0.03 * math.sin(1.8 * held)))
        assert ctl.sway_feedback_active
        np.testing.assert_allclose(out.u_raw, res.trace.u_raw[i, 0], atol=1e-9)
        np.testing.assert_allclose(out.u, res.trace.u[i, 0], atol=1e-9)
    off = run_closed_loop(waypoints=SHORT_WPS[:1], plant=SwingingStandIn(1), settle=0.0, record_every=1, block=97)
    assert off.trace is not None and np.abs(off.trace.u_raw[:, 0, 0] - res.trace.u_raw[:, 0, 0]).max() > 1e-3


def test_closed_loop_batch_feeds_each_copy_its_own_rope() -> None:
    class PerCopy(SwingingStandIn):
        def sway(self):
            phi = 0.03 * math.sin(1.8 * self.time) * np.arange(1, self.k + 1)
            return np.stack([phi, phi], axis=1), np.zeros((self.k, 2))

    batch = run_closed_loop(waypoints=SHORT_WPS[:1], plant=PerCopy(2), controller=SWAY_CFG, settle=0.5, k=2)
    first = run_closed_loop(waypoints=SHORT_WPS[:1], plant=SwingingStandIn(1), controller=SWAY_CFG, settle=0.5)
    np.testing.assert_allclose(batch.max_abs_e[0], first.max_abs_e[0], rtol=1e-9, atol=1e-12)
    assert not np.allclose(batch.max_abs_e[1], batch.max_abs_e[0])


def test_closed_loop_without_a_rope_is_the_plain_loop() -> None:
    """A plant without sway() (no rope sensor): the feedback has nothing to act on."""
    on = run_closed_loop(waypoints=SHORT_WPS[:1], plant=StandInPlant(1), controller=SWAY_CFG, settle=0.2)
    off = run_closed_loop(waypoints=SHORT_WPS[:1], plant=StandInPlant(1), settle=0.2)
    np.testing.assert_array_equal(on.max_abs_e, off.max_abs_e)


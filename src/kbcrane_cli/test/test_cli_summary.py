"""kbcrane_cli.summary: hand-computed figures of merit (eq 30 terms, max |e|, max |u|)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from kbcrane_cli.summary import max_abs, moving_window, position_error, rate, reference_at, rms, summarize


def test_rms_and_max_abs() -> None:
    x = np.array([[3.0, -1.0], [-4.0, 1.0]])
    assert rms(x) == pytest.approx([math.sqrt(12.5), 1.0])
    assert max_abs(x).tolist() == [4.0, 1.0]
    assert np.isnan(rms(np.empty((0, 2)))).all()


def test_rate_drops_repeated_times() -> None:
    t = np.array([0.0, 0.1, 0.1, 0.3])
    u = np.array([[0.0], [0.1], [0.1], [0.5]])
    t_mid, du = rate(t, u)
    assert t_mid.tolist() == pytest.approx([0.05, 0.2])
    assert du[:, 0].tolist() == pytest.approx([1.0, 2.0])


def test_reference_interpolates_and_holds_across_gaps() -> None:
    t_ref = np.array([0.0, 0.01, 1.0])
    x_ref = np.array([[0.0], [1.0], [5.0]])
    got = reference_at(t_ref, x_ref, np.array([-0.1, 0.005, 0.5, 2.0]), max_gap=0.05)
    assert np.isnan(got[0, 0])
    assert got[1, 0] == pytest.approx(0.5)  # linear between close setpoints
    assert got[2, 0] == pytest.approx(1.0)  # gap of 0.99 s: the earlier setpoint is held
    assert got[3, 0] == pytest.approx(5.0)  # held after the last


def test_position_error_is_reference_minus_measured() -> None:
    t, e = position_error(
        np.array([0.0, 0.02]),
        np.array([[0.0, 1.0], [0.2, 1.0]]),
        np.array([-0.01, 0.01]),
        np.array([[0.05, 0.9], [0.05, 0.9]]),
    )
    assert t.tolist() == [0.01]
    assert e[0].tolist() == pytest.approx([0.1 - 0.05, 0.1])


def synthetic() -> dict:
    """101 samples at 100 Hz over 1 s with errors and valve inputs chosen so every figure of
    merit is known by hand (also written to the MCAP of test_cli_plot)."""
    t = np.round(np.arange(101) * 0.01, 10)
    x_ref = np.stack([t, np.full_like(t, 1.5), np.full_like(t, 1.4)], axis=1)
    sign = np.where(np.arange(101) % 2 == 0, 1.0, -1.0)
    x = x_ref - np.stack([np.full_like(t, 0.01), np.zeros_like(t), 0.002 * sign], axis=1)
    u = np.tile([0.5, -0.8, 0.0], (101, 1))
    u_raw = np.stack([0.2 * t, np.where(np.arange(101) % 2 == 0, 0.0, 0.1), np.zeros_like(t)], axis=1)
    moving = (t >= 0.2 - 1e-9) & (t <= 0.7 + 1e-9)
    return {"t": t, "x_ref": x_ref, "x": x, "u": u, "u_raw": u_raw, "moving": moving}


#: By hand: slew e = 0.01 everywhere; main e = 0; knuckle e = +-0.002 alternating.
#: u_raw: slew ramps at 0.2 /s; main toggles 0 <-> 0.1 every 0.01 s (|du/dt| = 10 /s).
HAND = {
    "slew": {"max_abs_e": 0.01, "rms_e": 0.01, "max_abs_u": 0.5, "max_abs_u_raw": 0.2, "rms_du_dt": 0.2},
    "main": {"max_abs_e": 0.0, "rms_e": 0.0, "max_abs_u": 0.8, "max_abs_u_raw": 0.1, "rms_du_dt": 10.0},
    "knuckle": {"max_abs_e": 0.002, "rms_e": 0.002, "max_abs_u": 0.0, "max_abs_u_raw": 0.0, "rms_du_dt": 0.0},
}


def test_summarize_hand_computed() -> None:
    d = synthetic()
    s = summarize(
        ["slew", "main", "knuckle"],
        d["t"],
        d["x_ref"],
        d["t"],
        d["x"],
        d["t"],
        d["u"],
        d["u_raw"],
        units=["rad", "m", "m"],
    )
    assert (s.t_start, s.t_end, s.duration) == pytest.approx((0.0, 1.0, 1.0))
    for a in s.actuators:
        for key, value in HAND[a.name].items():
            assert getattr(a, key) == pytest.approx(value, abs=1e-12), (a.name, key)
        assert a.duration == pytest.approx(1.0)
    assert s.actuators[0].final_abs_e == pytest.approx(0.01)


def test_summarize_moving_window_and_outputs() -> None:
    d = synthetic()
    window = moving_window(d["t"], d["moving"], settle=0.1)
    assert window == pytest.approx((0.2, 0.8))
    s = summarize(
        ["slew", "main", "knuckle"], d["t"], d["x_ref"], d["t"], d["x"], d["t"], d["u"], d["u_raw"], window=window
    )
    assert s.duration == pytest.approx(0.6)
    assert s.actuators[1].rms_du_dt == pytest.approx(10.0)
    assert moving_window(d["t"], np.zeros(101, bool)) is None
    md = s.to_markdown()
    assert md.splitlines()[0].startswith("| actuator | max abs e | RMS e")
    assert len(md.splitlines()) == 2 + 3
    doc = json.loads(s.to_json())
    assert [a["name"] for a in doc["actuators"]] == ["slew", "main", "knuckle"]


def test_summarize_without_commands_gives_nan_and_json_null() -> None:
    d = synthetic()
    s = summarize(["a", "b", "c"], d["t"], d["x_ref"], d["t"], d["x"])
    assert math.isnan(s.actuators[0].max_abs_u) and math.isnan(s.actuators[0].rms_du_dt)
    assert s.to_dict()["actuators"][0]["max_abs_u"] is None
    assert "n/a" in s.to_markdown()


def test_valve_entries_count_openings_after_closing_per_segment() -> None:
    from kbcrane_cli.summary import valve_entries_per_segment

    t = np.arange(10.0)
    # valve 0: opens, closes, opens again in segment 0, once in segment 1; the dip to 0.07 is
    # not a close (hysteresis between 0.05 and 0.1); valve 1 never opens
    u0 = [0.0, 0.2, 0.0, 0.3, 0.07, 0.3, 0.0, 0.5, 0.5, 0.0]
    u = np.stack([u0, [0.09] * 10], axis=1)
    got = valve_entries_per_segment(t, u, np.array([0.0, 6.0, 10.0]))
    assert got.tolist() == [[2, 0], [1, 0]]


def test_sway_figures_of_a_free_swing_and_after_the_goal() -> None:
    """A free small-angle swing of amplitude A: sqrt(phi^2 + (phi'/omega)^2) is A at any
    instant (radial and tangential together); the figure after the goal is the largest |angle|
    from the plan's end on, of either direction."""
    from kbcrane_cli.summary import sway_figures

    period = 3.5
    omega = 2.0 * math.pi / period
    t = np.arange(0.0, 10.0, 0.01)
    angle = np.zeros((t.size, 2))
    rate_ = np.zeros((t.size, 2))
    radial = t < 5.0  # a radial swing of 0.03 rad before 5 s, then a tangential one of 0.01 rad
    angle[radial, 0] = 0.03 * np.sin(omega * t[radial] + 0.4)
    rate_[radial, 0] = 0.03 * omega * np.cos(omega * t[radial] + 0.4)
    angle[~radial, 1] = -0.01 * np.cos(omega * t[~radial])
    rate_[~radial, 1] = 0.01 * omega * np.sin(omega * t[~radial])
    at_waypoints, after_goal = sway_figures(t, angle, rate_, [1.234, 7.0], 6.0, period)
    assert at_waypoints == pytest.approx(0.03, rel=1e-9)
    assert after_goal == pytest.approx(0.01, rel=1e-3)
    # the first sample at or after each arrival: 7.0 alone gives the tangential swing's 0.01
    assert sway_figures(t, angle, rate_, [7.0], 6.0, period)[0] == pytest.approx(0.01, rel=1e-9)
    # a plan that ends after the last sample has no swing after its goal
    assert sway_figures(t, angle, rate_, [1.0], 20.0, period)[1] == 0.0

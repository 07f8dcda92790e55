"""Valves held open, the crane moves steadily (issue 16), and the unstable variant does not.

With pressure-compensated valves a held opening is a constant velocity (paper eq 8, Fig 17).
On the ROS-free core: every pair and the triple of actuators, both directions, 10-80 % of top
speed, at 9 poses over the workspace: the 50 ms-smoothed velocity's standard deviation within
5 % of its mean + 0.5 mm/s (0.5 mrad/s), from the true positions. The variant file with the
counterbalance valves of before (pilot ratio 3:1, 20 ms poppet) keeps the self-excited
oscillation of the coupled main/knuckle mode. One case goes through the sim node
(valve_command in, actuator_state out).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

from kbcrane_base.params_file import load_node_params
from kbcrane_base.qos import STREAM_QOS
from kbcrane_base.share import config_file
from kbcrane_sim.plant import SimParams
from kbcrane_sim.steady_motion import command_for_fraction, held_opening_runs, steady_bound

VARIANT = "hmf2020k4_cbv_unstable.yaml"
#: 3 x 3 poses over the main / knuckle strokes (the slew's angle does not enter the dynamics).
POSES = [np.array([0.0, xm, xk]) for xm in (1.40, 1.50, 1.60) for xk in (1.30, 1.40, 1.50)]
#: The issue's first case: main in at 11 % and knuckle out at 28 % of top speed, mid-stroke.
ISSUE_CASE = np.array([0.0, -0.11, 0.28])


def variant_params() -> SimParams:
    """The default crane with the variant file over it, as a second --params-file does."""
    raw = load_node_params("kbcrane_sim_node")
    raw.update(load_node_params("kbcrane_sim_node", config_file(VARIANT), include_shared=False))
    return SimParams.from_params(raw)


def grid_cases() -> tuple[np.ndarray, np.ndarray]:
    """Poses x (pairs and triple) x directions x speeds: 1620 cases."""
    poses, fracs = [], []
    for pose in POSES:
        for act in ((0, 1), (0, 2), (1, 2), (0, 1, 2)):
            speeds = list(itertools.product((0.1, 0.45, 0.8), repeat=2)) if len(act) == 2 else [
                *itertools.product((0.1, 0.8), repeat=3), (0.45, 0.45, 0.45)]
            for dirs in itertools.product((-1.0, 1.0), repeat=len(act)):
                for sp in speeds:
                    f = np.zeros(3)
                    f[list(act)] = np.asarray(dirs) * np.asarray(sp)
                    poses.append(pose)
                    fracs.append(f)
    return np.array(poses), np.array(fracs)


@pytest.mark.slow  # every combination on the core: about 8.5 s
def test_every_combination_of_motions_is_steady(params: SimParams) -> None:
    poses, fracs = grid_cases()
    run = held_opening_runs(params, poses, fracs)
    ratio = run.ratio()
    worst = int(np.argmax(ratio))
    assert ratio[worst] <= 1.0, (
        f"{np.sum(ratio > 1)} of {len(ratio)} cases oscillate; worst at pose {run.pose[worst]}, "
        f"fractions {fracs[worst]}: mean {run.mean[worst]}, std {run.std[worst]} [rad/s, m/s]"
    )
    # The held opening gives Q / A (eq 8): the mean is the commanded speed.
    moving = fracs != 0
    v_exp = np.where(fracs > 0, fracs * np.array(params.limits.v_max_out), fracs * np.array(params.limits.v_max_in))
    np.testing.assert_allclose(run.mean[moving], v_exp[moving], rtol=0.05, atol=5e-4)


def test_the_variant_file_keeps_the_oscillation(params: SimParams) -> None:
    """Same cases on both cranes: the default within the bound, the variant far outside it
    on the coupled main/knuckle motion (and steady when only one cylinder moves)."""
    unstable = variant_params()
    assert unstable.cb_pilot_ratio != params.cb_pilot_ratio
    poses = np.array([POSES[4], POSES[4], POSES[4]])
    fracs = np.array([ISSUE_CASE, [0.0, -0.3, -0.3], [0.0, -0.11, 0.0]])
    good = held_opening_runs(params, poses, fracs, settle_cyl=3.0)
    bad = held_opening_runs(unstable, poses, fracs, settle_cyl=3.0)
    assert np.all(good.ratio() <= 1.0), good.std
    # Measured: 5.4x and 24x the bound (std 2.7 / 5.5 mm/s and 28 / 29 mm/s).
    assert np.all(bad.ratio()[:2] > 3.0), bad.std
    assert bad.ratio()[2] <= 1.0, "one cylinder alone moves steadily on the variant too"


@pytest.fixture
def node_run(launch: Any, test_node: Any) -> Any:
    """Start the sim node (valve watchdog relaxed so a loaded machine's publishing gaps do not
    stop the motion) and return a function publishing held openings and returning states."""
    from sensor_msgs.msg import JointState

    from kbcrane_msgs.msg import ValveCommand

    ns = "/steady"
    proc = launch("kbcrane_sim_node", ns=ns, overrides={"command_timeout": 0.5})
    states: list[Any] = []
    node = test_node.node
    node.create_subscription(JointState, f"{ns}/actuator_state", states.append, STREAM_QOS)
    pub = node.create_publisher(ValveCommand, f"{ns}/valve_command", STREAM_QOS)
    assert test_node.spin_until(lambda: len(states) > 50, 30.0), proc.log_text()

    def run(u_of_t: Any, seconds: float, rate: float = 200.0) -> list[Any]:
        states.clear()
        msg = ValveCommand()
        for j in range(int(seconds * rate)):
            msg.u = [float(v) for v in u_of_t(j / rate)]
            pub.publish(msg)
            test_node.spin_for(1.0 / rate)
        return list(states)

    return run


def test_steady_through_the_sim_node(params: SimParams, node_run: Any) -> None:
    """The issue's case through valve_command / actuator_state: the measured positions (noise,
    quantization) smoothed over 50 ms by their stamps stay within the bound."""
    ramp = 6.0 / np.array(params.limits.omega_n)[1:].max()

    def u_of_t(t: float) -> np.ndarray:
        return command_for_fraction(params, ISSUE_CASE * min(1.0, t / ramp))

    states = node_run(u_of_t, ramp + 4.5)
    t = np.array([s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec for s in states])
    x = np.array([list(s.position) for s in states])
    keep = t >= t[-1] - 1.5
    t, x = t[keep], x[keep]
    # Differences over 50 ms of stamp time (robust to dropped or bunched samples).
    j = np.searchsorted(t, t + 0.05)
    ok = j < len(t)
    v = (x[j[ok]] - x[ok]) / (t[j[ok]] - t[ok])[:, None]
    assert len(v) > 200, f"only {len(v)} velocity samples"
    mean = v.mean(axis=0)
    std = v.std(axis=0)
    v_exp = np.array([0.0, ISSUE_CASE[1] * params.limits.v_max_in[1], ISSUE_CASE[2] * params.limits.v_max_out[2]])
    np.testing.assert_allclose(mean[1:], v_exp[1:], rtol=0.05)
    assert np.all(std[1:] <= steady_bound(mean[1:])), (mean, std)

"""Test support of the end-to-end tests (used by tests only). What they check on a recorded goal: the paper's tracking bounds (Section 5.2),
eq 29's valve-input bound, and the crane at rest at the last waypoint."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from kbcrane_base.share import default_crane_file
from kbcrane_base.testing.processes import Graph
from kbcrane_cli.client import CraneClient

#: The closed-valve band of eq 34 with Table 4 gains: |u_raw| < u~ means |e| < u~ / k_p.
#: Plus sensor noise and quantization; see kbcrane_sim_node's sensor section in the config.
CLOSED_VALVE_BAND = np.array([0.01 / 4.68, 0.01 / 4.72, 0.01 / 19.71])

#: Sensor noise + quantization allowance on top of the closed-valve band [rad, m, m].
SENSOR_ALLOWANCE = np.array([1.0e-3, 0.5e-3, 0.5e-3])

#: A multi-waypoint path of the e2e tests (4 segments; its planned duration: ``kbcrane plan``, and
#: docs/measurements.md, 'End-to-end test path'): every actuator both ways, one triangle segment.
E2E_WAYPOINTS = [
    [0.4, 1.56, 1.34],
    [0.3, 1.44, 1.46],
    [-0.2, 1.47, 1.43],
    [0.0, 1.50, 1.40],
]


def wait_at_rest(client, waypoint: list[float], quiet: float = 0.5, timeout: float = 6.0) -> float | None:
    """Spin ``client`` (a CraneClient) until the measured position has stayed within the
    closed-valve band of eq 34 plus sensor noise around ``waypoint`` for ``quiet`` s; returns
    the seconds it took, None after ``timeout``.

    DONE comes at goal_tolerance (10 mrad, 3 mm), and the P loop closes the rest slowly (time
    constant 1 / (k_p v_max), 2.1 s on slew); through CAN on a loaded 2-core machine a sensor
    gap sends the valves neutral for a cycle and the slew can overshoot and come back. A fixed
    wait then judges a crane that is still moving; this waits for it, up to ``timeout``.
    """
    from sensor_msgs.msg import JointState

    from kbcrane_base.qos import LISTEN_QOS

    band = CLOSED_VALVE_BAND + SENSOR_ALLOWANCE
    target = np.array(waypoint, dtype=float)
    start = time.monotonic()
    last_out = [start]

    def on_state(msg) -> None:
        if len(msg.position) != len(target) or np.any(np.abs(np.array(msg.position) - target) >= band):
            last_out[0] = time.monotonic()

    sub = client.node.create_subscription(JointState, "actuator_state", on_state, LISTEN_QOS)
    try:
        ok = client.spin_until(lambda: time.monotonic() - last_out[0] >= quiet, timeout)
    finally:
        client.node.destroy_subscription(sub)
    took = time.monotonic() - start
    print(f"within the band for {quiet:g} s after {took:.2f} s" if ok else
          f"not within the band for {quiet:g} s within {timeout:g} s")
    return took if ok else None


def u_raw_bound(max_abs_e: np.ndarray) -> np.ndarray:
    """The largest |u_raw| eq 29 can give in a run whose recorded max |e| is ``max_abs_e``.

    u_raw = v_ref / v_max + k_p e, and the path plans |v_ref| <= u_threshold v_max (eq 9), so
    |u_raw| <= u_threshold + k_p |e|. The controller's e can exceed the recorded one (setpoint
    vs the state interpolated to its time) by the motion during the state's age: at most
    state_timeout (older: neutral) at the top speed v_max (valve fully open, eq 8), plus sensor
    noise. A feed-forward above the derating or a wrong gain breaks the bound; load does not.
    """
    from kbcrane_base.params_file import load_node_params

    path = load_node_params("kbcrane_path_node", default_crane_file())
    control = load_node_params("kbcrane_control_node", default_crane_file())
    u_threshold = float(path["u_threshold"])
    v_max = np.maximum(np.abs(path["v_max_out"]), np.abs(path["v_max_in"]))
    lag = v_max * float(control["state_timeout"])
    return u_threshold + np.array(control["k_p"]) * (max_abs_e + lag + SENSOR_ALLOWANCE)


def assert_tracks_like_the_paper(mcap: Path, waypoints: list[list[float]], min_speed_u: float = 0.5) -> None:
    """Check a recorded goal against the paper's simulation results (Section 5.2).

    max |e| < 0.04 rad (slew) and < 0.01 m (cylinders) while moving (+1 s); max |u_raw| above
    ``min_speed_u`` (it moved at speed) and within what eq 29 allows with the eq 9 derating
    (:func:`u_raw_bound`); at rest within the closed-valve band of eq 34 (|e| < u~ / k_p) plus
    sensor noise.
    """
    from kbcrane_cli.recording import load_run
    from kbcrane_cli.summary import summarize

    run = load_run(mcap)
    moving = run.sp_t[run.sp_moving.astype(bool)]
    summary = summarize(run.names, run.sp_t, run.sp_x, run.state_t, run.state_x, run.cmd_t, run.cmd_u,
                        run.cmd_u_raw, window=(float(moving[0]), float(moving[-1]) + 1.0))
    print(summary.to_markdown())
    a = {s.name: s for s in summary.actuators}
    assert a["slew"].max_abs_e < 0.04, a["slew"]
    assert a["main"].max_abs_e < 0.01, a["main"]
    assert a["knuckle"].max_abs_e < 0.01, a["knuckle"]
    bound = u_raw_bound(np.array([a[n].max_abs_e for n in run.names]))
    print("max |u_raw| bound (eq 29 with eq 9):", bound)
    for s, b in zip(summary.actuators, bound):
        assert min_speed_u < s.max_abs_u_raw <= b, (s, b)
    rest = run.state_t > run.state_t[-1] - 0.5
    final_error = np.abs(np.mean(run.state_x[rest], axis=0) - np.array(waypoints[-1]))
    print("final |e|:", final_error, "band:", CLOSED_VALVE_BAND + SENSOR_ALLOWANCE)
    assert np.all(final_error < CLOSED_VALVE_BAND + SENSOR_ALLOWANCE), final_error


def move_to_done(client: CraneClient, waypoints: list[list[float]], margin: float = 30.0,
                 logs: Callable[[], str] | None = None):
    """Send a goal and wait for its end: asserts it was accepted and ended DONE within its plan's
    duration + ``margin`` [s]; on a failure ``logs()`` (e.g. ``Graph.logs``, read then) goes
    into the message. Returns the move's result (goal id, planned duration)."""
    res = client.move(waypoints)
    assert res.accepted, res.message
    final = client.wait_done(res.goal_id, timeout=res.duration + margin)
    assert final.state_name == "DONE", final.describe() + (f"\n{logs()}" if logs else "")
    return res


def e2e_client(ns: str, timeout: float = 10.0) -> CraneClient:
    return CraneClient(namespace=ns, timeout=timeout, node_name=f"e2e_client_{time.monotonic_ns() % 100000}")


def wait_graph_ready(client: CraneClient, graph: Graph, timeout: float = 30.0) -> None:
    """Ready when actuator_state flows, the path node publishes status and all processes live."""
    from sensor_msgs.msg import JointState

    from kbcrane_base.qos import LISTEN_QOS
    from kbcrane_msgs.msg import ActuatorSetpoint

    states: list[int] = []
    setpoints: list[int] = []
    subs = [client.node.create_subscription(JointState, "actuator_state", lambda _m: states.append(1), LISTEN_QOS),
            # The path node streams its hold setpoint once it has state: then goals can be planned.
            client.node.create_subscription(ActuatorSetpoint, "setpoint", lambda _m: setpoints.append(1), LISTEN_QOS)]
    ok = client.spin_until(
        lambda: len(states) > 100 and len(setpoints) > 20 and client.latest_status(timeout=0.0) is not None, timeout)
    for sub in subs:
        client.node.destroy_subscription(sub)
    assert ok and graph.all_alive(), "graph did not come up:\n" + graph.logs()
    client.spin_for(1.0)  # let the controller lock onto a hold setpoint

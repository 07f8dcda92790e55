"""End-to-end: the sim graph (path + control + sim nodes) as separate processes over real DDS.

Tracking bounds are the paper's simulation results (Section 5.2): max |e| < 0.01 m on the
cylinders, < 0.04 rad on the slew; max |u_raw| <= 0.85 (eq 29 output, u_threshold 0.8 plus the
P term); the crane comes to rest inside the controller's closed-valve band (eq 34: |u_raw| < u~
means |e| < u~ / k_p) plus sensor noise.
"""

from __future__ import annotations

import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from kbcrane_base.testing.processes import Graph, NodeProcess, graph_cmd, wait_until
from kbcrane_cli.client import CraneClient
from kbcrane_cli.recording import load_run
from kbcrane_cli.summary import valve_entries_per_segment
from kbcrane_cli.testing import (
    E2E_WAYPOINTS,
    assert_tracks_like_the_paper,
    e2e_client,
    move_to_done,
    wait_at_rest,
    wait_graph_ready,
)
from kbcrane_control.controller import OPTIONS_OFF

pytestmark = [pytest.mark.e2e]

@pytest.fixture
def graph(ros_isolated, tmp_path):
    g = Graph(tmp_path)
    yield g
    g.stop()


def test_multi_waypoint_goal_tracks_like_the_paper(graph, tmp_path):
    rec = graph.start_recorder(tmp_path / "run.mcap")
    with e2e_client(graph.ns) as client:
        wait_graph_ready(client, graph)
        res = move_to_done(client, E2E_WAYPOINTS)
        assert 5.0 < res.duration < 120.0
        wait_at_rest(client, E2E_WAYPOINTS[-1])  # the final check is of the crane at rest
    rec.signal(signal.SIGINT)
    rec.proc.wait(15)
    assert graph.all_alive(), graph.logs()
    assert_tracks_like_the_paper(tmp_path / "run.mcap", E2E_WAYPOINTS)


BAD_GOALS = [
    ("nan", [[0.1, 1.5, 1.4], [math.nan, 1.5, 1.4]], ["waypoint 1", "nan"]),
    ("inf", [[0.1, math.inf, 1.4]], ["waypoint 0", "inf"]),
    ("outside", [[0.1, 1.5, 1.4], [0.1, 1.9, 1.4]], ["waypoint 1", "main"]),
    ("empty", [], ["empty"]),
    ("wrong length", [[0.1, 1.5]], ["waypoint 0", "2"]),
    ("too many", [[0.0, 1.5, 1.4]] * 100_000, ["100000", "10000"]),
]


def test_bad_goals_are_rejected_by_name_and_the_graph_still_works(graph):
    with e2e_client(graph.ns, timeout=30.0) as client:
        wait_graph_ready(client, graph)
        for label, waypoints, words in BAD_GOALS:
            res = client.move(waypoints, timeout=60.0)
            assert not res.accepted, f"{label} goal was accepted"
            text = res.message.lower()
            for word in words:
                assert word.lower() in text, f"{label}: message {res.message!r} does not name {word!r}"
        assert graph.all_alive(), graph.logs()
        move_to_done(client, [[0.05, 1.51, 1.41]], margin=20.0)


#: The sim's initial position, the middle of each range [rad, m, m].
SIM_START = np.array([0.0, 1.5, 1.4])


def _seeded_steps(rng: np.random.Generator, span: np.ndarray, n: int) -> list[list[float]]:
    """``n`` waypoints from SIM_START, each a uniform step of up to +-``span`` from the one
    before, clipped to the inner 80 % of the position box; rounded to 1 mm / 1 mrad."""
    lo, hi = np.array([-1.5, 1.32, 1.22]), np.array([1.5, 1.68, 1.58])
    lo, hi = lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo)
    w, out = SIM_START, []
    for _ in range(n):
        w = np.clip(w + rng.uniform(-span, span), lo, hi)
        out.append(w.round(3).tolist())
    return out


def _max_gap(t: np.ndarray, after: float) -> float:
    t = t[t > after]
    return float(np.max(np.diff(t))) if len(t) > 1 else math.inf


def _sim_diagnostics(client: CraneClient, timeout: float = 3.0) -> dict[str, str]:
    """The newest "valves" status of the sim node from /diagnostics, as a dict."""
    from diagnostic_msgs.msg import DiagnosticArray

    found: dict[str, str] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith(": valves") and "sim" in status.name:
                found.clear()
                found.update({kv.key: kv.value for kv in status.values})
                found["_message"] = status.message
                found["_level"] = str(status.level[0] if isinstance(status.level, bytes) else status.level)

    sub = client.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    client.spin_until(lambda: bool(found), timeout)
    client.node.destroy_subscription(sub)
    return found


def test_kill_controller_mid_move_sim_goes_neutral_and_stops(graph, tmp_path):
    rec = graph.start_recorder(tmp_path / "kill_control.mcap")
    with e2e_client(graph.ns) as client:
        wait_graph_ready(client, graph)
        res = client.move([[1.0, 1.60, 1.30]])
        assert res.accepted, res.message
        client.spin_for(4.0)  # at cruise speed
        graph["control"].signal(signal.SIGKILL)
        client.spin_for(3.0)
        diag = _sim_diagnostics(client)
    rec.signal(signal.SIGINT)
    rec.proc.wait(15)
    assert graph["sim"].alive and graph["path"].alive, graph.logs()
    # The sim's own watchdog: valves neutral, ERROR, and how long after the last command.
    assert diag, "no sim diagnostics"
    assert diag["_level"] == "2" and "command_stale" in diag["_message"], diag
    neutral_after = float(diag["last_trip_after_command_ms"])
    run = load_run(tmp_path / "kill_control.mcap")
    t_last_cmd = float(run.cmd_t[-1])
    after = run.state_t > t_last_cmd
    speed = np.abs(run.state_v[after]) / np.array([0.08, 0.0256, 0.0288])  # fraction of derated top speed
    t_after = run.state_t[after]
    still = np.all(speed < 0.05, axis=1)
    assert still.any(), "the crane never stopped after the controller died"
    t_stop = float(t_after[np.argmax(still)]) - t_last_cmd
    gap = _max_gap(run.state_t, t_last_cmd - 0.5)
    late = run.state_t > t_last_cmd + 1.0
    creep = np.abs(np.mean(run.state_v[late], axis=0))
    print(f"valves neutral {neutral_after:.0f} ms after the last command; crane below 5 % speed after "
          f"{t_stop * 1e3:.0f} ms; creep afterwards {creep}; max actuator_state gap {gap * 1e3:.1f} ms")
    assert neutral_after < 100.0
    assert t_stop < 0.5
    # The survivor did not stall. Over Fast DDS shared memory it sometimes did, 1-3 s inside
    # publish() (see kbcrane_base.use_udp_user_traffic_by_default and bench/bench_kill.py).
    assert gap < 0.25, f"sim stalled {gap:.3f} s after the controller died"
    assert np.all(creep < 0.05 * np.array([0.08, 0.0256, 0.0288])), creep


def test_kill_path_node_mid_move_controller_holds(graph, tmp_path):
    rec = graph.start_recorder(tmp_path / "kill_path.mcap")
    with e2e_client(graph.ns) as client:
        wait_graph_ready(client, graph)
        res = client.move([[-1.0, 1.40, 1.50]])
        assert res.accepted, res.message
        client.spin_for(4.0)
        graph["path"].signal(signal.SIGKILL)
        client.spin_for(3.0)
    rec.signal(signal.SIGINT)
    rec.proc.wait(15)
    assert graph["sim"].alive and graph["control"].alive, graph.logs()
    run = load_run(tmp_path / "kill_path.mcap")
    t_last_sp = float(run.sp_t[-1])
    late_cmd = run.cmd_t > t_last_sp + 0.5
    assert late_cmd.sum() > 1000, "the controller stopped commanding after the path node died"
    assert np.all(run.cmd_state[late_cmd] == 1), "controller is not in HOLD after the setpoint went stale"
    gap = _max_gap(run.cmd_t, t_last_sp - 0.5)
    print(f"max valve_command gap after the path node died: {gap * 1e3:.1f} ms")
    assert gap < 0.25, f"controller stalled {gap:.3f} s after the path node died"
    late = run.state_t > t_last_sp + 1.0
    drift = np.ptp(run.state_x[late], axis=0)
    print("position drift while holding:", drift)
    assert np.all(drift < np.array([0.01, 2e-3, 2e-3]))


def _shm_ports_mapped(pid: int) -> list[str]:
    """Fast DDS shared-memory port files this process has mapped (its own and its peers')."""
    lines = Path(f"/proc/{pid}/maps").read_text().splitlines()
    return sorted({ln.split()[-1] for ln in lines if "/dev/shm/fastrtps_port" in ln})


def test_nodes_carry_user_data_over_udp_not_shared_memory(ros_isolated, tmp_path):
    """The fix for the stalls after a kill (kbcrane_base.use_udp_user_traffic_by_default):
    a node started with no profile of the user's maps no shared-memory port. As a control, the
    same node under a profile with Fast DDS's defaults does map one, so the check can fail."""
    from kbcrane_base.dds import FASTDDS_DEFAULTS_PROFILE_XML, PROFILES_ENV

    defaults = tmp_path / "fastdds_defaults.xml"
    defaults.write_text(FASTDDS_DEFAULTS_PROFILE_XML)
    procs = {
        "ours": NodeProcess("sim_ours", graph_cmd("kbcrane_sim_node", "/kb_ours"), tmp_path, unset=(PROFILES_ENV,)),
        # Another domain: the two must not see each other (a peer that announces a shared-memory
        # locator is still reached over shared memory; see the README's limits).
        "defaults": NodeProcess("sim_defaults", graph_cmd("kbcrane_sim_node", "/kb_defaults"), tmp_path,
                                env={PROFILES_ENV: str(defaults),
                                     "ROS_DOMAIN_ID": str((int(os.environ["ROS_DOMAIN_ID"]) + 50) % 100 + 1)}),
    }
    try:
        # Both participants, readers and writers exist once the node logs that it simulates.
        assert wait_until(lambda: all("simulating" in p.log_text() for p in procs.values()), 60.0), \
            "\n".join(p.log_text() for p in procs.values())
        time.sleep(2.0)
        assert all(p.alive for p in procs.values()), "\n".join(p.log_text() for p in procs.values())
        ours = _shm_ports_mapped(procs["ours"].pid)
        defaults_ports = _shm_ports_mapped(procs["defaults"].pid)
        print("shared-memory ports mapped: ours", ours, "; under Fast DDS defaults", defaults_ports)
        assert defaults_ports, "control failed: under Fast DDS defaults the node should map a shared-memory port"
        assert not ours, f"the node maps shared-memory ports: {ours}"
    finally:
        for p in procs.values():
            p.stop()


def _rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def test_fifty_goals_per_second_for_twenty_seconds(graph):
    with e2e_client(graph.ns, timeout=10.0) as client:
        wait_graph_ready(client, graph)
        from kbcrane_msgs.msg import Waypoint
        from kbcrane_msgs.srv import MoveWaypoints

        rss = []
        futures = []
        start = time.monotonic()
        k = 0
        while time.monotonic() - start < 20.0:
            req = MoveWaypoints.Request()
            wp = [0.02 * math.sin(k / 7), 1.50 + 0.01 * math.sin(k / 5), 1.40 + 0.01 * math.cos(k / 3)]
            req.waypoints = [Waypoint(position=wp)]
            futures.append(client._move.call_async(req))
            k += 1
            client.spin_until(lambda: False, 0.02)
            if k % 100 == 1:
                rss.append(_rss_kb(graph["path"].pid))
            futures = [f for f in futures if not f.done()] + [f for f in futures if f.done()][-5:]
        assert client.spin_until(lambda: all(f.done() for f in futures), 10.0)
        assert graph.all_alive(), graph.logs()
        print(f"{k} goals in 20 s; path node RSS samples [kB]: {rss}")
        assert k >= 800
        status = client.latest_status(timeout=2.0)
        assert status is not None
        # The newest goal is the one that runs, and it finishes.
        final = client.wait_done(status.goal_id, timeout=30.0)
        assert final.state_name == "DONE", final.describe()
        # Memory: after warm-up it does not keep growing (< 10 MB over the last 15 s).
        assert rss[-1] - rss[len(rss) // 4] < 10_000, rss


def test_demo_runs_in_short_form(ros_isolated, tmp_path):
    """The demo's first two segments, with a 200 kg payload on a 3 m rope and the hanging-load
    preset (issue #18, hanging_load.yaml through the demo's overrides): the sim publishes
    payload_state, the path node plans for the rope (spacing+zv_fit), the controller feeds the rope's
    tangential angle back to the slew (read back from the recorded valve commands), the
    recording has the sway and the plots draw it; the move tracks and finishes."""
    import subprocess

    from kbcrane_cli.recording import load_run
    from kbcrane_path.planner import pendulum_period

    repo = Path(__file__).resolve().parents[1]

    run_dir = tmp_path / "demo"
    result = subprocess.run([str(repo / "scripts" / "demo.sh"), "--short", "--run-dir", str(run_dir),
                             "--payload-on-rope", "3", "--hanging-load"],
                            capture_output=True, text=True, timeout=400)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    pngs = sorted(p.name for p in run_dir.glob("*.png"))
    print(result.stdout[-2000:])
    assert len(pngs) >= 6 and "payload_sway.png" in pngs, pngs
    assert (run_dir / "demo.mcap").stat().st_size > 10_000
    assert "max abs e" in result.stdout, result.stdout[-2000:] + result.stderr[-2000:]
    run = load_run(run_dir / "demo.mcap")
    # payload_state comes with every 10th actuator_state (100 Hz at the sim's 1 kHz; slower when a
    # loaded machine slows the sim's loop, as the state then is)
    span = run.payload_t[-1] - run.payload_t[0]
    states = np.count_nonzero((run.state_t >= run.payload_t[0]) & (run.state_t <= run.payload_t[-1]))
    assert 0.9 * states / 10 <= len(run.payload_t) <= 1.1 * 100 * span, (len(run.payload_t), states, span)
    # The rope moved: the booms' accelerations swing the payload (the paper's segments would leave
    # up to ~0.07 rad here; the closed-loop figures are test_closed_loop_sway's).
    assert 0.002 < np.abs(run.payload_x).max() < 0.1
    # The path node planned with the rope: the preset's plan for 3 m, longer than the paper's.
    import dataclasses

    from kbcrane_base.params_file import load_node_params, load_with_overrides
    from kbcrane_control.controller import ControllerConfig
    from kbcrane_path.planner import PlannerConfig, plan_waypoints
    from kbcrane_path.waypoints_file import load_demo_path

    wps = load_demo_path().waypoints[:2]
    paper = plan_waypoints(run.state_x[0], wps, PlannerConfig.from_params(load_node_params("kbcrane_path_node")))
    preset_path = PlannerConfig.from_params(load_with_overrides("kbcrane_path_node", None, ["hanging_load.yaml"]))
    spacing = plan_waypoints(run.state_x[0], wps, dataclasses.replace(preset_path, rope_length=3.0))
    assert spacing.duration > paper.duration + 0.1 * pendulum_period(3.0)
    moving = run.sp_t[run.sp_moving]
    assert moving[-1] - moving[0] == pytest.approx(spacing.duration, abs=0.3)
    # The sway feedback over the real graph: where the setpoint's velocity is constant (no
    # acceleration feed-forward) the slew's u_raw less eq 29 on the recorded setpoint and state
    # is v_FF * k * the rope's tangential angle (Table 2: v_FF = 1 / 0.1 rad/s both ways).
    ctrl = ControllerConfig.from_params(load_with_overrides("kbcrane_control_node", None, ["hanging_load.yaml"]))
    t = run.cmd_t[run.cmd_state == 0]
    u_raw = run.cmd_u_raw[run.cmd_state == 0, 0]
    x_sp = np.interp(t, run.sp_t, run.sp_x[:, 0])
    v_sp = np.interp(t, run.sp_t, run.sp_v[:, 0])
    a_sp = np.gradient(run.sp_v[:, 0], run.sp_t)
    steady = np.abs(np.interp(t, run.sp_t, a_sp)) < 1e-4
    x = np.interp(t, run.state_t, run.state_x[:, 0])
    phi = np.interp(t, run.payload_t, run.payload_x[:, 1])
    inside = steady & (np.abs(u_raw) < 0.99) & (t > run.payload_t[0]) & (np.abs(phi) > 0.002)
    feedback = u_raw[inside] - ctrl.k_p[0] * (x_sp[inside] - x[inside]) - ctrl.v_ff_out[0] * v_sp[inside]
    expected = ctrl.v_ff_out[0] * np.clip(ctrl.sway_feedback_gain * phi[inside], -ctrl.sway_feedback_limit,
                                          ctrl.sway_feedback_limit)
    slope = float(np.dot(feedback, expected) / np.dot(expected, expected))
    print(f"sway feedback read back: {inside.sum()} samples, slope {slope:.3f} (1 = as configured)")
    assert inside.sum() > 500
    assert 0.8 < slope < 1.2, slope


def _goal_figures(run, goal_id: int, start, waypoints, t_end: float):
    """max |e| (moving + 1 s), the valve entries per segment, the number of setpoint-stream
    gaps >= 15 ms and the valve inputs' RMS du/dt [1/s] (of u, after the deadband inverse, as
    bench/compare_methods.py) of one goal of a recording."""
    from kbcrane_base.params_file import load_node_params
    from kbcrane_cli.summary import summarize
    from kbcrane_path.planner import PlannerConfig, plan_waypoints

    mine = run.sp_moving.astype(bool) & (run.sp_goal == goal_id)
    t0, t1 = float(run.sp_t[mine][0]), float(run.sp_t[mine][-1])
    summary = summarize(run.names, run.sp_t, run.sp_x, run.state_t, run.state_x, run.cmd_t, run.cmd_u,
                        run.cmd_u_raw, window=(t0, t1 + 1.0))
    print(summary.to_markdown())
    plan = plan_waypoints(start, waypoints, PlannerConfig.from_params(load_node_params("kbcrane_path_node")))
    edges = t0 + np.asarray(plan.segment_start_times)
    keep = (run.cmd_t >= t0) & (run.cmd_t <= t_end)
    # A stall of the setpoint stream longer than the controller's extrapolation horizon (20 ms;
    # the machine under load) drops the feed-forward for a few cycles (the controller's design:
    # x_ref held, v_ref = 0) and every open valve dips through "closed": that is the stream's
    # gap, not the deadband inverse, so the valve's command in the 50 ms after a recorded gap of
    # 15 ms or more is left out of the chatter count (it is printed with and without).
    gaps = run.sp_t[1:][np.diff(run.sp_t) >= 0.015]
    near = np.zeros(run.cmd_t.shape, dtype=bool)
    for g in gaps:
        near |= (run.cmd_t >= g - 0.005) & (run.cmd_t <= g + 0.05)
    raw = valve_entries_per_segment(run.cmd_t[keep], run.cmd_u[keep], edges)
    entries = valve_entries_per_segment(run.cmd_t[keep & ~near], run.cmd_u[keep & ~near], edges)
    stalls = int(np.sum((gaps >= t0) & (gaps <= t_end)))
    print(f"valve entries per segment {raw.tolist()}, without the {stalls} setpoint-stream gaps >= 15 ms: "
          f"{entries.tolist()}")
    u = run.cmd_u[keep]
    rms_du_dt = np.sqrt(np.mean(np.diff(u, axis=0) ** 2, axis=0)) / float(np.median(np.diff(run.cmd_t[keep])))
    print("valve RMS du/dt [1/s]", rms_du_dt.round(3).tolist())
    return np.array([s.max_abs_e for s in summary.actuators]), entries, stalls, rms_du_dt


def test_beyond_paper_preset_on_a_mismatched_crane(ros_isolated, tmp_path):
    """Issue 17 on the sim graph: a crane whose valve deadbands are off from Table 5 by up to
    0.03 (a seeded draw), with 300 kg and 30 % more friction. The preset beyond_paper.yaml on a
    seeded random waypoint list: DONE, max |e| within 0.02 rad / 5 mm / 5 mm, at most 2 valve
    entries into open per segment and actuator. Then the paper's method (the crane file's
    controller, set at runtime) on a second list: still within 0.04 rad / 0.01 m, and the
    preset's RMS du/dt of the valve inputs at most half the paper method's, and its plan within
    1.05 of the paper's planner. (Before the valve
    hold in the direction of motion the main's 5 mm and the 2 entries were a known defect here:
    main 4.3-5.2 mm, 3 and 7 entries in runs with setpoint-stream stalls.)"""
    from kbcrane_base.params_file import load_node_params
    from kbcrane_base.share import config_file
    from kbcrane_path.planner import PlannerConfig, plan_waypoints

    rng = np.random.default_rng(1717)
    sim = load_node_params("kbcrane_sim_node")
    off_out, off_in = rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.03, 0.03, 3)
    mismatched = {
        "payload_mass": 300.0,
        "valve_deadband_out": [float(v) for v in np.add(sim["valve_deadband_out"], off_out)],
        "valve_deadband_in": [float(v) for v in np.add(sim["valve_deadband_in"], off_in)],
        **{k: [float(v) * 1.3 for v in sim[k]] for k in ("friction_static", "friction_coulomb", "friction_viscous")},
    }
    preset = load_node_params("kbcrane_control_node", config_file("beyond_paper.yaml"), include_shared=False)
    paper = load_node_params("kbcrane_control_node")
    # A seeded list of two waypoints for the preset, then one more for the paper's method.
    wps = _seeded_steps(rng, np.array([0.3, 0.1, 0.1]), 3)  # short moves: the test's time budget
    wps1, wps2 = wps[:2], wps[2:]

    graph = Graph(tmp_path, overrides={"sim": mismatched, "control": preset})
    try:
        rec = graph.start_recorder(tmp_path / "run.mcap")
        with e2e_client(graph.ns) as client:
            wait_graph_ready(client, graph)
            res = move_to_done(client, wps1, margin=15.0)
            client.spin_for(1.5)  # the preset's window (the plan + 1 s) ends before the switch
            # The paper's method on the same crane: the crane file's controller values.
            # Every option beyond the paper off (the adaptation's bound is unused without its rate).
            back = {"k_p": paper["k_p"]} | {k: [v] * 3 for k, v in OPTIONS_OFF.items()}
            set_res = client.set_parameters("kbcrane_control_node", back)
            assert set_res.success, set_res.message
            res2 = client.move(wps2)
            assert res2.accepted, res2.message
            final2 = client.wait_done(res2.goal_id, timeout=res2.duration + 15.0)
            print("paper's method on the mismatched crane:", final2.describe())
        rec.signal(signal.SIGINT)
        rec.proc.wait(15)
        assert graph.all_alive(), graph.logs()
    finally:
        graph.stop()
    run = load_run(tmp_path / "run.mcap")
    moving1 = run.sp_t[run.sp_moving.astype(bool) & (run.sp_goal == res.goal_id)]
    e1, entries1, stalls1, dudt1 = _goal_figures(run, res.goal_id, SIM_START, wps1, float(moving1[-1]) + 1.0)
    print("preset: max |e|", e1, "valve entries per segment", entries1.tolist())
    e2, entries2, _, dudt2 = _goal_figures(run, res2.goal_id, np.array(wps1[-1]), wps2, float(run.cmd_t[-1]))
    print("paper's method: max |e|", e2, "valve entries per segment", entries2.tolist())
    # Issue 17's limits for the preset; its RMS du/dt against the paper's method on the same
    # crane (on the second list: the paper's valves chatter there, 12-49 entries per segment).
    assert e1[0] <= 0.02 and e1[1] <= 0.005 and e1[2] <= 0.005, e1
    assert entries1.max() <= 2, (entries1.tolist(), f"{stalls1} setpoint-stream gaps >= 15 ms")
    # The plan the path node made for the preset's goal against the paper's (the crane file's) planner.
    paper_plan = plan_waypoints(SIM_START, wps1, PlannerConfig.from_params(load_node_params("kbcrane_path_node")))
    assert res.duration <= 1.05 * paper_plan.duration, (res.duration, paper_plan.duration)
    assert np.all(dudt1 <= 0.5 * dudt2), (dudt1, dudt2)
    assert e2[0] <= 0.04 and e2[1] <= 0.01 and e2[2] <= 0.01, e2


def test_hanging_load_a_quarter_of_the_papers_sway_on_a_random_list(ros_isolated, tmp_path):
    """Issue 18 on the sim graph: 200 kg on a 3 m rope, a seeded random list of two waypoints
    from the sim's initial position, once with the paper's method (the crane file: its segments,
    Table 4's controller) and once with the hanging-load preset (hanging_load.yaml), each on a
    graph of its own so that both start with the rope at rest. From the recorded payload_state:
    the preset's worst sway at the waypoints and after the goal at most a quarter of the
    paper's; its plan at most 1.2 times the paper's; both within the paper's tracking bounds
    (0.04 rad, 0.01 m). ROS-free, the same list gives 0.10 / 0.12 of the paper's; such short
    lists meet the quarter 4 times in 8, and draws of 6 lists across the whole position box 16
    times in 21 (bench/results.md 'Hanging payload', README 'Hanging payload': the limits).
    The booms' moves are small so that the paper's method tracks within 2.5 mm, half its
    resume_tolerance: a 2-core machine that stalls the graph for a few 20 ms state timeouts
    in a row (seen once, on a list with 4.8 mm) leaves the controller NEUTRAL and the goal
    aborted on path_tolerance, by design."""
    import dataclasses

    from kbcrane_base.params_file import load_node_params
    from kbcrane_base.share import config_file
    from kbcrane_cli.summary import summarize, sway_figures
    from kbcrane_path.planner import PlannerConfig, pendulum_period, plan_waypoints

    rope, settle = 3.0, 7.5  # [m], [s] after the goal: over two pendulum periods
    # moderate moves: the test's time budget
    wps = _seeded_steps(np.random.default_rng(8), np.array([0.8, 0.06, 0.06]), 2)
    on_rope = {"rope_length": rope}
    preset = {node: load_node_params(f"kbcrane_{node}_node", config_file("hanging_load.yaml"), include_shared=False)
              for node in ("path", "control")}
    runs = {
        "paper": {"sim": {**on_rope, "payload_mass": 200.0}, "path": on_rope, "control": on_rope},
        "preset": {"sim": {**on_rope, "payload_mass": 200.0}, "path": {**preset["path"], **on_rope},
                   "control": {**preset["control"], **on_rope}},
    }
    figures = {}
    for name, overrides in runs.items():
        out = tmp_path / name
        out.mkdir()
        graph = Graph(out, overrides=overrides)
        try:
            rec = graph.start_recorder(out / "run.mcap")
            with e2e_client(graph.ns) as client:
                wait_graph_ready(client, graph)
                res = move_to_done(client, wps, margin=15.0)
                client.spin_for(settle)
            rec.signal(signal.SIGINT)
            rec.proc.wait(15)
            assert graph.all_alive(), graph.logs()
        finally:
            graph.stop()
        run = load_run(out / "run.mcap")
        moving = run.sp_t[run.sp_moving.astype(bool) & (run.sp_goal == res.goal_id)]
        t0 = float(moving[0])
        x0 = run.state_x[np.searchsorted(run.state_t, t0) - 1]  # where the path node planned from
        cfg = PlannerConfig.from_params(load_node_params("kbcrane_path_node"))
        if name == "preset":
            cfg = PlannerConfig.from_params({**load_node_params("kbcrane_path_node"), **preset["path"]})
        plan = plan_waypoints(x0, wps, dataclasses.replace(cfg, rope_length=rope))
        assert res.duration == pytest.approx(plan.duration, abs=0.05), (res.duration, plan.duration)
        arrivals = t0 + np.cumsum(plan.segment_times)
        at_wp, after = sway_figures(run.payload_t, run.payload_x, run.payload_v, arrivals, t0 + plan.duration,
                                    pendulum_period(rope))
        summary = summarize(run.names, run.sp_t, run.sp_x, run.state_t, run.state_x, run.cmd_t, run.cmd_u,
                            run.cmd_u_raw, window=(t0, t0 + plan.duration + 1.0))
        e = np.array([s.max_abs_e for s in summary.actuators])
        figures[name] = {"duration": res.duration, "at_waypoints": at_wp, "after_goal": after, "max_abs_e": e}
        print(f"{name}: plan {res.duration:.2f} s, sway at the waypoints {at_wp:.4f} rad, after the goal "
              f"{after:.4f} rad, max|e| {e.round(4).tolist()}")
    paper, mine = figures["paper"], figures["preset"]
    for name, f in figures.items():
        assert f["max_abs_e"][0] < 0.04 and np.all(f["max_abs_e"][1:] < 0.01), (name, f["max_abs_e"])
    assert mine["duration"] <= 1.2 * paper["duration"], (mine["duration"], paper["duration"])
    assert mine["at_waypoints"] <= 0.25 * paper["at_waypoints"], (mine, paper)
    assert mine["after_goal"] <= 0.25 * paper["after_goal"], (mine, paper)

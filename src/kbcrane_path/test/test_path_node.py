"""kbcrane_path_node as its own process, driven from this process over real DDS (rclpy).

A fake crane here publishes actuator_state that follows the published setpoints (perfect
tracking, or with an offset, or not at all) at 100 Hz, and records setpoints and path_status.
Covers: a goal with no state, accept / reject with their messages, the setpoint stream (hold,
moving, stamps, exact arrival), stop, preemption by controlled stop, the action with feedback,
success and cancel, goal supervision (path tolerance, stale state, goal tolerance: ABORTED with
the message, the hold at the measured position, diagnostics counts), and a bad configuration
ending the process with a clear error and exit code 2.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from kbcrane_base.params_file import load_node_params
from kbcrane_base.share import default_crane_file
from kbcrane_path.planner import PlannerConfig, pendulum_period, plan_waypoints

CFG = PlannerConfig.from_params(load_node_params("kbcrane_path_node"))
NAMES = list(CFG.limits.names)
START = [0.0, 1.50, 1.40]
SECTION = "/**/kbcrane_path_node"


class FakeCrane:
    """actuator_state that follows the setpoints; records setpoints and path_status."""

    def __init__(self, tn, start: list[float]) -> None:
        from rclpy.action import ActionClient
        from sensor_msgs.msg import JointState
        from std_srvs.srv import Trigger

        from kbcrane_base.qos import STATUS_QOS, STREAM_QOS
        from kbcrane_msgs.action import FollowWaypoints
        from kbcrane_msgs.msg import ActuatorSetpoint, PathStatus
        from kbcrane_msgs.srv import MoveWaypoints

        self.tn = tn
        node = tn.node
        self.position = list(start)
        self.publishing = False
        self.follow = True
        self.offset = [0.0] * len(start)  #: measured = setpoint + offset while following
        self.velocity = [0.0] * len(start)  #: measured velocity = the setpoint's while following
        self.velocity_offset = [0.0] * len(start)
        self.setpoints: list[tuple[int, list[float], list[float], int, int, bool]] = []
        self.statuses: list[tuple[int, int, str, int, int]] = []
        self._js = JointState(name=NAMES, position=list(start))
        self._state_pub = node.create_publisher(JointState, "actuator_state", STREAM_QOS)
        node.create_subscription(ActuatorSetpoint, "setpoint", self._on_setpoint, STREAM_QOS)
        node.create_subscription(PathStatus, "path_status", self._on_status, STATUS_QOS)
        node.create_timer(0.01, self._publish)
        self.move = node.create_client(MoveWaypoints, "move_waypoints")
        self.stop = node.create_client(Trigger, "stop")
        self.action = ActionClient(node, FollowWaypoints, "follow_waypoints")
        self.MoveWaypoints, self.Trigger, self.FollowWaypoints = MoveWaypoints, Trigger, FollowWaypoints

    def _publish(self) -> None:
        if self.publishing:
            self._js.position = self.position
            self._js.velocity = [v + o for v, o in zip(self.velocity, self.velocity_offset)]
            self._js.header.stamp = self.tn.node.get_clock().now().to_msg()
            self._state_pub.publish(self._js)

    def _on_setpoint(self, msg) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        pos = list(msg.position)
        self.setpoints.append((stamp, pos, list(msg.velocity), msg.goal_id, msg.segment, msg.moving))
        if self.follow:
            self.position = [p + o for p, o in zip(pos, self.offset)]
            self.velocity = list(msg.velocity)

    def _on_status(self, msg) -> None:
        self.statuses.append((msg.state, msg.goal_id, msg.message, msg.segment, msg.segment_count))

    def request(self, waypoints: list[list[float]], speed_scale: float = 0.0):
        from kbcrane_msgs.msg import Waypoint

        req = self.MoveWaypoints.Request()
        req.waypoints = [Waypoint(position=[float(v) for v in w]) for w in waypoints]
        req.speed_scale = speed_scale
        return self.tn.call(self.move, req)

    def action_goal(self, waypoints: list[list[float]], feedback: list):
        from kbcrane_msgs.msg import Waypoint

        goal = self.FollowWaypoints.Goal()
        goal.waypoints = [Waypoint(position=[float(v) for v in w]) for w in waypoints]
        assert self.action.wait_for_server(timeout_sec=10.0)
        fut = self.action.send_goal_async(goal, feedback_callback=lambda fb: feedback.append(fb.feedback))
        assert self.tn.spin_until(fut.done, 10.0)
        return fut.result()

    def wait_status(self, state: int, goal_id: int, timeout: float) -> tuple[int, int, str, int, int]:
        found: list = []

        def seen() -> bool:
            found[:] = [s for s in self.statuses if s[0] == state and s[1] == goal_id]
            return bool(found)

        assert self.tn.spin_until(seen, timeout), f"no status {state} for goal {goal_id}; got {self.statuses[-5:]}"
        return found[0]

    def wait_setpoints(self, timeout: float = 10.0) -> None:
        assert self.tn.spin_until(lambda: len(self.setpoints) > 20, timeout), "no setpoints"


def params_with(tmp_path: Path, **changes: object) -> Path:
    doc = yaml.safe_load(default_crane_file().read_text())
    doc[SECTION]["ros__parameters"].update(changes)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.fixture
def crane_node(launch, test_node, tmp_path):
    """Start the node (optionally with changed parameters) and a fake crane in this process."""

    def _start(**params: object) -> tuple[object, FakeCrane]:
        proc = launch("kbcrane_path_node", ns="/kbcrane", params=params_with(tmp_path, **params))
        crane = FakeCrane(test_node, START)
        assert crane.move.wait_for_service(timeout_sec=15.0), proc.log_text()
        return proc, crane

    return _start


def test_goals_over_the_service(crane_node, capsys) -> None:
    proc, crane = crane_node()
    # 1. no actuator_state yet: rejected with the reason, no setpoint published
    resp = crane.request([[0.1, 1.5, 1.4]])
    assert not resp.accepted and "no actuator_state within 0.5 s" in resp.message
    crane.wait_status(5, 0, 5.0)  # REJECTED
    feedback: list = []
    handle = crane.action_goal([[0.1, 1.5, 1.4]], feedback)
    assert not handle.accepted
    assert crane.setpoints == []
    # 2. with state: the hold setpoint at the measured position
    crane.publishing = True
    crane.wait_setpoints()
    _t, pos, vel, gid, _seg, moving = crane.setpoints[-1]
    assert pos == START and vel == [0.0] * 3 and gid == 0 and not moving
    # 3. rejects name the waypoint and the problem
    cases = [
        ([[0.1, 1.5, 1.4], [0.0, 1.9, 1.4]], "waypoint 1: main = 1.9 m is above position_max 1.68 m"),
        ([[0.1, 1.5]], "waypoint 0 has 2 values, expected 3"),
        ([], "waypoint list is empty"),
        ([[0.1, math.nan, 1.4]], "waypoint 0: main is NaN"),
    ]
    for wps, message in cases:
        resp = crane.request(wps)
        assert not resp.accepted and message in resp.message, resp.message
    resp = crane.request([[0.1, 1.5, 1.4]], speed_scale=1.5)
    assert not resp.accepted and "speed_scale must be in (0, 1], got 1.5" in resp.message
    # 4. accepted: planned from the measured position, exactly the core's plan
    wps = [[0.05, 1.52, 1.39], [0.02, 1.51, 1.41]]
    expected = plan_waypoints(START, wps, CFG)
    resp = crane.request(wps)
    assert resp.accepted and resp.goal_id == 1, resp.message
    assert resp.duration == pytest.approx(expected.duration, rel=1e-12)
    assert "goal 1: 2 waypoints" in resp.message
    # `kbcrane plan` (offline, the same parameters file) predicts what the node answered.
    assert _plan_command(["--from", ",".join(map(str, START)), "--json", *(",".join(map(str, w)) for w in wps)]) == 0
    assert json.loads(capsys.readouterr().out)["duration"] == pytest.approx(resp.duration, rel=1e-12)
    crane.wait_status(1, 1, 5.0)  # MOVING
    done = crane.wait_status(3, 1, expected.duration + 5.0)  # DONE
    assert done[3] == 1 and done[4] == 2
    crane.tn.spin_for(0.3)
    sps = [s for s in crane.setpoints if s[3] == 1]
    moving = [s for s in sps if s[5]]
    assert moving and {s[4] for s in moving} == {0, 1}
    stamps = np.array([s[0] for s in crane.setpoints], dtype=np.int64)
    assert np.all(np.diff(stamps) > 0)
    span = (stamps[-1] - stamps[0]) / 1e9
    assert len(stamps) / span > 50.0  # a stream, not a trickle (the rate itself is benched)
    # exact arrival, then the hold of the last waypoint, not moving
    assert sps[-1][1] == wps[-1] and sps[-1][2] == [0.0] * 3 and not sps[-1][5]
    # the speed scale of the message (0 = 1) reaches the planner
    resp = crane.request([[0.10, 1.52, 1.41]], speed_scale=0.5)
    assert resp.accepted
    assert resp.duration == pytest.approx(plan_waypoints(wps[-1], [[0.10, 1.52, 1.41]], CFG, 0.5).duration, rel=1e-9)
    # parameters are read at start: a change is refused by name, not accepted and ignored
    res = crane.tn.set_parameter("/kbcrane/kbcrane_path_node", "publish_rate_hz", 250.0)
    assert not res.successful and res.reason == "'publish_rate_hz' is read at start only; restart the node to change it"
    # ... but for the rope's (issue #18: a winch), which the next goal plans with.
    node = "/kbcrane/kbcrane_path_node"
    res = crane.tn.set_parameter(node, "rope_length", -1.0)
    assert not res.successful and "rope_length" in res.reason
    assert crane.tn.set_parameter(node, "rope_length", 3.0).successful
    res = crane.tn.set_parameter(node, "sway_time_factor", 0.5)
    assert not res.successful and "sway_time_factor must be >= 1" in res.reason, res.reason
    assert crane.tn.set_parameter(node, "sway_time_factor", 1.3).successful
    assert crane.tn.set_parameter(node, "sway_suppression", True).successful
    resp = crane.request([[0.12, 1.50, 1.40]])  # preempts goal 2: planned from where its stop ends
    # zvd (the crane file's sway_method) adds one pendulum period per segment, whatever the start.
    period = pendulum_period(3.0)
    assert resp.accepted and f"{period:.3f} s of it for sway suppression" in resp.message, resp.message
    assert proc.alive


def _plan_command(argv: list[str]) -> int:
    """``kbcrane plan ARGV`` as the command line runs it: this package's subcommand, parsed by its
    own arguments (the command line package is not needed to test it)."""
    import argparse
    import threading

    from kbcrane_path.plan_command import PLAN

    parser = argparse.ArgumentParser(prog="kbcrane plan")
    parser.add_argument("--ns")
    PLAN.add_arguments(parser)
    return PLAN.run(parser.parse_args(argv), threading.Event())


@pytest.mark.slow  # goals stopped and preempted on a running node: about 10 s
def test_stop_and_preemption(crane_node) -> None:
    proc, crane = crane_node()
    crane.publishing = True
    crane.wait_setpoints()
    resp = crane.request([[1.2, 1.6, 1.5]])  # about 21 s
    assert resp.accepted and resp.goal_id == 1
    crane.tn.spin_for(2.0)
    resp = crane.request([[-0.5, 1.45, 1.35]])
    assert resp.accepted and resp.goal_id == 2, resp.message
    assert "after a controlled stop of goal 1" in resp.message
    crane.wait_status(2, 1, 3.0)  # STOPPING
    aborted = crane.wait_status(4, 1, 10.0)
    assert "preempted by goal 2" in aborted[2]
    crane.wait_status(1, 2, 3.0)
    crane.tn.spin_for(1.0)
    stop = crane.tn.call(crane.stop, crane.Trigger.Request())
    assert stop.success and "goal 2: stopping" in stop.message, stop.message
    aborted = crane.wait_status(4, 2, 10.0)
    assert "stopped by the stop service" in aborted[2]
    crane.tn.spin_for(0.5)
    sps = crane.setpoints
    stamps = np.array([s[0] for s in sps], dtype=np.int64) / 1e9
    pos = np.array([s[1] for s in sps])
    vel = np.array([s[2] for s in sps])
    # one continuous stream through the preemption and the stop (gaps from lost samples are
    # covered by the time between stamps)
    v_top = np.maximum(CFG.v_limit(np.ones(3, dtype=bool)), CFG.v_limit(np.zeros(3, dtype=bool)))
    dt = np.diff(stamps)[:, None]
    assert np.all(np.abs(np.diff(pos, axis=0)) <= v_top * dt * 1.01 + 1e-9)
    a_top = np.maximum(CFG.a_limit(np.ones(3, dtype=bool)), CFG.a_limit(np.zeros(3, dtype=bool)))
    dv = np.abs(np.diff(vel, axis=0))
    bad = np.nonzero(np.any(dv > a_top * dt * 1.01 + 1e-9, axis=1))[0]
    assert bad.size == 0, [(int(i), sps[i][2:], sps[i + 1][2:], float(dt[i, 0])) for i in bad[:5]]
    # holding the stop's end point, no longer moving
    tail = sps[-20:]
    assert all(not s[5] and s[1] == tail[-1][1] and s[2] == [0.0] * 3 for s in tail)
    idle = crane.tn.call(crane.stop, crane.Trigger.Request())
    assert idle.success and idle.message.startswith("idle: holding")
    assert proc.alive


def test_action_feedback_success_and_cancel(crane_node) -> None:
    proc, crane = crane_node()
    crane.publishing = True
    crane.wait_setpoints()
    feedback: list = []
    handle = crane.action_goal([[0.04, 1.51, 1.41]], feedback)
    assert handle.accepted
    res_fut = handle.get_result_async()
    assert crane.tn.spin_until(res_fut.done, 15.0)
    res = res_fut.result()
    assert res.status == 4 and res.result.success, res.result.message  # STATUS_SUCCEEDED
    assert len(res.result.final_error) == 3 and max(abs(e) for e in res.result.final_error) < 1e-3
    assert feedback and feedback[-1].segment_count == 1 and 0.0 <= feedback[-1].progress <= 1.0
    assert len(feedback[-1].position_error) == 3
    # a long goal, canceled: a controlled stop, the result says canceled
    feedback.clear()
    handle = crane.action_goal([[1.2, 1.6, 1.5]], feedback)
    assert handle.accepted
    assert crane.tn.spin_until(lambda: len(feedback) >= 3, 5.0)
    cancel = handle.cancel_goal_async()
    assert crane.tn.spin_until(cancel.done, 5.0)
    assert len(cancel.result().goals_canceling) == 1
    res_fut = handle.get_result_async()
    assert crane.tn.spin_until(res_fut.done, 15.0)
    res = res_fut.result()
    assert res.status == 5 and not res.result.success  # STATUS_CANCELED
    assert "canceled" in res.result.message
    crane.tn.spin_for(0.3)
    assert not crane.setpoints[-1][5]
    assert proc.alive


def _diagnostic_values(crane: FakeCrane, keys: tuple[str, ...], timeout: float = 3.0) -> dict[str, str]:
    """The newest /diagnostics values of the path node (published at 1 Hz)."""
    from diagnostic_msgs.msg import DiagnosticArray

    seen: dict[str, str] = {}

    def on_diag(msg) -> None:
        for status in msg.status:
            if "kbcrane_path_node" in status.name:
                seen.update({kv.key: kv.value for kv in status.values})

    sub = crane.tn.node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    crane.tn.spin_until(lambda: all(k in seen for k in keys), timeout)
    crane.tn.node.destroy_subscription(sub)
    return seen


def _tail_since(crane: FakeCrane, t_ns: int) -> list:
    return [s for s in crane.setpoints if s[0] >= t_ns]


@pytest.mark.slow  # a node process, goals and their supervision: 10-14 s
def test_goal_supervision_across_processes(crane_node) -> None:
    """The crane stops following mid-goal -> ABORTED naming main, then the setpoint holds where the
    crane is (so a controller that went neutral can resume); stale state -> ABORTED, hold, re-anchor
    on return; an offset at the end -> the action fails on the goal tolerance after goal_time."""
    proc, crane = crane_node(path_tolerance=[0.1, 0.01, 0.03], goal_time=0.5,
                             stopped_velocity_tolerance=[0.0, 0.002, 0.0])
    crane.publishing = True
    crane.wait_setpoints()
    # 1. path tolerance: main at cruise (0.0256 m/s) when the crane freezes; 0.01 m after ~0.4 s.
    resp = crane.request([[0.0, 1.66, 1.40]])
    assert resp.accepted, resp.message
    crane.tn.spin_for(2.5)
    crane.follow = False
    frozen = list(crane.position)
    aborted = crane.wait_status(4, 1, 3.0)
    assert "goal 1: path tolerance exceeded on main: |e| = 0.01" in aborted[2] and "m > 0.01 m" in aborted[2], aborted
    t_abort = time.time_ns()
    crane.tn.spin_for(0.3)
    tail = _tail_since(crane, t_abort)
    assert len(tail) > 20
    for _stamp, pos, vel, gid, _seg, moving in tail:
        np.testing.assert_allclose(pos, frozen, atol=1e-9)  # the published (measured) position
        assert vel == [0.0] * 3 and gid == 1 and not moving
    # 2. stale state: the state stream stops mid-goal -> ABORTED after state_timeout, the last
    #    setpoint is held; the state returns elsewhere -> the hold moves there. A slew move, still
    #    accelerating: the setpoint outruns the last measurement by ~0.01 rad in 0.5 s, far inside
    #    path_tolerance (a faster axis would trip that first, with the same safe outcome).
    crane.follow = True
    resp = crane.request([[0.3, frozen[1], frozen[2]]])
    assert resp.accepted and resp.goal_id == 2, resp.message
    crane.tn.spin_for(1.5)
    crane.publishing = False
    aborted = crane.wait_status(4, 2, 3.0)
    assert "> state_timeout 0.5 s); holding the last setpoint until it returns" in aborted[2], aborted
    crane.tn.spin_for(0.3)
    held = _tail_since(crane, time.time_ns() - 200_000_000)
    assert held and all(s[1] == held[-1][1] and s[2] == [0.0] * 3 and not s[5] for s in held)
    crane.follow = False
    crane.position = [held[-1][1][0], held[-1][1][1] - 0.002, held[-1][1][2]]
    crane.publishing = True
    assert crane.tn.spin_until(lambda: crane.setpoints[-1][1] == crane.position, 2.0), crane.setpoints[-1]
    # 3. goal tolerance over the action: main tracks 5 mm off (inside path_tolerance 0.01 m, outside
    #    goal_tolerance 0.003 m) -> settling, then ABORTED after goal_time 0.5 s; result says why.
    crane.follow = True
    crane.offset = [0.0, 0.005, 0.0]
    target = [crane.position[0], crane.position[1] + 0.01, crane.position[2]]
    feedback: list = []
    handle = crane.action_goal([target], feedback)
    assert handle.accepted
    res_fut = handle.get_result_async()
    assert crane.tn.spin_until(res_fut.done, 15.0)
    res = res_fut.result()
    assert res.status == 6 and not res.result.success, res  # STATUS_ABORTED
    assert ("goal 3: goal tolerance not reached within goal_time 0.5 s on main: |e| = 0.005 m > 0.003 m"
            in res.result.message), res.result.message
    assert res.result.final_error[1] == pytest.approx(-0.005, abs=1e-6)
    assert any(s[0] == 1 and s[1] == 3 and "settling" in s[2] for s in crane.statuses)
    status = crane.wait_status(4, 3, 2.0)
    assert status[2] == res.result.message
    crane.tn.spin_for(0.2)
    assert crane.setpoints[-1][1] == target and not crane.setpoints[-1][5]  # the waypoint stays held
    keys = ("path_tolerance_aborts", "state_timeout_aborts", "goal_tolerance_aborts")
    diag = _diagnostic_values(crane, keys)
    assert [diag.get(k) for k in keys] == ["1", "1", "1"], diag
    assert diag["last_abort"] == res.result.message
    # 4. standstill (stopped_velocity_tolerance, main only): at the waypoint but main's measured
    #    velocity 0.01 m/s -> settling, naming it; once it reads 0 -> DONE, "and stopped".
    crane.offset = [0.0, 0.0, 0.0]
    crane.velocity_offset = [0.0, 0.01, 0.0]
    resp = crane.request([[target[0], target[1] - 0.01, target[2]]])
    assert resp.accepted and resp.goal_id == 4, resp.message
    assert crane.tn.spin_until(lambda: any(s[1] == 4 and "settling" in s[2] for s in crane.statuses), 10.0)
    settling = next(s for s in crane.statuses if s[1] == 4 and "settling" in s[2])
    # (|v| = 0.01 m/s plus the last sample's setpoint velocity, which the fake crane copies)
    assert settling[2].startswith("goal 4: settling, within goal_tolerance, main still moving: |v| = 0.0"), settling
    assert settling[2].endswith(" m/s > 0.002 m/s"), settling
    crane.velocity_offset = [0.0, 0.0, 0.0]
    done = crane.wait_status(3, 4, 2.0)
    assert "(within goal_tolerance and stopped" in done[2], done
    assert proc.alive


def test_a_burst_of_goals_while_the_node_stalls_is_answered_in_full(crane_node) -> None:
    """A goal storm or a stall of the path process (CPU starved, SIGSTOP here) must not lose
    requests: every one sent through a client with the kbcrane service QoS gets its reply.
    (With ROS's default service QoS, KEEP_LAST 10, the node's request reader keeps only the
    newest 10 of a burst and the others' callers wait in vain.)"""
    import signal

    from kbcrane_base.qos import SERVICE_QOS
    from kbcrane_msgs.msg import Waypoint
    from kbcrane_msgs.srv import MoveWaypoints

    proc, crane = crane_node()
    crane.publishing = True
    crane.wait_setpoints()
    client = crane.tn.node.create_client(MoveWaypoints, "move_waypoints", qos_profile=SERVICE_QOS)
    assert client.wait_for_service(timeout_sec=10.0)
    burst = 40
    proc.signal(signal.SIGSTOP)
    try:
        futures = []
        for k in range(burst):
            req = MoveWaypoints.Request()
            req.waypoints = [Waypoint(position=[0.001 * k, 1.5, 1.4])]
            futures.append(client.call_async(req))
        crane.tn.spin_for(0.5)
    finally:
        proc.signal(signal.SIGCONT)
    assert crane.tn.spin_until(lambda: all(f.done() for f in futures), 20.0), (
        f"{sum(not f.done() for f in futures)} of {burst} requests never answered")
    replies = [f.result() for f in futures]
    assert all(r.accepted or r.message for r in replies)
    assert max(r.goal_id for r in replies if r.accepted) >= burst - 1  # each accepted in turn
    assert proc.alive


@pytest.mark.parametrize(
    "change, message",
    [({"publish_rate_hz": -5.0}, "publish_rate_hz"), ({"area_in": [1.0, 2.0]}, "area_in has 2 values, expected 3")],
)
def test_bad_configuration_exits_with_code_2(launch, tmp_path, change: dict, message: str) -> None:
    proc = launch("kbcrane_path_node", ns="/kbcrane", params=params_with(tmp_path, **change))
    end = time.monotonic() + 15.0
    while proc.alive and time.monotonic() < end:
        time.sleep(0.05)
    assert not proc.alive
    assert proc.proc.returncode == 2
    assert "configuration error" in proc.log_text() and message in proc.log_text()


def test_two_cranes_by_namespace(launch, test_node, tmp_path) -> None:
    """All names are relative: two nodes in /crane1 and /crane2 do not see each other."""
    from sensor_msgs.msg import JointState

    from kbcrane_base.qos import STREAM_QOS
    from kbcrane_msgs.msg import ActuatorSetpoint, Waypoint
    from kbcrane_msgs.srv import MoveWaypoints

    params = params_with(tmp_path)
    procs = [launch("kbcrane_path_node", ns=f"/crane{i}", params=params, name=f"path{i}") for i in (1, 2)]
    node = test_node.node
    state = node.create_publisher(JointState, "/crane1/actuator_state", STREAM_QOS)
    js = JointState(name=NAMES, position=START)
    node.create_timer(0.01, lambda: state.publish(js))
    seen = {1: 0, 2: 0}
    for i in (1, 2):
        node.create_subscription(ActuatorSetpoint, f"/crane{i}/setpoint", lambda _m, i=i: seen.__setitem__(i, seen[i] + 1),
                                 STREAM_QOS)
    clients = {i: node.create_client(MoveWaypoints, f"/crane{i}/move_waypoints") for i in (1, 2)}
    assert test_node.spin_until(lambda: seen[1] > 20, 15.0), procs[0].log_text()
    req = MoveWaypoints.Request()
    req.waypoints = [Waypoint(position=[0.01, 1.5, 1.4])]
    assert test_node.call(clients[1], req).accepted
    second = test_node.call(clients[2], req)
    assert not second.accepted and "no actuator_state" in second.message
    assert seen[2] == 0

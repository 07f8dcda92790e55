"""The path node's goal state machine, driven tick by tick on a synthetic clock (no ROS)."""

from __future__ import annotations

import numpy as np
import pytest
from kbcrane_path.executive import Goal, PathExecutive, PathState
from kbcrane_path.params_file import load_node_params
from kbcrane_path.planner import PlannerConfig, plan_waypoints

CFG = PlannerConfig.from_params(load_node_params("kbcrane_path_node"))
MS = 1_000_000  # ns
START = np.array([-1.0, 1.40, 1.30])
FAR = [[1.0, 1.60, 1.50]]


class Clock:
    """Ticks the executive every 1 ms and records what it would publish."""

    def __init__(self, ex: PathExecutive, t_ns: int = 10_000 * MS) -> None:
        self.ex = ex
        self.t = t_ns
        self.pos = np.zeros(3)
        self.vel = np.zeros(3)
        self.log: list[tuple[int, np.ndarray, np.ndarray, int, int, bool]] = []

    def run(self, ms: int) -> None:
        for _ in range(ms):
            self.t += MS
            if self.ex.tick(self.t, self.pos, self.vel):
                self.log.append((self.t, self.pos.copy(), self.vel.copy(), self.ex.goal_id, self.ex.segment, self.ex.moving))

    def events(self) -> list[tuple[PathState, int]]:
        out = [(e.state, e.goal.goal_id) for e in self.ex.events]
        self.ex.events.clear()
        return out


def held(clock: Clock) -> Clock:
    clock.ex.init_hold(START)
    clock.run(2)
    return clock


def test_nothing_published_before_state_then_hold() -> None:
    clock = Clock(PathExecutive(CFG))
    clock.run(5)
    assert clock.log == []
    assert clock.ex.snapshot.plan is None
    held(clock)
    assert np.array_equal(clock.log[-1][1], START) and not clock.log[-1][5] and clock.log[-1][3] == 0
    clock.ex.init_hold(START + 0.1)  # ignored once a setpoint exists
    clock.run(2)
    assert np.array_equal(clock.log[-1][1], START)


def test_goal_runs_to_done_and_holds_the_last_waypoint() -> None:
    notified = []
    clock = held(Clock(PathExecutive(CFG, notify=lambda: notified.append(1))))
    plan = plan_waypoints(START, [[-0.99, 1.401, 1.30], [-0.98, 1.40, 1.301]], CFG)
    clock.ex.start(Goal(1, plan))
    clock.run(int(plan.duration * 1000) + 20)
    assert clock.events() == [(PathState.MOVING, 1), (PathState.DONE, 1)]
    assert notified
    _t, pos, vel, gid, seg, moving = clock.log[-1]
    assert np.array_equal(pos, plan.end) and np.all(vel == 0.0) and gid == 1 and seg == 1 and not moving
    assert clock.ex.snapshot.state == PathState.IDLE
    # the published samples are the plan's samples
    t0 = clock.ex.snapshot.t0_ns  # unchanged hold of the finished plan
    mid = [row for row in clock.log if row[5]][10]
    np.testing.assert_array_equal(mid[1], plan.sample((mid[0] - t0) / 1e9)[0])


def test_stop_is_continuous_decelerates_and_holds() -> None:
    clock = held(Clock(PathExecutive(CFG)))
    plan = plan_waypoints(START, FAR, CFG)
    goal = Goal(1, plan)
    clock.ex.start(goal)
    clock.run(8000)  # on the plateau of the slew
    ticket = clock.ex.request_stop("stopped by test")
    assert not ticket.done.is_set()
    clock.run(1)
    assert ticket.done.is_set() and ticket.state_before == PathState.MOVING and ticket.stopped_goal == 1
    stop_tick = clock.log[-1]
    # the tick that computed the stop published exactly the old plan's state at that instant
    x_old, v_old, _ = plan.sample((stop_tick[0] - goal.started_ns) / 1e9)
    np.testing.assert_allclose(stop_tick[1], x_old, atol=1e-12)
    np.testing.assert_allclose(stop_tick[2], v_old, atol=1e-12)
    assert ticket.stop_duration == pytest.approx(6.0, abs=0.01)  # slew 0.08 rad/s at 0.08/6 rad/s^2
    clock.run(6100)
    assert clock.events() == [(PathState.MOVING, 1), (PathState.STOPPING, 1), (PathState.ABORTED, 1)]
    vel = np.array([row[2] for row in clock.log])
    dv = np.abs(np.diff(vel, axis=0)) / 1e-3
    assert np.all(dv <= CFG.a_limit(np.ones(3, dtype=bool)) * (1 + 1e-6) + 1e-9)
    assert np.array_equal(clock.log[-1][1], ticket.end) and np.all(clock.log[-1][2] == 0.0)
    assert not clock.log[-1][5]
    # a stop while idle changes nothing and says so
    idle = clock.ex.request_stop("again")
    clock.run(1)
    assert idle.state_before == PathState.IDLE and np.array_equal(idle.end, ticket.end)


def test_preemption_stops_then_starts_from_the_stop_end() -> None:
    clock = held(Clock(PathExecutive(CFG)))
    clock.ex.start(Goal(1, plan_waypoints(START, FAR, CFG)))
    clock.run(3000)
    ticket = clock.ex.request_stop("preempted by goal 2")
    clock.run(1)
    new = plan_waypoints(ticket.end, [[-0.5, 1.35, 1.25]], CFG)
    clock.ex.start(Goal(2, new))
    clock.run(3)
    assert clock.ex.snapshot.queued is not None and clock.ex.snapshot.state == PathState.STOPPING
    clock.run(int((ticket.stop_duration + new.duration) * 1000) + 50)
    assert clock.events() == [
        (PathState.MOVING, 1), (PathState.STOPPING, 1), (PathState.ABORTED, 1), (PathState.MOVING, 2), (PathState.DONE, 2),
    ]
    pos = np.array([row[1] for row in clock.log])
    vel = np.array([row[2] for row in clock.log])
    # one continuous stream: no jump in position or velocity anywhere
    v_max = CFG.v_limit(np.zeros(3, dtype=bool)) + CFG.v_limit(np.ones(3, dtype=bool))
    assert np.all(np.abs(np.diff(pos, axis=0)) <= v_max * 1e-3 + 1e-12)
    a_max = np.maximum(CFG.a_limit(np.ones(3, dtype=bool)), CFG.a_limit(np.zeros(3, dtype=bool)))
    assert np.all(np.abs(np.diff(vel, axis=0)) <= a_max * 1e-3 * (1 + 1e-6) + 1e-12)
    ids = [row[3] for row in clock.log]
    assert ids[-1] == 2 and np.array_equal(pos[-1], new.end)


def test_cancel_of_a_queued_goal_and_a_second_preemption() -> None:
    clock = held(Clock(PathExecutive(CFG)))
    clock.ex.start(Goal(1, plan_waypoints(START, FAR, CFG)))
    clock.run(3000)
    t1 = clock.ex.request_stop("preempted by goal 2")
    clock.run(1)
    clock.ex.start(Goal(2, plan_waypoints(t1.end, [[-0.5, 1.35, 1.25]], CFG)))
    clock.run(2)
    cancel = clock.ex.request_stop("canceled", goal_id=2)
    clock.run(1)
    assert cancel.dropped_goal == 2 and clock.ex.snapshot.state == PathState.STOPPING
    clock.ex.start(Goal(3, plan_waypoints(t1.end, [[-0.6, 1.35, 1.25]], CFG)))
    clock.run(2)
    clock.ex.start(Goal(4, plan_waypoints(t1.end, [[-0.7, 1.35, 1.25]], CFG)))  # replaces 3 in the queue
    clock.run(2)
    dropped = {e.goal.goal_id: e.message for e in clock.ex.events if e.state == PathState.ABORTED}
    assert dropped == {2: "goal 2: canceled before it started", 3: "goal 3: preempted by goal 4 before it started"}
    clock.events()
    clock.run(int(t1.stop_duration * 1000) + 10)
    assert clock.events() == [(PathState.ABORTED, 1), (PathState.MOVING, 4)]


def test_cancel_of_the_moving_goal_only() -> None:
    clock = held(Clock(PathExecutive(CFG)))
    clock.ex.start(Goal(7, plan_waypoints(START, FAR, CFG), source="action"))
    clock.run(2000)
    other = clock.ex.request_stop("canceled", goal_id=99)  # not this goal: nothing happens
    clock.run(1)
    assert clock.ex.snapshot.state == PathState.MOVING and other.stopped_goal == 0
    mine = clock.ex.request_stop("canceled", goal_id=7)
    clock.run(1)
    assert clock.ex.snapshot.state == PathState.STOPPING and mine.stopped_goal == 7
    clock.run(int(mine.stop_duration * 1000) + 5)
    ev = list(clock.ex.events)
    assert ev[-1].state == PathState.ABORTED and "canceled" in ev[-1].message


def test_goal_arriving_while_moving_is_queued_behind_a_stop() -> None:
    """Callers stop first; if a start still arrives while moving, the loop stops and queues it."""
    clock = held(Clock(PathExecutive(CFG)))
    clock.ex.start(Goal(1, plan_waypoints(START, FAR, CFG)))
    clock.run(1000)
    clock.ex.start(Goal(2, plan_waypoints(START, [[-0.9, 1.4, 1.3]], CFG)))
    clock.run(1)
    assert clock.ex.snapshot.state == PathState.STOPPING and clock.ex.snapshot.queued.goal_id == 2

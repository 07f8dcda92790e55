"""The path node's goal state machine, driven tick by tick on a synthetic clock (no ROS)."""

from __future__ import annotations

import numpy as np
import pytest

from kbcrane_base.params_file import load_node_params
from kbcrane_path.executive import AbortKind, Goal, PathExecutive, PathState, Tolerances
from kbcrane_path.planner import PlannerConfig, plan_waypoints

CFG = PlannerConfig.from_params(load_node_params("kbcrane_path_node"))
MS = 1_000_000  # ns
START = np.array([-1.0, 1.40, 1.30])
FAR = [[1.0, 1.60, 1.50]]


class Crane:
    """The measured side: follows the published setpoint one tick late unless frozen, plus an offset.

    ``publishing`` False: no new state, so its age grows (a stalled or e-stopped state source).
    """

    def __init__(self, start: np.ndarray) -> None:
        self.x = np.array(start, dtype=float)
        self.offset = np.zeros(3)
        #: measured velocity [rad/s, m/s] passed with the position; None = the state carries none
        self.velocity: np.ndarray | None = np.zeros(3)
        self.follow = True
        self.publishing = True
        self.last_ns = 0

    @property
    def measured(self) -> np.ndarray:
        return self.x + self.offset


class Clock:
    """Ticks the executive every 1 ms and records what it would publish."""

    def __init__(self, ex: PathExecutive, t_ns: int = 10_000 * MS, crane: Crane | None = None) -> None:
        self.ex = ex
        self.t = t_ns
        self.crane = crane
        self.pos = np.zeros(3)
        self.vel = np.zeros(3)
        self.log: list[tuple[int, np.ndarray, np.ndarray, int, int, bool]] = []

    def run(self, ms: int) -> None:
        crane = self.crane
        for _ in range(ms):
            self.t += MS
            if crane is None:
                ok = self.ex.tick(self.t, self.pos, self.vel)
            else:
                if crane.publishing:
                    crane.last_ns = self.t - MS  # one tick of transport
                ok = self.ex.tick(self.t, self.pos, self.vel, crane.measured, (self.t - crane.last_ns) / 1e9,
                                  crane.velocity)
            if ok:
                self.log.append((self.t, self.pos.copy(), self.vel.copy(), self.ex.goal_id, self.ex.segment, self.ex.moving))
                if crane is not None and crane.follow:
                    crane.x = self.pos.copy()

    def run_until(self, predicate, limit_ms: int) -> int:
        """Tick until ``predicate()`` holds; returns the ms it took (fails past ``limit_ms``)."""
        for ms in range(limit_ms):
            if predicate():
                return ms
            self.run(1)
        raise AssertionError(f"not within {limit_ms} ms; events {[(e.state, e.message) for e in self.ex.events]}")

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


# ---------------------------------------------------------------------- goal supervision
#: The crane file's supervision (config/hmf2020k4.yaml), written out so the tests read plainly.
TOL = Tolerances(path=(0.1, 0.03, 0.03), goal=(0.01, 0.003, 0.003), goal_time=3.0, state_timeout=0.5)
MAIN_ONLY = [[-1.0, 1.60, 1.40]]  # main 1.40 -> 1.60 m: ~9 s at the derated 0.0256 m/s


def supervised(tol: Tolerances = TOL) -> tuple[Clock, Crane]:
    crane = Crane(START)
    clock = Clock(PathExecutive(CFG, tolerances=tol), crane=crane)
    clock.ex.init_hold(START)
    clock.run(2)
    return clock, crane


def ended(clock: Clock) -> list:
    return [e for e in clock.ex.events if e.state in (PathState.DONE, PathState.ABORTED)]


def short_goal(tol: Tolerances = TOL) -> tuple[Clock, Crane, object]:
    """A supervised crane given a ~1 s goal (10 mrad, 10 mm, 5 mm) as goal 1."""
    clock, crane = supervised(tol)
    plan = plan_waypoints(START, [[-0.99, 1.41, 1.405]], CFG)
    clock.ex.start(Goal(1, plan))
    return clock, crane, plan


def aborted_after_goal_time(clock: Clock, plan) -> object:
    """Run past the plan's end until the goal ends: ABORTED exactly goal_time (3 s) later."""
    clock.run(round(plan.duration * 1000))
    took = clock.run_until(lambda: bool(ended(clock)), 5000)
    assert took == pytest.approx(3000, abs=3)
    (ev,) = ended(clock)
    assert ev.state == PathState.ABORTED
    return ev


def test_path_tolerance_abort_names_the_actuator_and_holds_the_measured_position() -> None:
    clock, crane = supervised()
    plan = plan_waypoints(START, MAIN_ONLY, CFG)
    clock.ex.start(Goal(1, plan))
    clock.run(3000)  # main at cruise speed, tracking perfectly
    assert clock.ex.snapshot.state == PathState.MOVING and not ended(clock)
    crane.follow = False  # the controller's watchdog tripped: valves 0, the crane stands
    frozen = crane.measured.copy()
    took = clock.run_until(lambda: bool(ended(clock)), 3000)
    assert took == pytest.approx(0.03 / 0.0256 * 1000, abs=5)  # the setpoint ran 0.03 m away
    (ev,) = ended(clock)
    assert ev.state == PathState.ABORTED and ev.goal.goal_id == 1
    assert ev.message.startswith("goal 1: path tolerance exceeded on main: |e| = 0.03")
    assert "m > 0.03 m" in ev.message and "holding the measured position" in ev.message
    # From the aborting tick on: the measured position, v = 0, not moving, same goal id.
    _t, pos, vel, gid, seg, moving = clock.log[-1]
    np.testing.assert_array_equal(pos, frozen)
    assert np.all(vel == 0.0) and gid == 1 and seg == 0 and not moving
    clock.run(500)
    assert all(np.array_equal(row[1], frozen) and not row[5] for row in clock.log[-500:])
    assert clock.ex.snapshot.state == PathState.IDLE
    assert clock.ex.aborts[AbortKind.PATH_TOLERANCE] == 1 and clock.ex.last_abort == ev.message


def test_path_tolerance_while_stopping_drops_the_queued_goal() -> None:
    clock, crane = supervised()
    clock.ex.start(Goal(1, plan_waypoints(START, FAR, CFG)))
    clock.run(8000)  # slew at 0.08 rad/s
    ticket = clock.ex.request_stop("preempted by goal 2")
    clock.run(1)
    clock.ex.start(Goal(2, plan_waypoints(ticket.end, [[-0.5, 1.35, 1.25]], CFG)))
    clock.run(1)
    crane.follow = False
    clock.run_until(lambda: clock.ex.snapshot.state == PathState.IDLE, 6000)
    msgs = {e.goal.goal_id: e.message for e in ended(clock)}
    assert msgs[1].startswith("goal 1: path tolerance exceeded on slew")
    assert msgs[2] == "goal 2: dropped before it started, goal 1 aborted"
    clock.run(100)
    assert np.array_equal(clock.log[-1][1], crane.measured) and clock.log[-1][3] == 1


def test_stale_state_aborts_holds_the_last_setpoint_then_reanchors() -> None:
    clock, crane = supervised()
    plan = plan_waypoints(START, MAIN_ONLY, CFG)
    clock.ex.start(Goal(1, plan))
    clock.run(3000)
    crane.publishing = False  # no actuator_state any more (sim/hw node stalled or e-stopped)
    crane.follow = False
    took = clock.run_until(lambda: bool(ended(clock)), 2000)
    assert took == pytest.approx(500, abs=3)
    (ev,) = ended(clock)
    assert ev.state == PathState.ABORTED
    assert "actuator_state 0.50" in ev.message and "> state_timeout 0.5 s" in ev.message
    assert "holding the last setpoint until it returns" in ev.message
    assert clock.ex.aborts[AbortKind.STATE_TIMEOUT] == 1
    # The aborting tick published the plan's sample (no jump in position), then holds it, v = 0.
    before, at = clock.log[-2], clock.log[-1]
    assert np.all(np.abs(at[1] - before[1]) <= 0.0256e-3 + 1e-12) and np.all(at[2] == 0.0) and not at[5]
    held_at = at[1].copy()
    clock.run(1000)  # still no state: the last setpoint stays, nothing re-anchors
    assert all(np.array_equal(row[1], held_at) for row in clock.log[-1000:])
    assert clock.ex.wants_state
    # State returns (where the crane really stopped): the hold moves there once.
    crane.x = START + np.array([0.0, 0.05, 0.0])
    crane.publishing = True
    clock.run(1)
    np.testing.assert_array_equal(clock.log[-1][1], crane.measured)
    assert np.all(clock.log[-1][2] == 0.0) and not clock.ex.wants_state
    anchor = crane.measured.copy()
    crane.x = crane.x + 0.001  # later motion of the measurement does not drag the hold along
    clock.run(10)
    np.testing.assert_array_equal(clock.log[-1][1], anchor)
    assert len(ended(clock)) == 1


def test_no_state_at_all_while_moving_aborts() -> None:
    ex = PathExecutive(CFG, tolerances=TOL)
    clock = held(Clock(ex))  # ticks without any measurement: age inf
    ex.start(Goal(1, plan_waypoints(START, MAIN_ONLY, CFG)))
    clock.run(2)
    (ev,) = ended(clock)
    assert "no actuator_state received (> state_timeout 0.5 s)" in ev.message


def test_settling_then_done() -> None:
    clock, crane = supervised()
    plan = plan_waypoints(START, [[-0.99, 1.41, 1.405]], CFG)
    clock.ex.start(Goal(1, plan))
    crane.offset = np.array([0.0, -0.005, 0.0])  # main 5 mm behind: within path, outside goal tolerance
    clock.run(round(plan.duration * 1000) + 1)
    assert not ended(clock)
    snap = clock.ex.snapshot
    assert snap.state == PathState.MOVING and snap.settling and clock.ex.moving
    settling = [e for e in clock.ex.events if e.state == PathState.MOVING][-1]
    assert settling.message == "goal 1: settling, main: |e| = 0.005 m > 0.003 m"
    np.testing.assert_array_equal(clock.log[-1][1], plan.end)  # the last waypoint, v = 0
    assert np.all(clock.log[-1][2] == 0.0) and clock.log[-1][5]
    clock.run(700)
    crane.offset = np.array([0.0, -0.002, 0.0])  # closed in: inside goal_tolerance
    clock.run(1)
    (ev,) = ended(clock)
    assert ev.state == PathState.DONE
    assert ev.message.startswith("goal 1: done, reached waypoint 0 (within goal_tolerance 0.70")
    _t, pos, vel, _gid, _seg, moving = clock.log[-1]
    assert np.array_equal(pos, plan.end) and not moving and not clock.ex.snapshot.settling


def test_done_at_once_when_within_goal_tolerance_at_the_plans_end() -> None:
    clock, crane = supervised()
    plan = plan_waypoints(START, [[-0.99, 1.41, 1.405]], CFG)
    clock.ex.start(Goal(1, plan))
    clock.run(round(plan.duration * 1000) + 2)
    (ev,) = ended(clock)
    assert ev.state == PathState.DONE and [e.state for e in clock.ex.events] == [PathState.MOVING, PathState.DONE]


def test_goal_tolerance_miss_within_goal_time_aborts_and_holds_the_last_waypoint() -> None:
    clock, crane, plan = short_goal()
    crane.offset = np.array([0.004, 0.0, 0.005])  # slew within 0.01 rad, knuckle 5 mm off
    ev = aborted_after_goal_time(clock, plan)
    assert ev.message == ("goal 1: goal tolerance not reached within goal_time 3 s on knuckle: |e| = 0.005 m > "
                          "0.003 m; holding the last waypoint")
    assert clock.ex.aborts[AbortKind.GOAL_TOLERANCE] == 1
    clock.run(100)
    np.testing.assert_array_equal(clock.log[-1][1], plan.end)  # standard JTC: the waypoint stays held
    assert clock.log[-1][4] == 0 and not clock.log[-1][5]


def test_stop_while_settling_ends_the_goal_at_once() -> None:
    clock, crane = supervised()
    plan = plan_waypoints(START, [[-0.99, 1.41, 1.405]], CFG)
    clock.ex.start(Goal(1, plan))
    crane.offset = np.array([0.0, 0.0, 0.005])
    clock.run(round(plan.duration * 1000) + 100)
    ticket = clock.ex.request_stop("canceled", goal_id=1)
    clock.run(2)
    assert ticket.stopped_goal == 1 and np.array_equal(ticket.end, plan.end)
    (ev,) = ended(clock)
    assert ev.state == PathState.ABORTED and "canceled" in ev.message


@pytest.mark.parametrize("off", [0, 1, 2])
def test_zero_entries_disable_that_actuators_checks(off: int) -> None:
    path = list(TOL.path)
    goal = list(TOL.goal)
    path[off] = goal[off] = 0.0
    clock, crane = supervised(Tolerances(tuple(path), tuple(goal), TOL.goal_time, TOL.state_timeout))
    plan = plan_waypoints(START, [[-0.99, 1.41, 1.405]], CFG)
    clock.ex.start(Goal(1, plan))
    crane.offset = np.zeros(3)
    crane.offset[off] = 0.5  # far beyond any tolerance, on the unchecked actuator only
    clock.run(round(plan.duration * 1000) + 2)
    (ev,) = ended(clock)
    assert ev.state == PathState.DONE
    assert clock.ex.aborts == [0, 0, 0]


def test_all_zero_goal_tolerance_is_done_when_the_time_is_over_and_goal_time_0_waits() -> None:
    clock, crane = supervised(Tolerances(path=TOL.path, goal=(0.0, 0.0, 0.0), goal_time=3.0, state_timeout=0.5))
    plan = plan_waypoints(START, [[-0.99, 1.41, 1.405]], CFG)
    clock.ex.start(Goal(1, plan))
    crane.offset = np.array([0.0, 0.02, 0.0])
    clock.run(round(plan.duration * 1000) + 2)
    assert [e.state for e in ended(clock)] == [PathState.DONE]
    # goal_time 0: no limit, the goal keeps settling (until stopped or the crane gets there)
    clock, crane = supervised(Tolerances(path=TOL.path, goal=TOL.goal, goal_time=0.0, state_timeout=0.5))
    clock.ex.start(Goal(1, plan))
    crane.offset = np.array([0.0, 0.02, 0.0])
    clock.run(round(plan.duration * 1000) + 10_000)
    assert not ended(clock) and clock.ex.snapshot.settling
    crane.offset[:] = 0.0
    clock.run(1)
    assert [e.state for e in ended(clock)] == [PathState.DONE]


def test_without_tolerances_nothing_is_supervised() -> None:
    clock, crane = supervised(Tolerances())
    plan = plan_waypoints(START, MAIN_ONLY, CFG)
    clock.ex.start(Goal(1, plan))
    crane.follow = False
    crane.publishing = False
    clock.run(round(plan.duration * 1000) + 2)
    assert [e.state for e in ended(clock)] == [PathState.DONE]


@pytest.mark.parametrize("tol, match", [
    (Tolerances(path=(0.1, 0.03)), "path tolerance has 2 values, expected 3"),
    (Tolerances(goal=(0.1, -0.03, 0.0)), "goal tolerance must be >= 0"),
    (Tolerances(goal_time=-1.0), "goal_time must be >= 0"),
    (Tolerances(state_timeout=0.0), "state_timeout > 0"),
])
def test_bad_tolerances_are_refused(tol: Tolerances, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PathExecutive(CFG, tolerances=tol)



STOPPED = Tolerances(TOL.path, TOL.goal, TOL.goal_time, TOL.state_timeout, stopped_velocity=(0.01, 0.002, 0.002))


def test_done_waits_for_standstill_as_jtcs_stopped_velocity_tolerance() -> None:
    clock, crane, plan = short_goal(STOPPED)
    crane.velocity = np.array([0.0, 0.0, -0.003])  # at the waypoint, the knuckle still swinging
    clock.run(round(plan.duration * 1000) + 1)
    assert not ended(clock) and clock.ex.snapshot.settling
    settling = [e for e in clock.ex.events if e.state == PathState.MOVING][-1]
    assert settling.message == ("goal 1: settling, within goal_tolerance, knuckle still moving: |v| = 0.003 m/s > "
                                "0.002 m/s")
    clock.run(400)
    crane.velocity = np.array([0.009, -0.0019, 0.0019])  # each below its tolerance
    clock.run(1)
    (ev,) = ended(clock)
    assert ev.state == PathState.DONE
    assert ev.message.startswith("goal 1: done, reached waypoint 0 (within goal_tolerance and stopped 0.40")


def test_not_stopped_within_goal_time_aborts_and_holds_the_last_waypoint() -> None:
    clock, crane, plan = short_goal(STOPPED)
    crane.velocity = np.array([-0.02, 0.001, 0.0])
    ev = aborted_after_goal_time(clock, plan)
    assert ev.message == ("goal 1: not stopped within goal_time 3 s: slew still moving: |v| = 0.02 rad/s > "
                          "0.01 rad/s; holding the last waypoint")
    assert clock.ex.aborts[AbortKind.GOAL_TOLERANCE] == 1
    clock.run(10)
    np.testing.assert_array_equal(clock.log[-1][1], plan.end)


def test_position_is_reported_before_motion_when_both_miss() -> None:
    clock, crane, plan = short_goal(STOPPED)
    crane.offset = np.array([0.0, 0.005, 0.0])
    crane.velocity = np.array([0.0, 0.01, 0.0])
    ev = aborted_after_goal_time(clock, plan)
    assert "goal tolerance not reached within goal_time 3 s on main: |e| = 0.005 m > 0.003 m" in ev.message


def test_without_a_measured_velocity_a_standstill_check_cannot_pass() -> None:
    clock, crane, plan = short_goal(STOPPED)
    crane.velocity = None
    ev = aborted_after_goal_time(clock, plan)
    assert ev.message == ("goal 1: not stopped within goal_time 3 s: no measured velocity in actuator_state to "
                          "check stopped_velocity_tolerance; holding the last waypoint")
    # Off (the default): the velocity is not looked at, present or not.
    clock, crane = supervised(TOL)
    clock.ex.start(Goal(1, plan))
    crane.velocity = None
    clock.run(round(plan.duration * 1000) + 2)
    assert [e.state for e in ended(clock)] == [PathState.DONE]


def test_stopped_velocity_alone_settles_and_zero_entries_are_off() -> None:
    tol = Tolerances(TOL.path, (), 3.0, 0.5, stopped_velocity=(0.0, 0.002, 0.0))
    clock, crane, plan = short_goal(tol)
    crane.velocity = np.array([5.0, 0.003, 5.0])  # slew and knuckle unchecked
    clock.run(round(plan.duration * 1000) + 100)
    assert not ended(clock) and clock.ex.snapshot.settling
    crane.velocity = np.array([5.0, 0.0, 5.0])
    clock.run(1)
    assert [e.state for e in ended(clock)] == [PathState.DONE]


def test_stopped_velocity_tolerance_is_checked() -> None:
    with pytest.raises(ValueError, match="stopped velocity tolerance has 2 values, expected 3"):
        PathExecutive(CFG, tolerances=Tolerances(stopped_velocity=(0.1, 0.1)))
    with pytest.raises(ValueError, match="stopped velocity tolerance must be >= 0"):
        PathExecutive(CFG, tolerances=Tolerances(stopped_velocity=(0.1, -0.1, 0.1)))

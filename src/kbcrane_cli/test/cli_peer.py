"""A small real ROS 2 peer for the ``kbcrane`` CLI tests (a separate process, real DDS).

It stands in for the path node and the sim node with canned logic, so the CLI can be tested
before (and independently of) the real graph:

- ``move_waypoints``: rejects an empty goal, a waypoint without 3 values or with a non-finite
  value (naming the waypoint index); else accepts with ``goal_id`` 1, 2, ... and a planned
  duration of 0.3 s per waypoint / speed_scale, and runs it on path_status: MOVING through the
  segments, then DONE. A first value of 9.0 makes the goal ABORT half-way; 8.0 makes it 30 s.
- ``stop``: ABORTED "stopped by request" for a moving goal. ``estop`` / ``reset_estop``.
- ``path_status`` at 10 Hz and on change (reliable, transient local, as the path node).
- ``--streams HZ``: publishes actuator_state (best effort), setpoint and valve_command
  (reliable) at HZ and /diagnostics at 5 Hz, each message derived from its counter k
  (:func:`expected`), so a test can check a recording field by field.

Run: ``python cli_peer.py [--streams HZ] --ros-args -r __ns:=/ns``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from kbcrane_base.dds import use_udp_user_traffic_by_default
from kbcrane_msgs.msg import ActuatorSetpoint, PathStatus, ValveCommand
from kbcrane_msgs.srv import MoveWaypoints

NAMES = ["slew", "main", "knuckle"]
BEST_EFFORT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE)
STATUS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def expected(kind: str, k: int) -> dict:
    """Field values of the k-th message of a stream (shared with the test through import)."""
    stamp = {"sec": 1000 + k, "nanosec": 1000 * k}
    if kind == "state":
        return {
            "stamp": stamp,
            "name": NAMES,
            "position": [0.001 * k, 1.5 + 1e-4 * k, 1.4 - 1e-4 * k],
            "velocity": [0.01, 0.002, -0.002],
        }
    if kind == "setpoint":
        return {
            "stamp": stamp,
            "position": [0.001 * k + 0.5, 1.6, 1.3],
            "velocity": [0.1, 0.0, -0.01],
            "goal_id": k % 7,
            "segment": k % 3,
            "moving": k % 2 == 0,
        }
    if kind == "command":
        return {"stamp": stamp, "u": [0.25, -0.5, 0.0], "u_raw": [0.01 * (k % 50), -0.3, 0.0], "state": k % 3,
                "position_reference": [0.1, 1.5 + 1e-4 * (k % 50), 1.4], "velocity_reference": [0.0, 0.02, -0.01],
                "position_error": [0.002, -0.0125, 0.0]}
    if kind == "diagnostics":
        return {
            "stamp": stamp,
            "name": f"cli_peer: diag {k}",
            "level": k % 3,
            "message": f"tick {k}",
            "values": [("k", str(k)), ("rate", "5")],
        }
    raise KeyError(kind)


def _stamp(msg, e: dict) -> None:
    msg.header.stamp.sec = e["stamp"]["sec"]
    msg.header.stamp.nanosec = e["stamp"]["nanosec"]


class CliPeer(Node):
    def __init__(self, streams_hz: float) -> None:
        super().__init__("cli_peer")
        self.goal_id = 0
        self.goal: dict | None = None
        self.estopped = False
        self.status = PathStatus()
        self.status_pub = self.create_publisher(PathStatus, "path_status", STATUS)
        self.create_service(MoveWaypoints, "move_waypoints", self.on_move)
        self.create_service(Trigger, "stop", self.on_stop)
        self.create_service(Trigger, "estop", self.on_estop)
        self.create_service(Trigger, "reset_estop", self.on_reset)
        self.create_timer(0.1, self.publish_status)
        self.create_timer(0.02, self.step_goal)
        self.k = {"state": 0, "setpoint": 0, "command": 0, "diagnostics": 0}
        if streams_hz > 0:
            self.state_pub = self.create_publisher(JointState, "actuator_state", BEST_EFFORT)
            self.sp_pub = self.create_publisher(ActuatorSetpoint, "setpoint", RELIABLE)
            self.cmd_pub = self.create_publisher(ValveCommand, "valve_command", RELIABLE)
            self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
            self.create_timer(1.0 / streams_hz, self.publish_streams)
            self.create_timer(0.2, self.publish_diagnostics)
        self.publish_status()

    # -- services ----------------------------------------------------------------------
    def on_move(self, req, res):
        wps = [list(w.position) for w in req.waypoints]
        problem = None
        if not wps:
            problem = "no waypoints"
        for i, wp in enumerate(wps):
            if problem:
                break
            if len(wp) != 3:
                problem = f"waypoint {i}: {len(wp)} values, expected 3"
            elif not all(math.isfinite(v) for v in wp):
                problem = f"waypoint {i}: not finite"
        if problem:
            res.accepted = False
            res.message = problem
            return res
        scale = req.speed_scale if req.speed_scale > 0 else 1.0
        self.goal_id += 1
        duration = (30.0 if wps[0][0] == 8.0 else 0.3 * len(wps)) / scale
        self.goal = {
            "id": self.goal_id,
            "start": time.monotonic(),
            "duration": duration,
            "n": len(wps),
            "abort": wps[0][0] == 9.0,
        }
        self.set_status(PathStatus.MOVING, "")
        res.accepted, res.goal_id, res.duration = True, self.goal_id, duration
        res.message = f"{len(wps)} segments, scale {scale:g}"
        return res

    def on_stop(self, _req, res):
        if self.goal is not None:
            self.set_status(PathStatus.ABORTED, "stopped by request")
            res.message = f"stopping goal {self.goal['id']}"
            self.goal = None
        else:
            res.message = "nothing to stop"
        res.success = True
        return res

    def on_estop(self, _req, res):
        self.estopped = True
        res.success, res.message = True, "estop engaged"
        return res

    def on_reset(self, _req, res):
        res.success = self.estopped
        res.message = "estop cleared" if self.estopped else "not in estop"
        self.estopped = False
        return res

    # -- path_status -------------------------------------------------------------------
    def set_status(self, state: int, message: str) -> None:
        g = self.goal
        s = self.status
        s.state = state
        s.message = message
        if g is not None:
            elapsed = time.monotonic() - g["start"]
            s.goal_id = g["id"]
            s.segment_count = g["n"]
            s.segment = min(g["n"] - 1, int(g["n"] * elapsed / g["duration"]))
            s.elapsed = min(elapsed, g["duration"])
            s.planned = g["duration"]
        self.publish_status()

    def step_goal(self) -> None:
        g = self.goal
        if g is None:
            return
        elapsed = time.monotonic() - g["start"]
        if g["abort"] and elapsed > g["duration"] / 2:
            self.set_status(PathStatus.ABORTED, "canned abort")
            self.goal = None
        elif elapsed >= g["duration"]:
            self.set_status(PathStatus.DONE, "")
            self.goal = None
        else:
            seg = min(g["n"] - 1, int(g["n"] * elapsed / g["duration"]))
            if seg != self.status.segment:
                self.set_status(PathStatus.MOVING, "")

    def publish_status(self) -> None:
        if self.goal is not None:
            self.status.elapsed = min(time.monotonic() - self.goal["start"], self.goal["duration"])
        self.status.header.stamp = self.get_clock().now().to_msg()
        self.status_pub.publish(self.status)

    # -- streams -----------------------------------------------------------------------
    def publish_streams(self) -> None:
        k = self.k["state"]
        e = expected("state", k)
        m = JointState(name=e["name"], position=e["position"], velocity=e["velocity"])
        _stamp(m, e)
        self.state_pub.publish(m)
        e = expected("setpoint", k)
        sp = ActuatorSetpoint(
            position=e["position"],
            velocity=e["velocity"],
            goal_id=e["goal_id"],
            segment=e["segment"],
            moving=e["moving"],
        )
        _stamp(sp, e)
        self.sp_pub.publish(sp)
        e = expected("command", k)
        c = ValveCommand(u=e["u"], u_raw=e["u_raw"], state=e["state"], position_reference=e["position_reference"],
                         velocity_reference=e["velocity_reference"], position_error=e["position_error"])
        _stamp(c, e)
        self.cmd_pub.publish(c)
        self.k["state"] = k + 1

    def publish_diagnostics(self) -> None:
        k = self.k["diagnostics"]
        e = expected("diagnostics", k)
        arr = DiagnosticArray()
        _stamp(arr, e)
        arr.status = [
            DiagnosticStatus(
                level=bytes([e["level"]]),
                name=e["name"],
                message=e["message"],
                hardware_id="peer",
                values=[KeyValue(key=a, value=b) for a, b in e["values"]],
            )
        ]
        self.diag_pub.publish(arr)
        self.k["diagnostics"] = k + 1


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    use_udp_user_traffic_by_default()  # as the nodes do (kbcrane_base)
    rclpy.init(args=argv)
    parser = argparse.ArgumentParser()
    parser.add_argument("--streams", type=float, default=0.0)
    args = parser.parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    node = CliPeer(args.streams)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print("cli_peer ready", flush=True)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

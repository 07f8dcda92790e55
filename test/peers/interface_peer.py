"""A second process for the interface round-trip tests: serves and publishes kbcrane_msgs.

    interface_peer.py service   -- serves move_waypoints: echoes count and checksum of the waypoints
    interface_peer.py stream N  -- publishes N ActuatorSetpoint at 1 kHz on `setpoint`, then exits
    interface_peer.py action    -- follow_waypoints server: feedback every 20 ms, honours cancel
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from kbcrane_base.qos import STREAM_QOS
from kbcrane_base.realtime import PeriodicLoop
from kbcrane_msgs.action import FollowWaypoints
from kbcrane_msgs.msg import ActuatorSetpoint
from kbcrane_msgs.srv import MoveWaypoints


def serve(node: Node) -> None:
    def on_move(req: MoveWaypoints.Request, res: MoveWaypoints.Response) -> MoveWaypoints.Response:
        total = sum(sum(w.position) for w in req.waypoints)
        res.accepted = True
        res.goal_id = len(req.waypoints)
        res.duration = float(total)
        res.message = f"{len(req.waypoints)} waypoints of {len(req.waypoints[0].position) if req.waypoints else 0}"
        return res

    node.create_service(MoveWaypoints, "move_waypoints", on_move)


def stream(node: Node, count: int) -> PeriodicLoop:
    pub = node.create_publisher(ActuatorSetpoint, "setpoint", STREAM_QOS)
    msg = ActuatorSetpoint()
    msg.position = [0.0, 0.0, 0.0]
    msg.velocity = [0.0, 0.0, 0.0]
    state = {"i": 0}
    # Give discovery time before the counted stream starts.
    time.sleep(1.5)

    def tick(now_ns: int) -> None:
        i = state["i"]
        if i >= count:
            return
        msg.segment = i
        msg.position[0] = float(i)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
        pub.publish(msg)
        state["i"] = i + 1

    loop = PeriodicLoop(0.001, tick, name="stream")
    loop.start()
    return loop


async def _sleep(node: Node, seconds: float) -> None:
    """Yield to the executor for ``seconds`` (a one-shot timer completes a future)."""
    fut: Future = Future()
    timer = node.create_timer(seconds, lambda: fut.done() or fut.set_result(True))
    await fut
    node.destroy_timer(timer)


def action(node: Node) -> None:
    async def execute(goal_handle):  # a coroutine: cancel requests are served while it waits
        n = len(goal_handle.request.waypoints)
        fb = FollowWaypoints.Feedback()
        fb.segment_count = n
        for i in range(n):
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
                return FollowWaypoints.Result(success=False, message="canceled")
            fb.segment = i
            fb.progress = i / n
            fb.position_error = [0.001 * i, 0.0, 0.0]
            goal_handle.publish_feedback(fb)
            await _sleep(node, 0.02)
        goal_handle.succeed()
        return FollowWaypoints.Result(success=True, final_error=[0.0, 0.0, 0.0], message="done")

    node._server = ActionServer(  # keep a reference
        node, FollowWaypoints, "follow_waypoints", execute_callback=execute,
        goal_callback=lambda _g: GoalResponse.ACCEPT, cancel_callback=lambda _g: CancelResponse.ACCEPT,
    )


def main() -> int:
    mode = sys.argv[1]
    rclpy.init()
    node = rclpy.create_node("interface_peer", namespace="/kbcrane")
    loop = None
    if mode == "service":
        serve(node)
    elif mode == "stream":
        loop = stream(node, int(sys.argv[2]))
    elif mode == "action":
        action(node)
    else:
        raise SystemExit(f"unknown mode {mode}")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if loop is not None:
            loop.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

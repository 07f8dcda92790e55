"""QoS profiles of kbcrane's topics and services, one place for every node and tool.

The 1 kHz streams, the listening tools, the status topic and the services; why each is what it
is stands beside it. Figures behind the choices: docs ros-from-pypi and ``bench/results.md``.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: newest sample matters (the loops take the newest), a reliable writer with keep-last history
#: never blocks, and best-effort subscribers (echo, record tools) still match a reliable writer.
#: At 1 kHz best effort loses far more samples than reliable here (docs ros-from-pypi).
STREAM_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: For tools that listen to the streams (echo, record): matches reliable and best-effort writers.
LISTEN_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

#: path_status: reliable, and the latest one is kept for late joiners.
STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: Every kbcrane service and its clients (move_waypoints, stop, estop, ...): ROS's default
#: (KEEP_LAST 10) keeps only the newest 10 requests of a burst in the server's reader and the
#: client's writer, so a goal storm or a stalled server loses requests and their callers wait in
#: vain. 100 holds two seconds of a 50 goals/s storm; replies are small.
SERVICE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

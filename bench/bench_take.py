"""What one polled take costs the taking thread: an empty take, a message take (rclpy builds the
Python message) and a raw take (the CDR bytes), sensor_msgs/JointState over the project's UDP
profile, thread CPU time per take. Prints the figures (docs/measurements.md, "Polled takes").

    scripts/isolated.sh .venv/bin/python bench/bench_take.py [--takes 300]
"""

from __future__ import annotations

import argparse
import time


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--takes", type=int, default=300, help="published samples taken each way (default 300)")
    args = ap.parse_args()

    from kbcrane_base.dds import use_udp_user_traffic_by_default

    use_udp_user_traffic_by_default()  # before rclpy.init: the participant is made then
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from kbcrane_base.polled import PolledSubscription

    rclpy.init()
    node = rclpy.create_node("bench_take")
    newest = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    as_message = PolledSubscription(node, JointState, "bench_take", newest)
    as_raw = PolledSubscription(node, JointState, "bench_take", newest, raw=True)
    pub = node.create_publisher(JointState, "bench_take", 10)
    time.sleep(1.0)  # discovery: the readers match the writer

    empty = 2000
    t0 = time.thread_time()
    for _ in range(empty):
        as_message.take_latest(max_drain=1)
    empty_us = 1e6 * (time.thread_time() - t0) / empty

    msg = JointState(name=["slew", "main", "knuckle"], position=[1.0, 2.0, 3.0], velocity=[0.0] * 3,
                     effort=[0.0] * 3)
    message_s = raw_s = 0.0
    taken = 0
    for _ in range(args.takes):
        pub.publish(msg)
        time.sleep(0.002)  # the sample reaches both readers
        a = time.thread_time()
        got_message = as_message.take_latest(max_drain=1)
        b = time.thread_time()
        got_raw = as_raw.take_latest(max_drain=1)
        c = time.thread_time()
        if got_message is not None and got_raw is not None:
            message_s += b - a
            raw_s += c - b
            taken += 1
    node.destroy_node()
    rclpy.shutdown()
    if not taken:
        print("no sample arrived: nothing measured")
        return 1
    print(f"empty take {empty_us:.1f} us; message take {1e6 * message_s / taken:.1f} us, "
          f"raw take {1e6 * raw_s / taken:.1f} us (means over {taken} samples, thread CPU time)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

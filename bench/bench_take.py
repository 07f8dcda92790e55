"""What one polled take costs the taking thread: an empty take, a message take (rclpy builds the
Python message) and a raw take (the CDR bytes), sensor_msgs/JointState over the project's UDP
profile, thread CPU time per take. Prints the figures (docs/measurements.md, "Polled takes").

    scripts/isolated.sh .venv/bin/python bench/bench_take.py
"""

import time

import rclpy

from kbcrane_base.dds import use_udp_user_traffic_by_default
use_udp_user_traffic_by_default()
rclpy.init()
from rclpy.qos import QoSProfile, HistoryPolicy, ReliabilityPolicy
from sensor_msgs.msg import JointState
from kbcrane_base.polled import PolledSubscription
n = rclpy.create_node("bench_take")
q = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
s = PolledSubscription(n, JointState, "x", q)
sr = PolledSubscription(n, JointState, "x", q, raw=True)
pub = n.create_publisher(JointState, "x", 10)
# discovery: the readers match the writer
time.sleep(1.0)
N=2000
t0=time.thread_time()
for _ in range(N): s.take_latest(max_drain=1)
t1=time.thread_time()
print(f"empty take {1e6*(t1-t0)/N:.1f} us")
m=JointState(name=["a","b","c"],position=[1.,2.,3.],velocity=[0.]*3,effort=[0.]*3)
tt=0; tr=0
for _ in range(300):
    pub.publish(m); time.sleep(0.002)
    a=time.thread_time(); s.take_latest(max_drain=1); b=time.thread_time(); sr.take_latest(max_drain=1); c=time.thread_time()
    tt+=b-a; tr+=c-b
print(f"full take {1e6*tt/300:.1f} us, raw {1e6*tr/300:.1f} us")
n.destroy_node()
rclpy.shutdown()

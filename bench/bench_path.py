#!/usr/bin/env python3
"""Benchmark of kbcrane_path: planning time, sampling cost, and the node's setpoint stream.

Core (no ROS): planning 1,000 and 10,000 waypoints (target < 50 ms for 10,000) from an array
and from message-like lists, the cost of Plan.sample_into / sample / sample_many, a stop.

Node (needs ROS, so run it inside the private network namespace):
    scripts/isolated.sh .venv/bin/python bench/bench_path.py [--json out.json]
For each publish rate (``--rates``) the node runs as its own process, fed a 1 kHz
actuator_state stream from this process, while it follows a long goal: the setpoint rate and
inter-arrival times seen by a subscriber (middleware receive stamps), the node's CPU share,
and the move_waypoints round trip for 1,000 waypoints (target < 50 ms). The node reads
actuator_state on demand (its only input mode; the executor-callback input it replaced is in
docs/measurements.md). ``--no-node`` runs the core part only.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from kbcrane_base.params_file import load_node_params
from kbcrane_base.share import default_crane_file
from kbcrane_path.planner import PlannerConfig, plan_waypoints

REPO = Path(__file__).resolve().parents[1]

CFG = PlannerConfig.from_params(load_node_params("kbcrane_path_node"))
LO = np.array(CFG.limits.position_min)
HI = np.array(CFG.limits.position_max)


def _best_ms(fn: Any, repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return min(times), statistics.median(times)


def bench_core(repeat: int) -> dict[str, float]:
    from array import array

    rng = np.random.default_rng(1)
    out: dict[str, float] = {}
    for m in (1000, 10_000):
        wps = rng.uniform(LO, HI, (m, 3))
        as_list = wps.tolist()
        as_msgs = [array("d", row) for row in as_list]  # what Waypoint.position holds
        for name, data in (("array", wps), ("lists", as_list), ("msg_arrays", as_msgs)):
            best, med = _best_ms(lambda d=data: plan_waypoints(LO, d, CFG), repeat)
            out[f"plan_{m}_{name}_ms_min"] = best
            out[f"plan_{m}_{name}_ms_median"] = med
    plan = plan_waypoints(LO, rng.uniform(LO, HI, (10_000, 3)), CFG)
    ts = np.linspace(0.0, plan.duration, 200_000).tolist()
    pos, vel = np.empty(3), np.empty(3)
    t0 = time.perf_counter()
    for t in ts:
        plan.sample_into(t, pos, vel)
    out["sample_into_us"] = (time.perf_counter() - t0) / len(ts) * 1e6
    t0 = time.perf_counter()
    for t in ts[:50_000]:
        plan.sample(t)
    out["sample_us"] = (time.perf_counter() - t0) / 50_000 * 1e6
    arr = np.linspace(0.0, plan.duration, 100_000)
    best, _ = _best_ms(lambda: plan.sample_many(arr), 5)
    out["sample_many_100k_ms"] = best
    best, _ = _best_ms(lambda: plan.stop_at(0.37 * plan.duration), 200)
    out["stop_at_us"] = best * 1e3
    out["plan_10000_duration_s"] = plan.duration
    return out


# --------------------------------------------------------------------------- node part
def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def bench_node(rate: float, state_input: str, window: float, calls: int) -> dict[str, float]:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from kbcrane_base.dds import use_udp_user_traffic_by_default
    from kbcrane_base.qos import STREAM_QOS
    from kbcrane_base.realtime import PeriodicLoop
    from kbcrane_msgs.msg import ActuatorSetpoint, Waypoint
    from kbcrane_msgs.srv import MoveWaypoints

    ns = f"/bench{os.getpid()}_{int(rate)}_{state_input}"
    exe = Path(sys.executable).parent / "kbcrane_path_node"
    # A second params file overrides the node's section; "-p" would not: rcl lets a node-specific
    # section of a params file win over "-p" overrides, which are wildcard entries. The state here
    # stands still while the goal runs: path tolerance off, or the goal would abort after ~1 s.
    overlay = Path(tempfile.mkdtemp()) / "overlay.yaml"
    overlay.write_text(
        f"/**/kbcrane_path_node:\n  ros__parameters:\n    publish_rate_hz: {rate}\n"
        "    path_tolerance: [0.0, 0.0, 0.0]\n"
    )
    cmd = [str(exe), "--ros-args", "-r", f"__ns:={ns}", "--params-file", str(default_crane_file()),
           "--params-file", str(overlay)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, start_new_session=True)
    ctx = Context()
    use_udp_user_traffic_by_default()  # as the nodes do (kbcrane_base)
    rclpy.init(context=ctx)
    client_node = rclpy.create_node("bench_client", namespace=ns, context=ctx)
    recv_node = rclpy.create_node("bench_receiver", namespace=ns, context=ctx)  # never spun: drained below
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(client_node)
    state_pub = client_node.create_publisher(JointState, "actuator_state", STREAM_QOS)
    deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.RELIABLE)
    sub = recv_node.create_subscription(ActuatorSetpoint, "setpoint", lambda _m: None, deep)
    cli = client_node.create_client(MoveWaypoints, "move_waypoints")
    diag: dict[str, str] = {}

    def on_diag(msg: Any) -> None:
        for status in msg.status:
            if status.name.startswith(f"{ns}/kbcrane_path_node"):
                diag.update({kv.key: kv.value for kv in status.values})

    client_node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    js = JointState(name=list(CFG.limits.names), position=[-1.4, 1.33, 1.23])

    def publish_state(_now: int) -> None:
        js.header.stamp = client_node.get_clock().now().to_msg()
        state_pub.publish(js)

    state_loop = PeriodicLoop(0.001, publish_state, name="bench_state")
    state_loop.start()
    stamps: list[int] = []
    recording = threading.Event()
    stop = threading.Event()

    def drain() -> None:
        while not stop.is_set():
            with sub.handle:
                while True:
                    got = sub.handle.take_message(ActuatorSetpoint, False)
                    if got is None:
                        break
                    if recording.is_set():
                        stamps.append(int(got[1]["received_timestamp"]))
            time.sleep(0.0005)

    drainer = threading.Thread(target=drain, daemon=True)
    drainer.start()
    result: dict[str, float] = {"rate_set_hz": rate}
    try:
        if not cli.wait_for_service(timeout_sec=15.0):
            raise RuntimeError("move_waypoints not available")

        def call(req: Any) -> tuple[Any, float]:
            t0 = time.perf_counter()
            fut = cli.call_async(req)
            end = time.monotonic() + 5.0
            while not fut.done() and time.monotonic() < end:
                executor.spin_once(timeout_sec=0.001)
            return fut.result(), (time.perf_counter() - t0) * 1e3

        time.sleep(1.0)  # state flowing, hold setpoint established
        long_goal = MoveWaypoints.Request()
        long_goal.waypoints = [Waypoint(position=[1.4, 1.67, 1.57])]
        resp, _ = call(long_goal)
        if not resp.accepted:
            raise RuntimeError(f"goal rejected: {resp.message}")
        time.sleep(0.5)
        cpu0, t0 = _cpu_seconds(proc.pid), time.monotonic()
        recording.set()
        time.sleep(window)
        recording.clear()
        cpu1, t1 = _cpu_seconds(proc.pid), time.monotonic()
        arr = np.array(stamps, dtype=np.int64)
        gaps = np.diff(arr) / 1e6
        span = (arr[-1] - arr[0]) / 1e9 if arr.size > 1 else float("nan")
        result.update({
            "setpoints_received": float(arr.size),
            "rate_received_hz": (arr.size - 1) / span if arr.size > 1 else 0.0,
            "gap_p50_ms": float(np.percentile(gaps, 50)),
            "gap_p99_ms": float(np.percentile(gaps, 99)),
            "gap_max_ms": float(gaps.max()),
            "gaps_over_5ms": float((gaps > 5.0).sum()),
            "node_cpu_percent": 100.0 * (cpu1 - cpu0) / (t1 - t0),
        })
        # move_waypoints round trip with 1,000 waypoints (each call preempts the previous goal).
        rng = np.random.default_rng(3)
        big = MoveWaypoints.Request()
        big.waypoints = [Waypoint(position=row) for row in rng.uniform(LO, HI, (1000, 3)).tolist()]
        rtts = []
        for _ in range(calls):
            resp, ms = call(big)
            if not resp.accepted:
                raise RuntimeError(f"1000-waypoint goal rejected: {resp.message}")
            rtts.append(ms)
            time.sleep(0.05)
        result["move_1000_rtt_ms_median"] = statistics.median(rtts)
        result["move_1000_rtt_ms_max"] = max(rtts)
        # The node's own figures from /diagnostics (published at 1 Hz).
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        for key in ("max_request_ms", "max_plan_ms", "compute_p50_ms", "compute_max_ms", "period_p99_ms", "max_gap_ms"):
            if key in diag:
                result[f"node_{key}"] = float(diag[key])
    finally:
        stop.set()
        state_loop.stop()
        drainer.join(1.0)
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
        executor.shutdown()
        client_node.destroy_node()
        recv_node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, help="write the figures to this file")
    ap.add_argument("--repeat", type=int, default=20, help="planning repetitions (min and median reported)")
    ap.add_argument("--no-node", action="store_true", help="core figures only (no ROS)")
    ap.add_argument("--rates", default="250,500,1000", help="publish rates to run the node at [Hz]")
    ap.add_argument("--window", type=float, default=5.0, help="measurement window per node run [s]")
    ap.add_argument("--calls", type=int, default=10, help="move_waypoints calls with 1000 waypoints per run")
    args = ap.parse_args(argv)

    figures: dict[str, Any] = {"core": bench_core(args.repeat)}
    core = figures["core"]
    print("== core (no ROS)")
    for m in (1000, 10_000):
        for name in ("array", "lists", "msg_arrays"):
            print(f"plan {m:>6} waypoints from {name:<10}: min {core[f'plan_{m}_{name}_ms_min']:7.2f} ms, "
                  f"median {core[f'plan_{m}_{name}_ms_median']:7.2f} ms")
    print(f"target: 10,000 waypoints < 50 ms -> {'met' if core['plan_10000_lists_ms_median'] < 50 else 'MISSED'}")
    print(f"sample_into {core['sample_into_us']:.2f} us, sample {core['sample_us']:.2f} us, "
          f"sample_many(100k) {core['sample_many_100k_ms']:.2f} ms, stop_at {core['stop_at_us']:.1f} us")

    if not args.no_node:
        if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST":
            print("node part skipped: run inside scripts/isolated.sh (or pass --no-node)", file=sys.stderr)
            return 2
        runs = []
        configs = [(float(r), "poll") for r in args.rates.split(",") if r]
        print("== node: setpoints seen by a subscriber while following a goal, 1 kHz actuator_state in")
        print(f"{'rate':>6} {'input':>8} {'recv Hz':>8} {'gap p50':>8} {'p99':>6} {'max':>6} {'>5ms':>5} "
              f"{'CPU %':>6} {'rtt1000 med/max ms':>19} {'in node max ms':>14} {'tick p50/max ms':>16}")
        for rate, state_input in configs:
            r = bench_node(rate, state_input, args.window, args.calls)
            r["state_input"] = state_input
            runs.append(r)
            print(f"{rate:6.0f} {state_input:>8} {r['rate_received_hz']:8.1f} {r['gap_p50_ms']:8.2f} "
                  f"{r['gap_p99_ms']:6.2f} {r['gap_max_ms']:6.1f} {r['gaps_over_5ms']:5.0f} "
                  f"{r['node_cpu_percent']:6.1f} {r['move_1000_rtt_ms_median']:9.1f}/{r['move_1000_rtt_ms_max']:<9.1f} "
                  f"{r.get('node_max_request_ms', float('nan')):14.1f} "
                  f"{r.get('node_compute_p50_ms', float('nan')):8.3f}/{r.get('node_compute_max_ms', float('nan')):.2f}")
        figures["node"] = runs
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=2))
        print(f"figures written to {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

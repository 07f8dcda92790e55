"""Benchmark of kbcrane_control_node: 1 kHz loop timing with the whole graph running.

    scripts/isolated.sh .venv/bin/python bench/bench_control.py [--duration 60] [--graph sim|fake]
        [--rt-priority PRIO] [--json PATH]

Default (``--graph sim``): starts kbcrane_sim_node, kbcrane_control_node and kbcrane_path_node as
separate processes, sends the demo waypoint list (demo_path.yaml of kbcrane_bringup) as a goal so the
controller runs in RUN, and measures over ``--duration`` seconds after a warm-up:

- the controller's loop, from its own /diagnostics (1 Hz, each over the node's last 4096 ticks):
  rate (mean of the windows), period p50 (median of the windows) / p99 (the worst
  window) / max, overruns (> 2 ms, counted over the measurement), compute time;
- state-to-command latency p50 / p99 (the controller measures from the state's measurement
  stamp to its command's publish, both on this machine's clock; median / worst window);
- valve_command as received by a 1 kHz listener in this process (as the sim node takes it):
  rate, inter-arrival p99, longest gap;
- CPU of every node process.

``--graph fake``: one stand-in process plays both the sim (a first-order valve/cylinder model,
taking valve_command in its own 1 kHz loop) and the path generator (slow sinusoids), for when
those nodes are not available. The node runs its measured winner only (the loop thread, polled
raw takes decoded by kbcrane_base.cdr, best-effort inputs); the comparison that chose it (rclpy
timer, message objects, executor callbacks, reliable inputs) is recorded in
``docs/control-node-design.md``.

Targets (issue 4): rate >= 999 Hz, period p99 <= 1.2 ms, no gap over 5 ms. Prints figures;
``--json PATH`` writes them. It re-runs itself in the private network namespace when needed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from benchlib import CONFIG, VENV_BIN, Proc, ensure_isolated

NS = "/benchctl"


def node_cmd(exe: str, params: Path = CONFIG) -> list[str]:
    path = VENV_BIN / exe
    return [str(path) if path.exists() else exe, "--ros-args", "-r", f"__ns:={NS}", "--params-file", str(params)]


def params_with(log_dir: Path, name: str, section: str, values: dict[str, Any]) -> Path:
    """A copy of the crane file with ``values`` in ``section``'s parameters (a ``-p`` override
    does not beat a key of the node's own ``/**/<node>`` section, so the file is rewritten)."""
    import yaml

    doc = yaml.safe_load(CONFIG.read_text())
    doc.setdefault(f"/**/{section}", {}).setdefault("ros__parameters", {}).update(values)
    path = log_dir / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


# -- the stand-in for sim + path (--graph fake) -------------------------------------------------
def fake_source() -> int:
    """1 kHz: take valve_command, integrate a simple valve + cylinder model, publish
    actuator_state; publish a slowly varying setpoint."""
    import numpy as np
    import rclpy
    from sensor_msgs.msg import JointState

    from kbcrane_base.dds import use_udp_user_traffic_by_default
    from kbcrane_base.polled import PolledSubscription
    from kbcrane_base.qos import STREAM_QOS
    from kbcrane_base.realtime import PeriodicLoop
    from kbcrane_base.stamps import stamp_from_ns
    from kbcrane_msgs.msg import ActuatorSetpoint, ValveCommand

    use_udp_user_traffic_by_default()  # as the nodes do (kbcrane_base)
    rclpy.init()
    node = rclpy.create_node("bench_fake_source", namespace=NS)
    cmd = PolledSubscription(node, ValveCommand, "valve_command")
    st_pub = node.create_publisher(JointState, "actuator_state", STREAM_QOS)
    sp_pub = node.create_publisher(ActuatorSetpoint, "setpoint", STREAM_QOS)
    x0 = np.array([0.0, 1.5, 1.4])
    x = x0.copy()
    u = np.zeros(3)
    spool = np.zeros(3)
    v_out, v_in = np.array([0.1, 0.032, 0.036]), np.array([0.1, 0.046, 0.047])
    up, um = np.array([0.23, 0.24, 0.21]), np.array([-0.26, -0.22, -0.31])
    amp = np.array([0.2, 0.05, 0.05])
    # One frequency for all: after a watchdog stop the reference comes back to where the crane
    # stopped on all actuators at once, so the controller can resume (near the measured position).
    w = np.array([0.5, 0.5, 0.5])
    js = JointState()
    js.name = ["slew", "main", "knuckle"]
    sp = ActuatorSetpoint()
    t0 = time.monotonic_ns()

    def tick(now_ns: int) -> None:
        nonlocal x
        got = cmd.take_latest()
        if got is not None:
            u[:] = got[0].u
        spool[:] += (u - spool) * (0.001 / 0.02)  # 20 ms spool lag
        opening = np.where(spool > up, (spool - up) / (1 - up), np.where(spool < um, (spool - um) / (1 + um), 0.0))
        x = x + np.where(opening > 0, opening * v_out, opening * v_in) * 0.001
        wall = time.time_ns()
        js.header.stamp.sec, js.header.stamp.nanosec = stamp_from_ns(wall)
        js.position = x.tolist()
        js.velocity = [0.0, 0.0, 0.0]
        st_pub.publish(js)
        t = (now_ns - t0) / 1e9
        sp.header.stamp.sec, sp.header.stamp.nanosec = stamp_from_ns(wall)
        sp.position = (x0 + amp * np.sin(w * t)).tolist()
        sp.velocity = (amp * w * np.cos(w * t)).tolist()
        sp_pub.publish(sp)

    loop = PeriodicLoop(0.001, tick, name="fake_source")
    loop.start()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        loop.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# -- measurement --------------------------------------------------------------------------------
class Listener:
    """In this process: takes valve_command at 1 kHz (as the sim node does) and keeps the
    controller's latest /diagnostics values."""

    def __init__(self) -> None:
        import numpy as np
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        from kbcrane_base.dds import use_udp_user_traffic_by_default
        from kbcrane_base.polled import PolledSubscription
        from kbcrane_base.realtime import PeriodicLoop
        from kbcrane_msgs.msg import ValveCommand

        self.np = np
        use_udp_user_traffic_by_default()
        rclpy.init()
        self.rclpy = rclpy
        self.node = rclpy.create_node("bench_control_listener", namespace=NS)
        self.cmd = PolledSubscription(self.node, ValveCommand, "valve_command")
        self.diag: dict[str, str] = {}
        self.diag_count = 0
        self.diag_during: list[dict[str, str]] = []  #: every controller status while recording
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._spin = threading.Thread(target=self.executor.spin, daemon=True)
        self._spin.start()
        self.recording = False
        self.rx: list[int] = []
        self.states: list[int] = []
        self.loop = PeriodicLoop(0.001, self._tick, name="listener")
        self.loop.start()

    def _on_diag(self, msg: Any) -> None:
        for s in msg.status:
            if "kbcrane_control_node" in s.name:
                self.diag = {kv.key: kv.value for kv in s.values}
                self.diag_count += 1
                if self.recording:
                    self.diag_during.append(self.diag)

    def _tick(self, _now: int) -> None:
        got = self.cmd.take_latest()
        if got is not None and self.recording:
            self.rx.append(got[1])
            self.states.append(int(got[0].state))

    def call_move(self, waypoints: list[list[float]], timeout: float = 20.0) -> str:
        from kbcrane_msgs.msg import Waypoint
        from kbcrane_msgs.srv import MoveWaypoints

        client = self.node.create_client(MoveWaypoints, "move_waypoints")
        if not client.wait_for_service(timeout_sec=timeout):
            return "move_waypoints service not available"
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            req = MoveWaypoints.Request()
            req.waypoints = [Waypoint(position=list(w)) for w in waypoints]
            fut = client.call_async(req)
            while not fut.done() and time.monotonic() < end:
                time.sleep(0.01)
            res = fut.result() if fut.done() else None
            if res is not None and res.accepted:
                return f"accepted, goal {res.goal_id}, planned {res.duration:.1f} s"
            time.sleep(0.5)  # e.g. no state yet
        return f"goal not accepted: {res.message if res is not None else 'no answer'}"

    def close(self) -> None:
        self.loop.stop()
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def over_run(snapshots: list[dict[str, str]], first: dict[str, str], last: dict[str, str]) -> dict[str, float]:
    """The controller's figures over a whole measurement from its 1 Hz diagnostics, each a
    snapshot of its last 4096 ticks: counters as differences between the ``first`` and ``last``
    snapshot; window figures as the median (p50s) or the worst window (p99s, maxima)."""
    import numpy as np

    def col(key: str) -> list[float]:
        vals = []
        for d in snapshots:
            try:
                vals.append(float(d[key]))
            except (KeyError, ValueError):
                pass
        return vals

    def delta(key: str) -> float:
        try:
            return float(last[key]) - float(first[key])
        except (KeyError, ValueError):
            return math.nan

    def agg(key: str, how: Any) -> float:
        vals = col(key)
        return float(how(vals)) if vals else math.nan

    return {
        "ticks": delta("ticks"),
        "states_taken": delta("states_taken"),
        "overruns": delta("overruns"),
        "state_watchdog_trips": delta("state_watchdog_trips"),
        "rate_hz": agg("rate_hz", np.mean),
        "period_p50_ms": agg("period_p50_ms", np.median),
        "period_p99_ms": agg("period_p99_ms", max),
        "period_max_ms": agg("period_max_ms", max),
        "compute_p50_ms": agg("compute_p50_ms", np.median),
        "compute_max_ms": agg("compute_max_ms", max),
        "latency_state_to_command_p50_ms": agg("latency_state_to_command_p50_ms", np.median),
        "latency_state_to_command_p99_ms": agg("latency_state_to_command_p99_ms", max),
    }


def measure(graph: str, duration: float, warmup: float, log_dir: Path,
            listener: Listener, tag: str = "", rt_priority: int = 0) -> dict[str, Any]:
    """Run one configuration; returns its figures. ``rt_priority`` > 0: every node's loop
    thread asks for SCHED_FIFO at that priority (its ``rt_priority`` parameter)."""
    import numpy as np

    procs: dict[str, Proc] = {}
    note = ""
    load0 = os.getloadavg()[0]
    try:
        name = f"control_{tag}"
        rt = {"rt_priority": rt_priority} if rt_priority > 0 else {}
        params = params_with(log_dir, name, "kbcrane_control_node", rt) if rt else CONFIG
        procs["control"] = Proc(name, node_cmd("kbcrane_control_node", params), log_dir)
        if graph == "sim":
            for node in ("sim", "path"):
                exe = f"kbcrane_{node}_node"
                node_params = params_with(log_dir, f"{node}_{tag}", exe, rt) if rt else CONFIG
                procs[node] = Proc(node, node_cmd(exe, node_params), log_dir)
            from kbcrane_path.waypoints_file import load_demo_path

            note = listener.call_move([list(w) for w in load_demo_path().waypoints])
        else:
            procs["source"] = Proc("fake_source", [sys.executable, __file__, "--_fake-source"], log_dir)
        time.sleep(warmup)
        dead = [n for n, p in procs.items() if p.p.poll() is not None]
        if dead:
            return {"error": f"processes ended early: {dead} (logs in {log_dir})", "note": note}
        cpu0 = {n: p.cpu_s() for n, p in procs.items()}
        listener.rx.clear()
        listener.states.clear()
        listener.diag_during.clear()
        first = dict(listener.diag)
        listener.recording = True
        t0 = time.monotonic()
        time.sleep(duration)
        listener.recording = False
        elapsed = time.monotonic() - t0
        cpu = {n: (p.cpu_s() - cpu0[n]) / elapsed * 100 for n, p in procs.items()}
        # One more status after the measurement covers its last ticks.
        n_diag = listener.diag_count
        end = time.monotonic() + 3
        while listener.diag_count < n_diag + 1 and time.monotonic() < end:
            time.sleep(0.05)
        d = dict(listener.diag)
        run = over_run([*listener.diag_during, d], first, d)
    finally:
        for p in procs.values():
            p.stop()
    rx = np.array(listener.rx, dtype=np.int64)
    gaps = np.diff(rx) / 1e6 if len(rx) > 1 else np.zeros(1)
    states = np.array(listener.states)

    def f(key: str) -> float:
        try:
            return float(d[key])
        except (KeyError, ValueError):
            return math.nan

    ticks = run["ticks"]
    return {
        "graph": graph,
        "load_avg_1min": round((load0 + os.getloadavg()[0]) / 2, 2),
        "state_taken_per_tick": run["states_taken"] / ticks if ticks else math.nan,
        "note": note,
        "duration_s": round(elapsed, 1),
        "rate_hz": run["rate_hz"],
        "period_p50_ms": run["period_p50_ms"],
        "period_p99_ms": run["period_p99_ms"],
        "period_max_ms": run["period_max_ms"],
        "overruns_over_2ms": run["overruns"],
        "compute_p50_ms": run["compute_p50_ms"],
        "compute_max_ms": run["compute_max_ms"],
        "latency_state_to_command_p50_ms": run["latency_state_to_command_p50_ms"],
        "latency_state_to_command_p99_ms": run["latency_state_to_command_p99_ms"],
        "state_watchdog_trips": run["state_watchdog_trips"],
        "gc_collections_gen0_1_2": d.get("gc_collections_gen0_1_2", "?"),
        "gc_max_pause_ms": f("gc_max_pause_ms"),
        "controller_state_at_end": d.get("state", "?"),
        "controller_realtime": d.get("realtime", "?"),
        "commands_received_per_s": round(len(rx) / elapsed, 1),
        "command_interarrival_p99_ms": float(np.percentile(gaps, 99)),
        "command_max_gap_ms": float(gaps.max()),
        "commands_in_run_pct": float((states == 0).mean() * 100) if len(states) else math.nan,
        "cpu_pct": {n: round(v, 1) for n, v in cpu.items()},
    }


def print_result(r: dict[str, Any]) -> None:
    if "error" in r:
        print(f"  ERROR: {r['error']}")
        return
    print(f"  [{r['graph']} graph, {r['duration_s']} s, load avg {r['load_avg_1min']}] {r['note']}")
    print(f"  loop: rate {r['rate_hz']:.1f} Hz, period p50 {r['period_p50_ms']:.3f} / p99 {r['period_p99_ms']:.3f} / "
          f"max {r['period_max_ms']:.2f} ms, overruns {r['overruns_over_2ms']:.0f}, compute p50 {r['compute_p50_ms']:.3f} "
          f"/ max {r['compute_max_ms']:.2f} ms")
    print(f"  state-to-command latency p50 {r['latency_state_to_command_p50_ms']:.3f} / p99 "
          f"{r['latency_state_to_command_p99_ms']:.3f} ms; state watchdog trips {r['state_watchdog_trips']:.0f}; "
          f"state at end {r['controller_state_at_end']}; gc {r['gc_collections_gen0_1_2']} max pause "
          f"{r['gc_max_pause_ms']:.2f} ms")
    print(f"  valve_command received {r['commands_received_per_s']:.1f}/s, inter-arrival p99 "
          f"{r['command_interarrival_p99_ms']:.2f} ms, max gap {r['command_max_gap_ms']:.1f} ms, RUN {r['commands_in_run_pct']:.1f} %")
    print(f"  new state on {r['state_taken_per_tick'] * 100:.1f} % of ticks; CPU % per process: {r['cpu_pct']}; "
          f"controller loop scheduling: {r['controller_realtime']}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="measurement time [s] (default 60)")
    ap.add_argument("--warmup", type=float, default=4.0, help="time before measuring [s]")
    ap.add_argument("--graph", choices=("sim", "fake"), default="sim")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="PRIO",
                    help="also measure with every loop thread at SCHED_FIFO PRIO (a tuned robot PC); runs "
                         "the graph in a network namespace that keeps root's CAP_SYS_NICE")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--_fake-source", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args._fake_source:
        return fake_source()
    ensure_isolated(keep_caps=args.rt_priority > 0)  # SCHED_FIFO is refused in a user namespace
    graph = args.graph
    if graph == "sim" and not (VENV_BIN / "kbcrane_sim_node").exists():
        graph = "fake"
    log_dir = Path(tempfile.mkdtemp(prefix="bench_control_"))
    listener = Listener()
    results: dict[str, Any] = {"log_dir": str(log_dir)}
    try:
        print(f"bench_control: main run ({graph} graph, {args.duration:g} s)")
        main_run = measure(graph, args.duration, args.warmup, log_dir, listener)
        if "error" in main_run and graph == "sim":
            print(f"  sim graph failed ({main_run['error']}); falling back to the fake graph")
            graph = "fake"
            main_run = measure(graph, args.duration, args.warmup, log_dir, listener)
        print_result(main_run)
        results["main"] = main_run
        targets = {"rate_hz": ">= 999", "period_p99_ms": "<= 1.2", "period_max_ms": "<= 5"}
        results["targets"] = {f"{run}.{k}": v for run in ("main", "rt") for k, v in targets.items()}
        if args.rt_priority > 0:
            print(f"bench_control: SCHED_FIFO run (every loop thread at priority {args.rt_priority}, "
                  f"{args.duration:g} s)")
            rt_run = measure(graph, args.duration, args.warmup, log_dir, listener, tag="rt_",
                             rt_priority=args.rt_priority)
            print_result(rt_run)
            results["rt"] = rt_run
    finally:
        listener.close()
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

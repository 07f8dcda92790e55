"""Benchmark: do the surviving nodes stall when a peer is killed with SIGKILL?

    scripts/isolated.sh .venv/bin/python bench/bench_kill.py [--kills 20] [--transport udp|shm|both]
        [--json PATH]

Starts kbcrane_sim_node, kbcrane_control_node and kbcrane_path_node as separate processes, then
``--kills`` times: SIGKILL one of the controller and the path node (alternating), watch the two
survivors for 3 s, restart the victim, let the graph settle. A listener in this process records
when it last received each survivor's 1 kHz stream (sim: actuator_state, controller:
valve_command, path node: setpoint); the figure per kill is each survivor's longest silence.

``--transport``: ``udp`` (the nodes' default profile, user data over UDP only, see
``kbcrane_base.use_udp_user_traffic_by_default``), ``shm`` (rmw_fastrtps's own choice
under LOCALHOST discovery: shared memory between processes on this host, via an empty profile
file) or ``both``. Measured here with shared memory: a survivor's loop stood 1-2 s inside
``publish()`` after some kills.

Target (issue 7): the survivors never stall; counted here as a silence over 0.25 s (the e2e
tests' bound). Prints figures; ``--json PATH`` writes them.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from benchlib import CONFIG, VENV_BIN, Proc, ensure_isolated

NS = "/benchkill"
NODES = ("sim", "control", "path")
VICTIMS = ("control", "path")
STALL_S = 0.25


def profile_file(transport: str, folder: Path) -> str:
    """The Fast DDS profile file the nodes get for ``transport`` (FASTRTPS_DEFAULT_PROFILES_FILE)."""
    from kbcrane_base.dds import FASTDDS_DEFAULTS_PROFILE_XML, UDP_PROFILE

    if transport == "udp":
        return str(UDP_PROFILE)
    path = folder / "fastdds_defaults.xml"
    path.write_text(FASTDDS_DEFAULTS_PROFILE_XML)
    return str(path)


class Graph:
    """The three node processes, all under one Fast DDS profile; a victim restarts with a new log."""

    def __init__(self, log_dir: Path, profile: str) -> None:
        from kbcrane_base.dds import PROFILES_ENV

        self.log_dir = log_dir
        self.env = {PROFILES_ENV: profile}
        self.procs: dict[str, Proc] = {}
        self.starts = 0
        for name in NODES:
            self.start(name)

    def start(self, name: str) -> None:
        self.starts += 1
        cmd = [str(VENV_BIN / f"kbcrane_{name}_node"), "--ros-args", "-r", f"__ns:={NS}", "--params-file", str(CONFIG)]
        self.procs[name] = Proc(f"{name}_{self.starts}", cmd, self.log_dir, env=self.env)

    def kill(self, name: str) -> None:
        self.procs[name].kill9()

    def stop(self) -> None:
        for p in self.procs.values():
            p.stop()


def run(kills: int, transport: str, settle_s: float = 3.0) -> dict[str, Any]:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from kbcrane_base.dds import use_udp_user_traffic_by_default
    from kbcrane_base.qos import LISTEN_QOS
    from kbcrane_msgs.msg import ActuatorSetpoint, ValveCommand

    log_dir = Path(tempfile.mkdtemp(prefix=f"bench_kill_{transport}_"))
    graph = Graph(log_dir, profile_file(transport, log_dir))
    # The listener is never killed, so its own transport does not change what the survivors do;
    # Fast DDS reads a profile file once per process, so it keeps the UDP one for every run.
    use_udp_user_traffic_by_default()
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_kill_listener", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    last = dict.fromkeys(NODES, time.monotonic())
    streams = {"sim": (JointState, "actuator_state"), "control": (ValveCommand, "valve_command"),
               "path": (ActuatorSetpoint, "setpoint")}
    for name, (msg_type, topic) in streams.items():
        node.create_subscription(msg_type, f"{NS}/{topic}", lambda _m, n=name: last.__setitem__(n, time.monotonic()),
                                 LISTEN_QOS)
    watching: set[str] = set()
    worst: dict[str, float] = {}
    lock = threading.Lock()
    done = threading.Event()

    def watch() -> None:
        while not done.wait(0.005):
            now = time.monotonic()
            with lock:
                for name in watching:
                    worst[name] = max(worst.get(name, 0.0), now - last[name])

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    def all_streaming(within: float = 0.05) -> bool:
        now = time.monotonic()
        return all(now - last[n] < within for n in NODES)

    per_kill: list[dict[str, Any]] = []  # printed as it goes; the JSON keeps the summary
    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        spin(10.0)
        for k in range(kills):
            victim = VICTIMS[k % len(VICTIMS)]
            end = time.monotonic() + 20.0
            while not all_streaming() and time.monotonic() < end:
                spin(0.1)
            spin(1.0 + random.random())  # kill at a random phase of the victim's loop
            with lock:
                worst.clear()
                watching.update(n for n in NODES if n != victim)
            graph.kill(victim)
            spin(3.0)
            with lock:
                watching.clear()
                silences = dict(worst)
            per_kill.append({"victim": victim, "silence_s": silences})
            print(f"kill {k + 1}/{kills} of {victim}: longest survivor silence "
                  + ", ".join(f"{n} {s * 1e3:.0f} ms" for n, s in silences.items()), flush=True)
            graph.start(victim)
            spin(settle_s)
    finally:
        done.set()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        graph.stop()
    silences = [s for k in per_kill for s in k["silence_s"].values()]
    return {
        "transport": transport,
        "kills": len(per_kill),
        "stalls_over_0_25_s": sum(s > STALL_S for s in silences),
        "silence_p50_ms": 1e3 * sorted(silences)[len(silences) // 2] if silences else None,
        "silence_max_ms": 1e3 * max(silences) if silences else None,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kills", type=int, default=20, help="kills per transport (default 20)")
    ap.add_argument("--transport", choices=("udp", "shm", "both"), default="udp")
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    args = ap.parse_args()
    ensure_isolated()
    transports = ("udp", "shm") if args.transport == "both" else (args.transport,)
    results = [run(args.kills, t) for t in transports]
    figures: dict[str, Any] = {r["transport"]: {k: v for k, v in r.items() if k != "transport"} for r in results}
    figures["targets"] = {f"{t}.stalls_over_0_25_s": 0 for t in transports}
    for r in results:
        print(f"[{r['transport']}] {r['kills']} kills: survivor stalls over {STALL_S} s: {r['stalls_over_0_25_s']}; "
              f"longest survivor silence p50 {r['silence_p50_ms']:.0f} ms, max {r['silence_max_ms']:.0f} ms")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

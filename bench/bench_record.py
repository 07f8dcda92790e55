#!/usr/bin/env python3
"""Benchmark of ``kbcrane record``: CPU and losses recording three 1 kHz streams to MCAP.

A publisher process (the CLI tests' peer, ``src/kbcrane_path/test/cli_peer.py --streams HZ``)
sends actuator_state, setpoint and valve_command at HZ (each message numbered), plus
path_status and /diagnostics. For each mode a recorder runs as its own process for
``--duration`` seconds and writes an MCAP file:

- ``poll``: the shipped :class:`kbcrane_cli.recorder.Recorder` (raw subscriptions taken by
  the main loop every ~2 ms, bypassing the executor; a writer thread does the file I/O);
- ``callback``: the same sink fed from raw executor callbacks (the textbook rclpy way).

Reported per mode: recorder CPU while recording [% of one core] and per message [us] (the
process start-up, measured by a 0.05 s recording, subtracted), messages per second per stream,
messages lost (numbers missing between the first and the last received), largest gap between
receive times [ms]. For the shipped recorder's file it also times reading it back with
``load_run``, with and without its fast decoders; ``--read RUN.mcap`` times only that, on any
recording (a demo's: ``runs/*-demo/demo.mcap``), and needs no ROS. The rest needs ROS, so run it inside the private network namespace:
    scripts/isolated.sh .venv/bin/python bench/bench_record.py [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
PEER = REPO / "src" / "kbcrane_path" / "test" / "cli_peer.py"
NS = f"/kbbench{os.getpid()}"
STREAMS = ("actuator_state", "setpoint", "valve_command")


def child(mode: str, out: str, duration: float, ns: str) -> int:
    """Record in this process (the parent measures its CPU)."""
    from kbcrane_cli.client import CraneClient
    from kbcrane_cli.main import record_topics
    from kbcrane_cli.recorder import McapSink, Recorder

    with CraneClient(ns) as crane:
        sink = McapSink(out)
        topics = record_topics(crane.namespace)
        if mode == "poll":
            rec = Recorder(crane.node, sink, topics)
            end = time.monotonic() + duration
            while time.monotonic() < end:
                rec.poll()
                crane.spin_once(0.002)
            rec.close()
        else:
            from kbcrane_cli.msg_defs import type_name_of

            slots: dict[str, int] = {}

            def tap(topic: Any) -> Callable[[bytes, dict], None]:
                def cb(data: bytes, info: dict) -> None:
                    if topic.name not in slots:
                        slots[topic.name] = sink.add_channel(topic.name, type_name_of(topic.msg_type))
                    received = info.get("received_timestamp") or time.time_ns()
                    sink.put(slots[topic.name], received, info.get("source_timestamp") or received, data)

                return cb

            for t in topics:
                crane.node.create_subscription(t.msg_type, t.name, tap(t), t.qos, raw=True)
            crane.spin_for(duration)
        sink.close()
    return 0


def analyse(path: str, ns: str, duration: float) -> dict[str, float]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from mcap_ros2.reader import read_ros2_messages

        out: dict[str, float] = {}
        for name in STREAMS:
            ks, lt = [], []
            for m in read_ros2_messages(path, topics=[f"{ns}/{name}"]):
                ks.append(m.ros_msg.header.stamp.sec - 1000)
                lt.append(m.log_time_ns)
            if len(ks) < 2:
                out[f"{name}.rate_hz"] = 0.0
                continue
            k = np.array(ks)
            t = np.sort(np.array(lt))
            out[f"{name}.rate_hz"] = len(k) / ((t[-1] - t[0]) / 1e9)
            out[f"{name}.lost"] = float(k.max() - k.min() + 1 - len(set(ks)))
            out[f"{name}.max_gap_ms"] = float(np.diff(t).max() / 1e6)
    return out


def read_figures(path: str, ns: str) -> dict[str, float]:
    """How long :func:`kbcrane_cli.recording.load_run` (``kbcrane plot``, the e2e tests) takes
    on the file: with the schema-gated fast decoders it ships with, and with mcap_ros2's generic
    decoder alone (the fast ones switched off), both on the same file, best of three."""
    import kbcrane_cli.recording as recording

    def best(repeats: int = 3) -> tuple[float, int]:
        times, n = [], 0
        for _ in range(repeats):
            start = time.perf_counter()
            run = recording.load_run(path, ns)
            times.append(time.perf_counter() - start)
            n = len(run.state_t) + len(run.sp_t) + len(run.cmd_t) + len(run.status)
        return min(times), n

    fast_s, n = best()
    shipped = recording.decoder_for
    recording.decoder_for = lambda *_args: None
    try:
        generic_s, _ = best()
    finally:
        recording.decoder_for = shipped
    return {
        "load_run.messages": float(n),
        "load_run.s": fast_s,
        "load_run.us_per_message": 1e6 * fast_s / n if n else float("nan"),
        "load_run.generic_decoder_s": generic_s,
        "load_run.generic_us_per_message": 1e6 * generic_s / n if n else float("nan"),
    }


def run_mode(mode: str, duration: float, startup_cpu: float = 0.0) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / f"{mode}.mcap")
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.monotonic()
        proc = subprocess.run(
            [sys.executable, __file__, "--child", mode, "--out", path, "--duration", str(duration), "--ns", NS],
            check=False,
        )
        wall = time.monotonic() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            raise SystemExit(f"recorder ({mode}) failed with {proc.returncode}")
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        result = {"cpu_s": cpu, "wall_s": wall}
        result.update(analyse(path, NS, duration))
        if mode == "poll" and startup_cpu > 0:
            result.update(read_figures(path, NS))
        if startup_cpu > 0:
            # Recording cost without the process start-up (imports, discovery, file finish).
            n = sum(result.get(f"{s}.rate_hz", 0.0) for s in STREAMS) * duration
            result["recording_cpu_percent"] = 100.0 * max(0.0, cpu - startup_cpu) / duration
            result["cpu_us_per_message"] = 1e6 * max(0.0, cpu - startup_cpu) / n if n else float("nan")
        return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--rate", type=float, default=1000.0, help="publish rate of each stream [Hz]")
    ap.add_argument("--modes", default="poll,callback")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    ap.add_argument("--ns", default=NS, help=argparse.SUPPRESS)
    ap.add_argument("--read", metavar="RUN.mcap", help="only time load_run on this recording (no ROS), e.g. a demo's")
    args = ap.parse_args()
    if args.read:
        from mcap.reader import make_reader

        from kbcrane_cli.recording import find_namespace

        with open(args.read, "rb") as f:
            summary = make_reader(f).get_summary()
        ns = find_namespace([ch.topic for ch in summary.channels.values()] if summary else [])
        text = json.dumps({"file": args.read, **read_figures(args.read, ns)}, indent=2)
        print(text)
        if args.json:
            Path(args.json).write_text(text + "\n")
        return 0
    if args.child:
        return child(args.child, args.out, args.duration, args.ns)
    if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST":
        print("bench_record needs the private network namespace: scripts/isolated.sh ...", file=sys.stderr)
        return 2
    peer = subprocess.Popen(
        [sys.executable, str(PEER), "--streams", str(args.rate), "--ros-args", "-r", f"__ns:={NS}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        time.sleep(1.0)
        startup = run_mode("poll", 0.05)["cpu_s"]  # start-up and shutdown alone
        results = {
            "publish_rate_hz": args.rate,
            "duration_s": args.duration,
            "startup_cpu_s": startup,
            **{m: run_mode(m, args.duration, startup) for m in args.modes.split(",")},
        }
    finally:
        os.kill(peer.pid, signal.SIGINT)
        peer.wait(10)
    text = json.dumps(results, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``kbcrane record``: every kbcrane topic to MCAP (Foxglove, rosbag2), until Ctrl-C."""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from pathlib import Path
from typing import Any

from kbcrane_base.command import EXIT_OK, EXIT_UNREACHABLE, Command, UsageError
from kbcrane_cli.common import crane_client, print_error


def record_topics(namespace: str) -> list[Any]:
    """The five kbcrane topics with the subscription QoS the recorder uses."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from kbcrane_base.qos import LISTEN_QOS, STATUS_QOS
    from kbcrane_cli.client import join_name
    from kbcrane_cli.recorder import RecordTopic
    from kbcrane_msgs.msg import ActuatorSetpoint, PathStatus, ValveCommand

    # Best effort matches reliable and best-effort writers of the 1 kHz streams; depth 100
    # absorbs executor hiccups of up to 0.1 s without loss. path_status is reliable +
    # transient local (its writer's profile), so the recording starts with the current status.
    return [
        RecordTopic(join_name(namespace, "actuator_state"), JointState, LISTEN_QOS),
        RecordTopic(join_name(namespace, "setpoint"), ActuatorSetpoint, LISTEN_QOS),
        RecordTopic(join_name(namespace, "valve_command"), ValveCommand, LISTEN_QOS),
        RecordTopic(join_name(namespace, "path_status"), PathStatus, STATUS_QOS),
        # The payload's sway (the sim with a rope, or a hook sensor): in the file when published.
        RecordTopic(join_name(namespace, "payload_state"), JointState, LISTEN_QOS),
        RecordTopic("/diagnostics", DiagnosticArray, LISTEN_QOS),
    ]


def cmd_record(args: argparse.Namespace, interrupt: threading.Event) -> int:
    import socket

    from kbcrane_cli.recorder import McapSink, Recorder

    out = Path(args.out)
    if out.suffix.lower() != ".mcap":
        raise UsageError(f"{out}: the output file must end in .mcap")
    if out.exists() and not args.force:
        raise UsageError(f"{out} exists (use --force to overwrite)")
    if not out.parent.is_dir():
        raise UsageError(f"{out.parent} is not a directory")
    with crane_client(args, interrupt) as crane:
        topics = record_topics(crane.namespace)
        sink = McapSink(
            out,
            compression=args.compression,
            metadata={
                "namespace": crane.namespace,
                "host": socket.gethostname(),
                "start_time_ns": str(time.time_ns()),
                "tool": "kbcrane record",
            },
        )
        try:
            recorder = Recorder(
                crane.node,
                sink,
                topics,
                on_first_message=lambda name: print(f"receiving {name}", file=sys.stderr, flush=True),
            )
            print(
                f"recording {len(topics)} topics of {crane.namespace} to {out}"
                + (f" for {args.duration:g} s" if args.duration else " until Ctrl-C"),
                file=sys.stderr,
                flush=True,
            )
            start = time.monotonic()
            end = start + args.duration if args.duration else math.inf
            while not interrupt.is_set() and time.monotonic() < end:
                recorder.poll()
                # Doubles as the poll period: waits up to 2 ms unless another callback is ready.
                crane.spin_once(0.002)
            elapsed = time.monotonic() - start
            recorder.close()
        finally:
            stats = sink.close()
    total = sum(stats.counts.values())
    print(f"recorded file={out} duration={elapsed:.2f} messages={total} dropped={stats.dropped}", flush=True)
    for t in topics:
        n = stats.counts.get(t.name, 0)
        print(f"  {t.name}: {n} messages ({n / elapsed if elapsed > 0 else 0:.0f}/s)", flush=True)
    # /diagnostics is shared by every node on the domain: only the crane's own topics tell
    # whether its graph was heard.
    if sum(stats.counts.get(t.name, 0) for t in topics if t.name.startswith(crane.namespace.rstrip("/") + "/")) == 0:
        print_error(f"nothing recorded from {crane.namespace} in {elapsed:.1f} s: is the graph running in that namespace?")
        return EXIT_UNREACHABLE
    return EXIT_OK


def _args_record(p: argparse.ArgumentParser) -> None:
    p.add_argument("out", help="output file, OUT.mcap")
    p.add_argument("-d", "--duration", type=float, default=0.0, help="seconds to record (0: until Ctrl-C/SIGTERM)")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    p.add_argument("--force", action="store_true", help="overwrite OUT.mcap")



RECORD = Command("record every kbcrane topic to MCAP (Foxglove, rosbag2)", _args_record, cmd_record)

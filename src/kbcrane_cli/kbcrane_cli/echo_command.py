"""``kbcrane echo``: print a kbcrane topic, rate limited (stands in for ``ros2 topic echo``)."""

from __future__ import annotations

import argparse
import math
import threading
import time
from collections.abc import Callable
from typing import Any

from kbcrane_base.command import EXIT_INTERRUPTED, EXIT_OK, EXIT_UNREACHABLE, Command
from kbcrane_cli.common import crane_client, fmt_vec, print_error


def _stamp(msg: Any) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _format_state(msg: Any) -> str:
    names = list(msg.name) or [f"a{i}" for i in range(len(msg.position))]
    pos = " ".join(f"{n}={p:.4f}" for n, p in zip(names, msg.position))
    vel = f" velocity={fmt_vec(msg.velocity)}" if len(msg.velocity) else ""
    return f"t={_stamp(msg):.3f} {pos}{vel}"


def _format_setpoint(msg: Any) -> str:
    return (
        f"t={_stamp(msg):.3f} goal_id={msg.goal_id} segment={msg.segment} moving={int(msg.moving)}"
        f" position={fmt_vec(msg.position)} velocity={fmt_vec(msg.velocity)}"
    )


_CMD_STATES = {0: "RUN", 1: "HOLD", 2: "NEUTRAL"}


def _format_command(msg: Any) -> str:
    return (
        f"t={_stamp(msg):.3f} state={_CMD_STATES.get(msg.state, msg.state)} u={fmt_vec(msg.u, 3)}"
        f" u_raw={fmt_vec(msg.u_raw, 3)} e={fmt_vec(msg.position_error, 4)}"
    )


def _format_status(msg: Any) -> str:
    from kbcrane_cli.client import PathStatusInfo

    return f"t={_stamp(msg):.3f} {PathStatusInfo.from_msg(msg).describe()}"


def _echo_topics() -> dict[str, tuple[str, Any, Callable[[Any], str], Any]]:
    from sensor_msgs.msg import JointState

    from kbcrane_base.qos import LISTEN_QOS, STATUS_QOS
    from kbcrane_msgs.msg import ActuatorSetpoint, PathStatus, ValveCommand

    return {
        "state": ("actuator_state", JointState, _format_state, LISTEN_QOS),
        "setpoint": ("setpoint", ActuatorSetpoint, _format_setpoint, LISTEN_QOS),
        "command": ("valve_command", ValveCommand, _format_command, LISTEN_QOS),
        "status": ("path_status", PathStatus, _format_status, STATUS_QOS),
    }


ECHO_CHOICES = ("state", "setpoint", "command", "status")


def cmd_echo(args: argparse.Namespace, interrupt: threading.Event) -> int:
    """Print a topic. The subscription is polled raw (as the recorder does): messages are
    taken as CDR bytes and only the printed ones are deserialized, so echoing a 1 kHz
    stream at 10 lines/s costs little CPU on a machine that also runs the graph."""
    from rclpy.serialization import deserialize_message

    from kbcrane_base.polled import PolledSubscription

    topic, msg_type, fmt, qos = _echo_topics()[args.topic]
    period = 1.0 / args.rate if args.rate > 0 else 0.0
    received = printed = 0
    last = -math.inf

    def show(data: bytes) -> None:
        nonlocal printed, last
        print(fmt(deserialize_message(data, msg_type)), flush=True)
        printed += 1
        now = time.monotonic()
        # Keep the average at --rate despite the poll granularity, without bursts after a gap.
        last = max(last + period, now - period)

    with crane_client(args, interrupt) as crane:
        sub = PolledSubscription(crane.node, msg_type, topic, qos, raw=True)
        name = f"{crane.namespace.rstrip('/')}/{topic}"
        first_deadline = time.monotonic() + args.timeout if args.timeout > 0 else math.inf
        while not interrupt.is_set() and not (args.count and printed >= args.count):
            if period == 0.0:
                for data, _received, _source in sub.take_all():
                    received += 1
                    show(data)
                    if args.count and printed >= args.count:
                        break
            else:
                newest = sub.take_latest(max_drain=10_000)
                if newest is not None:
                    received += 1
                    if time.monotonic() - last >= period:
                        show(newest[0])
            if received == 0 and time.monotonic() > first_deadline:
                print_error(f"no message on {name} within {args.timeout:g} s: is the graph running?")
                return EXIT_UNREACHABLE
            crane.spin_once(0.002 if period == 0.0 else min(0.01, period / 4))
        if interrupt.is_set():
            return EXIT_INTERRUPTED
    return EXIT_OK


def _args_echo(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "topic", choices=ECHO_CHOICES, help="state=actuator_state, setpoint, command=valve_command, status=path_status"
    )
    p.add_argument("-n", "--count", type=int, default=0, help="exit after N lines (0: until Ctrl-C)")
    p.add_argument("-r", "--rate", type=float, default=10.0, help="at most HZ lines per second (0: every message)")



ECHO = Command("print a topic, rate limited", _args_echo, cmd_echo)

"""Run one node in its own process: init, spin, clean shutdown, a clear exit on bad config."""

from __future__ import annotations

import signal
import sys
from typing import Any, Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from kbcrane_base.dds import use_udp_user_traffic_by_default
from kbcrane_base.param_values import ConfigError


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Init rclpy, build the node, spin a SingleThreadedExecutor, shut down cleanly.

    Why SingleThreadedExecutor: Jazzy's MultiThreadedExecutor busy-loops on queued tasks
    (rclpy 1452) and burns a core (figures: docs/measurements.md, 'Executors'). SIGTERM ends
    the spin like Ctrl-C. A bad configuration ends the process with exit code 2 and one clear
    line naming the problem.

    :returns: process exit code (0 clean, also when the stop races a callback; 2 configuration
        error).
    """
    use_udp_user_traffic_by_default()
    rclpy.init(args=args)
    node: Node | None = None
    code = 0

    def _on_sigterm(_signum: int, _frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except ConfigError as exc:
        print(f"[FATAL] configuration error: {exc}", file=sys.stderr, flush=True)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - re-raised unless it is the shutdown's own race
        # Ctrl-C / SIGINT shuts rclpy's context down from its signal handler, possibly while the
        # executor runs a callback (a diagnostics timer publishing): that callback then fails
        # with "context is invalid" and the error ends spin(). It is the stop we were asked for,
        # not a fault; anything raised while the context is still valid is.
        if rclpy.ok():
            raise
        print(f"[INFO] stopped while a callback ran ({type(exc).__name__}: {exc})", file=sys.stderr, flush=True)
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code

"""Services every valve-driving node offers (sim and hw): ``estop`` / ``reset_estop``."""

from __future__ import annotations

from typing import Any, Callable

from rclpy.node import Node

from kbcrane_base.qos import SERVICE_QOS


def add_estop_services(node: Node, estop: Callable[[], str], reset_estop: Callable[[], str]) -> None:
    """Services ``estop`` and ``reset_estop`` (std_srvs/Trigger) of a node that drives valves.

    ``estop()`` must put the valves to neutral at once and latch; ``reset_estop()`` unlatches.
    Each returns the text for the reply and the log (ERROR for estop, WARN for the reset).
    """
    from std_srvs.srv import Trigger

    logger = node.get_logger()

    # Two functions, not one closure factory: rclpy keys a log call by its source line and
    # refuses a second severity at the same line ("Logger severity cannot be changed").
    def on_estop(_req: Any, resp: Any) -> Any:
        resp.message = estop()
        resp.success = True
        logger.error(f"ESTOP: {resp.message}")
        return resp

    def on_reset(_req: Any, resp: Any) -> Any:
        resp.message = reset_estop()
        resp.success = True
        logger.warn(f"reset_estop: {resp.message}")
        return resp

    node.create_service(Trigger, "estop", on_estop, qos_profile=SERVICE_QOS)
    node.create_service(Trigger, "reset_estop", on_reset, qos_profile=SERVICE_QOS)

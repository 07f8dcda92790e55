"""The DDS transport of every kbcrane process: Fast DDS user data over UDP, not shared memory."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: kbcrane's profile: user data over UDP only (see :func:`use_udp_user_traffic_by_default`).
UDP_PROFILE = Path(__file__).with_name("fastdds_udp.xml")
#: A profile file that sets nothing (Fast DDS's and rmw_fastrtps's own choice: shared memory
#: between processes on one host); to measure against :data:`UDP_PROFILE`.
FASTDDS_DEFAULTS_PROFILE_XML = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>'
    '<participant profile_name="fastdds_defaults" is_default_profile="true"><rtps/></participant>'
    "</profiles></dds>\n"
)


def use_udp_user_traffic_by_default() -> str:
    """Make this process's DDS participant carry user data over UDP, never shared memory,
    unless the user chose a Fast DDS profile file.

    Why: over Fast DDS shared memory, a peer process killed (SIGKILL, a crash) while it holds
    the inter-process mutex of its receive port leaves that mutex locked. Every writer that then
    publishes to the dead peer blocks inside ``publish()`` on that lock
    (``SharedMemManager::Port::try_push -> interprocess_mutex::lock``) for up to seconds (figures:
    docs/measurements.md, 'Shared-memory transport after a kill'). rclpy's ``publish()`` holds
    the GIL, so the whole survivor stalls, its watchdogs too. Over UDP a dead peer only means
    datagrams nobody reads (``bench/bench_kill.py``).

    How: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` makes rmw_fastrtps register a shared
    memory and a UDP transport itself (so ``FASTDDS_BUILTIN_TRANSPORTS`` has no effect there);
    the profile instead sets the participant's default unicast locators to UDPv4 on every
    interface, so no kbcrane reader announces a shared-memory locator and no kbcrane writer
    pushes into a kbcrane peer's. A third-party node that announces one (a stock ``ros2`` tool)
    is still reached over shared memory: give it the same profile.
    Must run before ``rclpy.init`` (the participant is made then). A profile file of your own
    (``FASTRTPS_DEFAULT_PROFILES_FILE``) wins; copy the locator list of ``fastdds_udp.xml``.

    :returns: the profile file in effect.
    """
    return os.environ.setdefault(PROFILES_ENV, str(UDP_PROFILE))


def close_context(context: Any) -> None:
    """Shut a private rclpy context down and free its DDS participant now (idempotent).

    Why both: ``rclpy.try_shutdown`` stops the context, but its participant (its sockets, its
    announcements to every peer) lives until the context's handle is destroyed, which without
    :meth:`rclpy.context.Context.destroy` waits for Python's garbage collector; until then
    every node started after it still discovers it (a test process was seen holding several).
    """
    import rclpy
    from rclpy.exceptions import InvalidHandle

    try:
        rclpy.try_shutdown(context=context)
        context.destroy()
    except InvalidHandle:  # destroyed already: a second close
        pass


def context_ok(context: Any) -> bool:
    """``context.ok()``, and False once :func:`close_context` destroyed it (rclpy raises then)."""
    from rclpy.exceptions import InvalidHandle

    try:
        return bool(context.ok())
    except InvalidHandle:
        return False

"""Fixtures shared by the kbcrane packages' tests (import them in a test folder's conftest.py): start nodes as separate processes, a node in the test.

ROS tests need the private network namespace that ``scripts/test.sh`` (or
``scripts/isolated.sh``) sets up; outside one they are skipped with a message, never run.
"""

from __future__ import annotations

import gc
import os
import time
from pathlib import Path
from typing import Callable, Iterator

import pytest

from kbcrane_base.share import default_crane_file
from kbcrane_base.testing.processes import NodeProcess, executable, override_params_file


def _isolated() -> bool:
    return os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST" and "ROS_DOMAIN_ID" in os.environ


@pytest.fixture(scope="session")
def ros_isolated() -> None:
    """Skip unless inside the private namespace (ROS traffic must not leave the machine)."""
    if not _isolated():
        pytest.skip("ROS test needs isolation: run it through scripts/test.sh or scripts/isolated.sh")


@pytest.fixture
def frozen_heap() -> Iterator[None]:
    """The test process's objects out of the garbage collector's walk while a ROS test runs.

    A full collection walks every object of the pytest process, which grows over a suite, and
    pauses every thread of it meanwhile: a pause longer than a node's watchdog timeout (the
    controller's state_timeout 20 ms, the hw node's command_timeout 50 ms) stops the streams a
    test publishes, and the nodes answer it as the fault it is (docs/measurements.md 'Pauses of
    the test process'). ``gc.freeze`` moves the objects there are so far to a generation that
    is never walked, as the nodes do at start; after the test they are collectable again.
    """
    gc.freeze()
    yield
    gc.unfreeze()


@pytest.fixture
def launch(ros_isolated: None, frozen_heap: None, tmp_path: Path) -> Iterator[Callable[..., NodeProcess]]:
    """Start kbcrane executables as separate processes; all are stopped at teardown.

    ``launch("kbcrane_sim_node", ns="/t1", params=FILE, overrides={"x": 1}, args=[...])``;
    ``params`` "" (the default) is the installed crane file, None none.
    """
    started: list[NodeProcess] = []

    def _launch(
        name_of_executable: str,
        ns: str = "/kbcrane",
        params: Path | str | None = "",
        overrides: dict[str, object] | None = None,
        args: list[str] | None = None,
        name: str | None = None,
        ros: bool = True,
        env: dict[str, str] | None = None,
    ) -> NodeProcess:
        cmd = [executable(name_of_executable), *(args or [])]
        if ros:
            cmd += ["--ros-args", "-r", f"__ns:={ns}"]
            if params is not None:
                cmd += ["--params-file", str(params or default_crane_file())]
            if overrides:
                cmd += ["--params-file", str(override_params_file(name_of_executable, overrides, tmp_path))]
        proc = NodeProcess(name or f"{name_of_executable}_{len(started)}", cmd, tmp_path)
        started.append(proc)
        return proc

    yield _launch
    for proc in reversed(started):
        proc.stop()


class RosTestNode:
    """A real rclpy node in the test process, with a helper to spin until a condition holds."""

    def __init__(self, name: str, ns: str) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from kbcrane_base.dds import use_udp_user_traffic_by_default

        self.context = Context()
        use_udp_user_traffic_by_default()  # the same transport as the nodes and tools (ros_io)
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, namespace=ns, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, end - time.monotonic())))

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``predicate()`` is true or ``timeout`` seconds pass; returns the last value."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return bool(predicate())

    def call(self, client, request, timeout: float = 10.0):
        """Call a service (waiting for it first) and return the response, or fail the test."""
        if not client.wait_for_service(timeout_sec=timeout):
            pytest.fail(f"service {client.srv_name} not available within {timeout} s")
        future = client.call_async(request)
        if not self.spin_until(future.done, timeout):
            pytest.fail(f"service {client.srv_name} did not answer within {timeout} s")
        return future.result()

    def set_parameter(self, node: str, name: str, value: object, timeout: float = 10.0):
        """Set one parameter of the node named ``node`` (full name) by its set_parameters
        service; returns the node's rcl_interfaces/SetParametersResult."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = self.node.create_client(SetParameters, f"{node}/set_parameters")
        try:
            req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
            return self.call(client, req, timeout).results[0]
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        from kbcrane_base.dds import close_context

        self.executor.shutdown()
        # rclpy's destroy_node leaves the waitables (an action client) alive, and each keeps the
        # context in use, so the participant would outlive close
        for waitable in list(self.node.waitables):
            destroy = getattr(waitable, "destroy", None)
            if destroy is not None:
                destroy()
        self.node.destroy_node()
        close_context(self.context)


@pytest.fixture
def test_node(ros_isolated: None, frozen_heap: None, request: pytest.FixtureRequest) -> Iterator[RosTestNode]:
    """A node named after the test in namespace ``/kbcrane``."""
    safe = "".join(c if c.isalnum() else "_" for c in request.node.name)[:40]
    node = RosTestNode(f"test_{safe}_{os.getpid()}", "/kbcrane")
    yield node
    node.close()

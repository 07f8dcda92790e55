"""run_node's exits, each in a process of its own (rclpy.init once per process)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

#: A node whose timer shuts the context down and then publishes, as Ctrl-C does when rclpy's
#: signal handler runs while the diagnostics timer's callback is publishing.
_RACE = textwrap.dedent('''
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from kbcrane_base.node_runner import run_node

    class Racing(Node):
        def __init__(self):
            super().__init__("kbcrane_test_runner_race")
            self.pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
            self.create_timer(0.05, self.tick)

        def tick(self):
            self.context.shutdown()
            self.pub.publish(DiagnosticArray())  # raises: the publisher's context is invalid

    raise SystemExit(run_node(Racing))
''')

_FAULT = textwrap.dedent('''
    from rclpy.node import Node

    from kbcrane_base.node_runner import run_node

    class Faulty(Node):
        def __init__(self):
            super().__init__("kbcrane_test_runner_fault")
            self.create_timer(0.05, self.tick)

        def tick(self):
            raise RuntimeError("a real fault")

    raise SystemExit(run_node(Faulty))
''')


def _run(script: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)


def test_a_stop_racing_a_callback_is_a_clean_exit(ros_isolated) -> None:
    res = _run(_RACE)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "Traceback" not in res.stderr and "stopped while a callback ran" in res.stderr, res.stderr[-2000:]


def test_a_callback_fault_while_running_is_not_swallowed(ros_isolated) -> None:
    res = _run(_FAULT)
    assert res.returncode != 0
    assert "a real fault" in res.stderr, res.stderr[-2000:]

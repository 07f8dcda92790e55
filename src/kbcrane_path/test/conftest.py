"""Fixtures of these tests: the shared ones of kbcrane_base.testing."""

from kbcrane_base.testing.fixtures import frozen_heap, launch, ros_isolated, test_node  # noqa: F401 (fixtures)

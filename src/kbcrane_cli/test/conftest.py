"""Fixtures of these tests: the shared ones of kbcrane_testing."""

from kbcrane_testing.fixtures import launch, ros_isolated, test_node  # noqa: F401 (fixtures)

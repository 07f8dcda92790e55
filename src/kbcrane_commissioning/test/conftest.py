"""Fixtures of the kbcrane_commissioning tests."""

from __future__ import annotations

from kbcrane_base.testing.fixtures import frozen_heap, launch, ros_isolated, test_node  # noqa: F401 (fixtures)

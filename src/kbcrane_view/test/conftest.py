"""Fixtures of the kbcrane_view tests: the shared node fixtures, the default crane's geometry."""

from __future__ import annotations

import pytest

from kbcrane_base.testing.fixtures import frozen_heap, launch, ros_isolated, test_node  # noqa: F401 (fixtures)
from kbcrane_view.scene import CraneGeometry


@pytest.fixture(scope="session")
def geom() -> CraneGeometry:
    return CraneGeometry.load()

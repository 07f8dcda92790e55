"""Fixtures of the kbcrane_sim tests: the default crane's parameters."""

from __future__ import annotations

import pytest

from kbcrane_base.params_file import load_node_params
from kbcrane_base.testing.fixtures import frozen_heap, launch, ros_isolated, test_node  # noqa: F401 (fixtures)
from kbcrane_sim.plant import SimParams


@pytest.fixture(scope="session")
def raw_params() -> dict:
    """The kbcrane_sim_node parameters as a ROS node gets them (/** merged with its section)."""
    return load_node_params("kbcrane_sim_node")


@pytest.fixture(scope="session")
def params(raw_params: dict) -> SimParams:
    return SimParams.from_params(raw_params)


@pytest.fixture(scope="session")
def ringing(params: SimParams) -> SimParams:
    """The crane with a fast spool and no Coulomb friction or stiction, so a valve step rings.

    Neither changes the natural frequency (stiffness and inertia do); they only stop the
    free oscillation that the identification needs to see.
    """
    return params.replace(
        spool_time_constant=(0.002,) * 3, friction_static=(0.0,) * 3, friction_coulomb=(0.0,) * 3
    )

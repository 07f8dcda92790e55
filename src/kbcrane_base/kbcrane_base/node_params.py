"""Declaring a node's parameters and refusing changes it cannot take while running."""

from __future__ import annotations

from typing import Any, Iterable, Mapping

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node


def declare_params(node: Node, descriptions: Mapping[str, str]) -> dict[str, Any]:
    """Declare parameters (dynamically typed, no default) and return the ones that are set.

    Defaults and validation live in the core's ``from_params`` so the ROS-free code (tests,
    tuner) and the node behave the same. Dynamic typing lets a user write ``1000`` for a float
    without a type error from rcl; the core converts and checks the value and names it.
    """
    values: dict[str, Any] = {}
    for name, text in descriptions.items():
        param = node.declare_parameter(
            name, None, ParameterDescriptor(name=name, description=text, dynamic_typing=True)
        )
        if param.type_ != param.Type.NOT_SET:
            values[name] = param.value
    return values


def fixed_parameter_refusal(params: Iterable[Any], fixed: frozenset[str]) -> SetParametersResult | None:
    """The refusal of a parameter change that touches a name in ``fixed`` (read at start only),
    naming it; None when none does. Call it first in an on-set callback, before applying
    anything, so an atomic set that mixes a fixed and a changeable name changes nothing."""
    for p in params:
        if p.name in fixed:
            return SetParametersResult(
                successful=False, reason=f"'{p.name}' is read at start only; restart the node to change it"
            )
    return None


def refuse_parameter_changes(node: Node, names: Iterable[str]) -> None:
    """Refuse a change to any of ``names`` while the node runs, naming the parameter.

    For nodes that read their parameters once at start (path, hw): without this rcl would
    accept ``kbcrane param set`` / ``ros2 param set`` and report success for a value the node
    never uses, which on a crane is worse than a refusal.
    """
    fixed = frozenset(names)
    node.add_on_set_parameters_callback(lambda params: fixed_parameter_refusal(params, fixed)
                                        or SetParametersResult(successful=True))

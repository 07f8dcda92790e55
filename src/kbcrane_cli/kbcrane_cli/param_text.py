"""Parameter values typed on a command line, for ``kbcrane param`` (no rclpy, no messages).

A statically typed ROS 2 parameter refuses a value of another type ("Wrong parameter type"),
a dynamically typed one (kbcrane's nodes declare theirs so) silently takes the new type, and
YAML reads ``[5, 5, 20]`` as integers where ``k_p`` is a double array. So the text is read as
YAML, then converted to the type the node reports for the parameter now: integers become floats
where a double is declared, anything else that does not fit is an error naming the parameter,
its type and the text. A parameter that holds no value yet (``NOT_SET``: the node's built-in
default applies) gets the type its YAML gives, as ``ros2 param set`` does. The node's own
callback still validates the value (range, length, which parameters may change while running).

Type codes are rcl_interfaces/msg/ParameterType's.
"""

from __future__ import annotations

from typing import Any

import yaml

NOT_SET, BOOL, INTEGER, DOUBLE, STRING, BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY = range(10)

TYPE_NAMES = {
    NOT_SET: "not set", BOOL: "bool", INTEGER: "integer", DOUBLE: "double", STRING: "string",
    BYTE_ARRAY: "byte array", BOOL_ARRAY: "bool array", INTEGER_ARRAY: "integer array",
    DOUBLE_ARRAY: "double array", STRING_ARRAY: "string array",
}


class ParamTextError(ValueError):
    """The text does not give a value of the parameter's type; the message says why."""


def _scalar(value: Any, kind: int, what: str) -> Any:
    if kind == BOOL:
        if isinstance(value, bool):
            return value
    elif kind == INTEGER:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif kind == DOUBLE:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str):
            try:  # YAML 1.1 reads 1e-3 (no dot) as text; ROS's own parameter parser as a double
                return float(value)
            except ValueError:
                pass
    elif kind == STRING:
        if isinstance(value, str):
            return value
        if value is not None and not isinstance(value, (list, dict)):
            return str(value)  # a name that YAML took for a number or a bool: the text as typed
    raise ParamTextError(f"{what}: expected a {TYPE_NAMES[kind]}, got {value!r}")


_ELEMENT = {BOOL_ARRAY: BOOL, INTEGER_ARRAY: INTEGER, DOUBLE_ARRAY: DOUBLE, STRING_ARRAY: STRING}


def coerce(value: Any, kind: int, name: str) -> Any:
    """``value`` (from YAML) as the Python value of parameter type ``kind`` (a declared type;
    :func:`typed_value` resolves ``NOT_SET`` first).

    :raises ParamTextError: naming ``name``, the type and the value.
    """
    what = f"parameter '{name}' ({TYPE_NAMES.get(kind, kind)})"
    if kind in _ELEMENT:
        if not isinstance(value, list):
            raise ParamTextError(f"{what}: expected a list like [1.0, 2.0], got {value!r}")
        return [_scalar(v, _ELEMENT[kind], f"{what} element {i}") for i, v in enumerate(value)]
    if kind == BYTE_ARRAY:
        raise ParamTextError(f"{what}: byte arrays are not settable from the command line")
    return _scalar(value, kind, what)


def _kind_of(value: Any) -> int | None:
    if isinstance(value, bool):
        return BOOL
    if isinstance(value, int):
        return INTEGER
    if isinstance(value, float):
        return DOUBLE
    if isinstance(value, str):
        return STRING
    return None


def infer_kind(value: Any, name: str) -> int:
    """The type for a value of a declared parameter that holds none yet (``NOT_SET``: the node
    uses its built-in default), from the YAML value as ``ros2 param set`` does: ``true`` bool,
    ``3`` integer, ``0.5`` double, text string; a list by its elements, integers and doubles
    together as doubles.

    :raises ParamTextError: an empty list, a mapping, ``null``, or a list of mixed kinds.
    """
    scalar = _kind_of(value)
    if scalar is not None:
        return scalar
    if isinstance(value, list) and value:
        kinds = {_kind_of(v) for v in value}
        if kinds == {INTEGER, DOUBLE}:
            kinds = {DOUBLE}
        if len(kinds) == 1 and None not in kinds:
            return {BOOL: BOOL_ARRAY, INTEGER: INTEGER_ARRAY, DOUBLE: DOUBLE_ARRAY, STRING: STRING_ARRAY}[kinds.pop()]
    raise ParamTextError(
        f"parameter '{name}' (not set yet): cannot tell its type from {value!r}; "
        "give a number, true/false, text or a non-empty list of one kind"
    )


def typed_value(value: Any, kind: int, name: str) -> tuple[int, Any]:
    """``(type, value)`` to send for parameter ``name`` whose current type is ``kind``.

    ``value`` is command-line text (a ``str``, read as YAML: ``0.02``, ``true``, ``[5, 5, 20]``)
    or a value from a parameters file. It is converted to ``kind``; for ``NOT_SET`` the type
    comes from the value (:func:`infer_kind`).
    :raises ParamTextError: unreadable YAML, or a value that does not fit the type.
    """
    if isinstance(value, str):
        text = value
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ParamTextError(f"parameter '{name}': {text!r} is not a YAML value ({exc.problem or exc})") from None
        if kind == STRING and not isinstance(value, str):
            return STRING, text.strip()  # strings as typed: "007" stays "007"
    if kind == NOT_SET:
        kind = infer_kind(value, name)
    return kind, coerce(value, kind, name)


def parse_value(text: str, kind: int, name: str) -> Any:
    """The command-line text of a value as the Python value :func:`typed_value` sends."""
    return typed_value(text, kind, name)[1]


def split_assignment(text: str) -> tuple[str, str]:
    """``NAME=VALUE`` -> (NAME, VALUE). :raises ParamTextError: no ``=`` or no name."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise ParamTextError(f"expected NAME=VALUE (e.g. k_p=[5.0, 5.0, 20.0]), got {text!r}")
    return name.strip(), value


def format_value(value: Any) -> str:
    """A parameter value as one line of YAML flow style (what ``parse_value`` reads back)."""
    if isinstance(value, tuple):
        value = list(value)
    if isinstance(value, (bytes, bytearray)):
        value = list(value)
    if isinstance(value, list) and value and hasattr(value[0], "item"):
        value = [v.item() for v in value]  # numpy scalars (rclpy returns arrays for some types)
    text = yaml.safe_dump(value, default_flow_style=True, width=10_000).strip()
    return text.removesuffix("\n...").removesuffix(" ...")

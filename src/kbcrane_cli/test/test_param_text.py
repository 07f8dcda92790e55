"""Command-line parameter text for ``kbcrane param`` (pure: no ROS)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from kbcrane_cli.param_text import (
    BOOL,
    BOOL_ARRAY,
    BYTE_ARRAY,
    DOUBLE,
    DOUBLE_ARRAY,
    INTEGER,
    INTEGER_ARRAY,
    NOT_SET,
    STRING,
    STRING_ARRAY,
    ParamTextError,
    coerce,
    format_value,
    parse_value,
    split_assignment,
    typed_value,
)


def test_type_codes_are_rcl_interfaces():
    from rcl_interfaces.msg import ParameterType as T

    assert (NOT_SET, BOOL, INTEGER, DOUBLE, STRING, BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY,
            STRING_ARRAY) == (T.PARAMETER_NOT_SET, T.PARAMETER_BOOL, T.PARAMETER_INTEGER, T.PARAMETER_DOUBLE,
                              T.PARAMETER_STRING, T.PARAMETER_BYTE_ARRAY, T.PARAMETER_BOOL_ARRAY,
                              T.PARAMETER_INTEGER_ARRAY, T.PARAMETER_DOUBLE_ARRAY, T.PARAMETER_STRING_ARRAY)


@pytest.mark.parametrize("text, kind, expected", [
    ("[5, 5, 20]", DOUBLE_ARRAY, [5.0, 5.0, 20.0]),   # YAML integers where k_p is a double array
    ("[4.68, 4.72, 19.71]", DOUBLE_ARRAY, [4.68, 4.72, 19.71]),
    ("0.02", DOUBLE, 0.02),
    ("1", DOUBLE, 1.0),
    ("1e-3", DOUBLE, 0.001),       # YAML 1.1 reads 1e-3 as a string; the text is still a number
    ("500", INTEGER, 500),
    ("true", BOOL, True),
    ("[true, false, true]", BOOL_ARRAY, [True, False, True]),
    ("[1, 2]", INTEGER_ARRAY, [1, 2]),
    ("007", STRING, "007"),         # strings as typed, not YAML's number
    ("slew", STRING, "slew"),
    ("[slew, main]", STRING_ARRAY, ["slew", "main"]),
])
def test_parse_value_gives_the_declared_type(text, kind, expected):
    value = parse_value(text, kind, "p")
    assert value == expected
    if kind == DOUBLE:
        assert type(value) is float
    if kind == DOUBLE_ARRAY:
        assert all(type(v) is float for v in value)


@pytest.mark.parametrize("text, kind, match", [
    ("[1, 2", DOUBLE_ARRAY, "parameter 'p': '\\[1, 2' is not a YAML value"),
    ("5", DOUBLE_ARRAY, "parameter 'p' \\(double array\\): expected a list like"),
    ("[1, x]", DOUBLE_ARRAY, "parameter 'p' \\(double array\\) element 1: expected a double, got 'x'"),
    ("[1, true]", DOUBLE_ARRAY, "element 1: expected a double, got True"),  # a bool is no number
    ("0.5", INTEGER, "expected a integer, got 0.5"),
    ("yes please", BOOL, "expected a bool"),
    ("[1]", BYTE_ARRAY, "byte arrays are not settable"),
    ("[]", NOT_SET, "parameter 'p' \\(not set yet\\): cannot tell its type from \\[\\]"),
    ("[1, a]", NOT_SET, "cannot tell its type from \\[1, 'a'\\]"),
    ("{a: 1}", NOT_SET, "cannot tell its type"),
    ("", NOT_SET, "cannot tell its type from None"),
])
def test_bad_text_names_the_parameter_type_and_value(text, kind, match):
    with pytest.raises(ParamTextError, match=match):
        parse_value(text, kind, "p")


@pytest.mark.parametrize("text, expected, kind", [
    # A declared parameter holding no value yet (the node's built-in default applies): the type
    # comes from the YAML, as ros2 param set gives it.
    ("[0.1, 1.5, 1.4]", [0.1, 1.5, 1.4], DOUBLE_ARRAY),
    ("[0, 1.5, 1.4]", [0.0, 1.5, 1.4], DOUBLE_ARRAY),   # integers among doubles: doubles
    ("[1, 2]", [1, 2], INTEGER_ARRAY),
    ("40", 40, INTEGER),
    ("0.5", 0.5, DOUBLE),
    ("false", False, BOOL),
    ("[true, false]", [True, False], BOOL_ARRAY),
    ("can0", "can0", STRING),
    ("[a, b]", ["a", "b"], STRING_ARRAY),
])
def test_unset_parameters_take_the_type_the_yaml_gives(text, expected, kind):
    sent_kind, value = typed_value(text, NOT_SET, "p")  # the type and value kbcrane param sends
    assert value == expected and sent_kind == kind
    if kind == DOUBLE_ARRAY:
        assert all(type(v) is float for v in value)


def test_coerce_takes_values_from_a_parameters_file():
    assert coerce([1, 2.5, 3], DOUBLE_ARRAY, "k_p") == [1.0, 2.5, 3.0]
    assert typed_value([1, 2.5, 3], DOUBLE_ARRAY, "k_p") == (DOUBLE_ARRAY, [1.0, 2.5, 3.0])
    assert typed_value([0.1, 1.5, 1.4], NOT_SET, "initial_position") == (DOUBLE_ARRAY, [0.1, 1.5, 1.4])
    assert typed_value("007", STRING, "name") == (STRING, "007")
    assert coerce(3, DOUBLE, "u_tilde") == 3.0
    with pytest.raises(ParamTextError, match="'k_p' \\(double array\\)"):
        coerce(3.0, DOUBLE_ARRAY, "k_p")


@pytest.mark.parametrize("text, expected", [
    ("k_p=[5, 5, 20]", ("k_p", "[5, 5, 20]")),
    (" u_tilde = 0.1", ("u_tilde", " 0.1")),
    ("name=a=b", ("name", "a=b")),   # only the first '=' splits
])
def test_split_assignment(text, expected):
    assert split_assignment(text) == expected


@pytest.mark.parametrize("text", ["k_p", "=5", " =5"])
def test_split_assignment_needs_a_name_and_equals(text):
    with pytest.raises(ParamTextError, match="expected NAME=VALUE"):
        split_assignment(text)


def test_format_value_is_one_line():
    assert format_value([4.68, 4.72, 19.71]) == "[4.68, 4.72, 19.71]"
    assert format_value((True, False)) == "[true, false]"
    assert format_value(0.02) == "0.02"
    assert format_value("slew") == "slew"
    assert format_value(b"\x01\x02") == "[1, 2]"


def test_format_value_takes_numpy_arrays_rclpy_returns():
    np = pytest.importorskip("numpy")
    assert format_value(list(np.array([1.5, 2.0]))) == "[1.5, 2.0]"


finite = st.floats(allow_nan=False, allow_infinity=False)


@given(st.lists(finite, max_size=6))
def test_double_arrays_round_trip_through_the_text(values):
    """What ``kbcrane param get`` prints, ``kbcrane param set`` reads back exactly."""
    assert parse_value(format_value(values), DOUBLE_ARRAY, "p") == values


@given(finite)
def test_doubles_round_trip_through_the_text(value):
    back = parse_value(format_value(value), DOUBLE, "p")
    assert back == value and math.copysign(1.0, back) == math.copysign(1.0, value)


@given(st.text(alphabet=st.characters(blacklist_categories=("Cs", "Cc")), min_size=1, max_size=12))
def test_strings_round_trip_through_the_text(value):
    text = format_value(value)
    assert "\n" not in text
    assert parse_value(text, STRING, "p") == value

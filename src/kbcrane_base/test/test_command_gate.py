"""The valve-command gate shared by the sim and hw nodes: the README's safety rules (no command
for 50 ms -> neutral, two publishers -> neutral until one is left, a bad command -> neutral,
estop latched until reset), as examples and as a property against a reference model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kbcrane_base.command_gate import (
    ERROR,
    ERRORS,
    GATE_BITS,
    OK,
    WARN,
    CommandGate,
    Fault,
    describe,
    headline,
    severity,
)


def test_rules_in_order() -> None:
    gate = CommandGate(3, timeout=0.05)
    assert gate.faults == Fault.NO_COMMAND_YET
    assert np.all(gate.update(0.0, None) == 0.0)
    np.testing.assert_array_equal(gate.update(0.01, [0.1, 0.2, 0.3]), [0.1, 0.2, 0.3])
    assert gate.fresh
    np.testing.assert_array_equal(gate.update(0.05, None), [0.1, 0.2, 0.3])  # within 50 ms: held
    assert not gate.fresh
    assert np.all(gate.update(0.07, None) == 0.0)
    assert gate.faults == Fault.COMMAND_STALE and gate.timeouts == 1
    assert gate.last_trip_latency == pytest.approx(0.06)  # last command at 0.01, trip seen at 0.07
    np.testing.assert_array_equal(gate.update(0.08, [0.4, 0.0, 0.0]), [0.4, 0.0, 0.0])
    gate.set_publisher_count(2)
    assert np.all(gate.update(0.09, [0.4, 0.0, 0.0]) == 0.0)
    assert describe(gate.faults) == "multiple_publishers"
    gate.set_publisher_count(1)
    np.testing.assert_array_equal(gate.update(0.095, [0.4, 0.0, 0.0]), [0.4, 0.0, 0.0])  # one left
    assert np.all(gate.update(0.10, [0.1, 0.2]) == 0.0) and gate.faults == Fault.COMMAND_INVALID
    assert gate.last_invalid == "invalid valve_command: 2 values, expected 3"
    gate.estop()
    assert np.all(gate.update(0.11, [0.4, 0.0, 0.0]) == 0.0) and gate.faults == Fault.ESTOP
    assert gate.estopped
    assert gate.reset_estop() == "estop cleared; valves follow the next fresh valve_command"
    assert gate.faults == Fault.NO_COMMAND_YET, "after reset only a fresh command drives"
    assert np.all(gate.update(0.115, None) == 0.0)
    np.testing.assert_array_equal(gate.update(0.12, [0.2, 0.0, 0.0]), [0.2, 0.0, 0.0])
    assert describe(gate.faults) == "ok" and gate.reset_estop() == "no estop was latched"


@pytest.mark.parametrize("bad", [(0.1, 0.2), (0.1, 0.2, 0.3, 0.4), (), (0.1, float("nan"), 0.0),
                                 (float("inf"), 0.0, 0.0), (0.0, 0.0, -float("inf"))])
def test_invalid_command_is_neutral_until_a_valid_one(bad: tuple[float, ...]) -> None:
    gate = CommandGate(3, timeout=0.05)
    gate.update(0.0, [0.5, 0.5, 0.5])
    assert np.all(gate.update(0.001, bad) == 0.0)
    assert Fault.COMMAND_INVALID in gate.faults and gate.invalid == 1 and not gate.fresh
    assert np.all(gate.update(0.002, None) == 0.0), "latched: the older valid command does not come back"
    np.testing.assert_array_equal(gate.update(0.003, [0.1, 0.0, 0.0]), [0.1, 0.0, 0.0])


def test_watchdog_counts_each_trip_once_and_neutral_is_exact_zero() -> None:
    gate = CommandGate(2, timeout=0.05)
    gate.update(0.0, [1.0, -1.0])
    for k in range(1, 200):
        out = gate.update(k * 1e-3, None)
    assert gate.timeouts == 1 and out.tolist() == [0.0, 0.0]
    assert math.copysign(1.0, out[1]) == 1.0  # +0.0, not a sign left over from -1
    gate.update(0.3, [0.2, 0.2])
    gate.update(0.4, None)
    assert gate.timeouts == 2


def test_diagnostic_values_and_wording() -> None:
    gate = CommandGate(3, timeout=0.05)
    v = gate.diagnostic_values(1.0)
    assert v["command_age_s"] == -1.0 and v["commands"] == 0 and math.isnan(v["last_trip_after_command_ms"])
    gate.update(1.0, [0.0, 0.0, 0.0])
    gate.set_publisher_count(2)
    gate.estop()
    v = gate.diagnostic_values(1.25)
    assert v == {
        "estop": True, "valve_command_publishers": 2, "command_age_s": 0.25, "commands": 1,
        "command_timeouts": 0, "command_invalid": 0, "estops": 1, "last_trip_after_command_ms": v[
            "last_trip_after_command_ms"],
    }
    assert describe(gate.faults) == "multiple_publishers, estop"
    assert headline(gate.bits) == "ESTOP latched: valves neutral"
    assert headline(int(Fault.COMMAND_STALE)) == "valves neutral" and headline(0) == "running"
    assert severity(gate.bits) == ERROR
    assert severity(int(Fault.NO_COMMAND_YET)) == WARN and severity(0, warnings=1) == WARN and severity(0) == OK
    assert ERRORS == Fault(GATE_BITS) & ~Fault.NO_COMMAND_YET


def test_bad_construction() -> None:
    for n, timeout in ((0, 0.05), (3, 0.0), (3, float("nan")), (3, float("inf"))):
        with pytest.raises(ValueError):
            CommandGate(n, timeout)


# --- the rules as a property: the gate against a reference model --------------------------------
_valid = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3)
_invalid = st.one_of(
    st.lists(st.floats(-1.0, 1.0), min_size=0, max_size=5).filter(lambda u: len(u) != 3),
    st.tuples(st.sampled_from([float("nan"), float("inf"), -float("inf")]), st.integers(0, 2)).map(
        lambda p: [p[0] if i == p[1] else 0.1 for i in range(3)]
    ),
)
_op = st.one_of(
    st.tuples(st.just("cmd"), st.floats(0.0, 0.08), _valid),
    st.tuples(st.just("bad"), st.floats(0.0, 0.08), _invalid),
    st.tuples(st.just("tick"), st.floats(0.0, 0.08), st.none()),
    st.tuples(st.just("pubs"), st.just(0.0), st.integers(0, 3)),
    st.tuples(st.just("estop"), st.just(0.0), st.none()),
    st.tuples(st.just("reset"), st.just(0.0), st.none()),
)


@settings(max_examples=150, deadline=None)
@given(ops=st.lists(_op, max_size=60))
def test_gate_follows_the_reference_rules(ops: list) -> None:
    timeout = 0.05
    gate = CommandGate(3, timeout)
    t = 0.0
    last_t: float | None = None  # time of the last valid command since start / reset
    last_u = [0.0, 0.0, 0.0]
    invalid = estop = False
    pubs = 0
    trips = 0
    was_stale = False
    for kind, dt, arg in ops:
        t += dt
        if kind == "pubs":
            gate.set_publisher_count(arg)
            pubs = arg
            continue
        if kind == "estop":
            gate.estop()
            estop = True
            continue
        if kind == "reset":
            gate.reset_estop()
            if estop:
                last_t, last_u, estop = None, [0.0, 0.0, 0.0], False
            continue
        out = gate.update(t, arg)
        if kind == "cmd":
            last_t, last_u, invalid = t, list(arg), False
        elif kind == "bad":
            invalid = True
        stale = last_t is not None and t - last_t > timeout
        trips += stale and not was_stale
        was_stale = stale
        held = last_t is None or stale or invalid or pubs > 1 or estop
        want = Fault.NONE
        for cond, f in ((last_t is None, Fault.NO_COMMAND_YET), (stale, Fault.COMMAND_STALE),
                        (invalid, Fault.COMMAND_INVALID), (pubs > 1, Fault.MULTIPLE_PUBLISHERS),
                        (estop, Fault.ESTOP)):
            if cond:
                want |= f
        assert gate.faults == want
        if held:
            assert out.tolist() == [0.0, 0.0, 0.0]
        else:
            assert out.tolist() == last_u
        assert gate.fresh == (kind == "cmd")
        assert gate.timeouts == trips

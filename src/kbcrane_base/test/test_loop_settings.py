"""LoopSettings: one validation of the loop block for every node, errors that name the parameter."""

from __future__ import annotations

import pytest

from kbcrane_base.loop_settings import LoopSettings
from kbcrane_base.param_values import ConfigError
from kbcrane_base.slot import LatestSlot


def test_defaults_and_values() -> None:
    assert LoopSettings.from_params({}, "control_rate_hz", 1000.0) == LoopSettings(1000.0, 0, -1)
    s = LoopSettings.from_params({"loop_rate_hz": 250, "rt_priority": 40, "cpu_affinity": 1}, "loop_rate_hz", 1000.0)
    assert (s.rate_hz, s.rt_priority, s.cpu_affinity, s.period_s) == (250.0, 40, 1, 0.004)


@pytest.mark.parametrize(("params", "needle"), [
    ({"publish_rate_hz": 0.5}, "parameter 'publish_rate_hz' must be a number in [1, 10000]"),
    ({"publish_rate_hz": "fast"}, "parameter 'publish_rate_hz' must be a number"),
    ({"rt_priority": 100}, "parameter 'rt_priority' must be an integer in [0, 99]"),
    ({"rt_priority": 1.5}, "parameter 'rt_priority' must be an integer"),
    ({"cpu_affinity": -2}, "parameter 'cpu_affinity' must be an integer in [-1, 1023]"),
    ({"rt_priority": True}, "parameter 'rt_priority' must be an integer"),
])
def test_bad_values_name_the_parameter(params: dict, needle: str) -> None:
    with pytest.raises(ConfigError) as info:
        LoopSettings.from_params(params, "publish_rate_hz", 500.0)
    assert needle in str(info.value)


def test_latest_slot_put_if_empty_never_replaces() -> None:
    slot: LatestSlot[str] = LatestSlot()
    assert slot.put_if_empty("hold")
    assert not slot.put_if_empty("other") and slot.peek() == "hold"
    slot.put("start")  # put replaces whatever is there
    assert slot.take() == "start" and slot.take() is None

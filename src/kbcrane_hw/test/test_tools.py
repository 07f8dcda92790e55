"""Bring-up tools and bus-load arithmetic: the read-only probe, the one-axis jog's safety logic."""

from __future__ import annotations

import io
import threading
import time

import can
import pytest

from kbcrane_base.param_values import ConfigError
from kbcrane_hw import jog as jog_mod
from kbcrane_hw import probe as probe_mod
from kbcrane_hw.busload import bus_load, frame_bits
from kbcrane_hw.codec import Codec, CodecConfig
from kbcrane_hw.hw_core import ActuatorState
from kbcrane_hw.jog import SPEED_CAP, JogConfig, JogCore


def test_frame_bits() -> None:
    assert frame_bits(8, stuffing="none") == 111
    assert frame_bits(8) == 135  # 111 + floor((34 + 64 - 1) / 4) = 111 + 24
    assert frame_bits(0) == 47 + 8
    assert frame_bits(8, extended=True) == 131 + 29
    # This protocol at 1 kHz: one VALVE_CMD + one SENSOR_POS per ms, IO_STATUS at 10 Hz.
    assert bus_load([(8, 1000, False), (8, 1000, False), (8, 10, False)]) == pytest.approx(0.5427, abs=1e-4)
    with pytest.raises(ValueError):
        frame_bits(9)


def test_probe_decodes_counts_and_never_sends() -> None:
    codec = Codec(CodecConfig())
    out = io.StringIO()
    p = probe_mod.Probe(codec, 500_000, print_rate=1000, out=out)
    for k in range(10):
        p.feed(codec.encode_sensor((0.1, 1.5, 1.4), k), k * 0.001)
        p.feed(codec.encode_command((0.5, 0, 0), k), k * 0.001 + 0.0005)
    bad = codec.encode_sensor((0.1, 1.5, 1.4), 10)
    bad.data[0] ^= 1
    p.feed(bad, 0.011)
    p.feed(codec.encode_sensor((0.1, 1.5, 1.4), 10), 0.012)
    p.feed(codec.encode_sensor((0.1, 1.5, 1.4), 10), 0.013)  # repeated counter
    text = out.getvalue()
    assert "SENSOR_POS" in text and "slew=0.10000" in text and "mode=RUN" in text and "BAD_CHECKSUM" in text
    s = p.ids[0x180]
    assert s.count == 13 and s.bad_checksum == 1 and s.bad_counter == 1
    assert "SENSOR_POS" in p.table(time.monotonic())
    ro = probe_mod.ReadOnlyBus(can.Bus(interface="virtual", channel="probe_ro"))
    with pytest.raises(can.CanOperationError, match="read-only"):
        ro.send(codec.encode_command((0, 0, 0), 0))
    ro.shutdown()


def test_probe_cli_on_a_virtual_bus(capsys) -> None:
    codec = Codec(CodecConfig())
    tx = can.Bus(interface="virtual", channel="probe_cli")
    listener = can.Bus(interface="virtual", channel="probe_cli")  # sees what the probe would send
    stop = threading.Event()

    def feed() -> None:
        k = 0
        while not stop.is_set():
            tx.send(codec.encode_sensor((0.0, 1.5, 1.4), k))
            k += 1
            time.sleep(0.002)

    th = threading.Thread(target=feed)
    th.start()
    try:
        assert (
            probe_mod.main(
                ["--interface", "virtual", "--channel", "probe_cli", "--duration", "0.6", "--stats-period", "0.25"]
            )
            == 0
        )
    finally:
        stop.set()
        th.join()
    text = capsys.readouterr().out
    assert "SENSOR_POS" in text and "bus load" in text
    ids = set()
    while (m := listener.recv(0)) is not None:
        ids.add(m.arbitration_id)
    assert ids == {0x180}  # only the feeder's frames: the probe sent nothing
    tx.shutdown()
    listener.shutdown()


def _cfg(**kw) -> JogConfig:
    base = dict(
        axis=2,
        speed=0.05,
        v_max_out=0.036,
        v_max_in=0.047,
        deadband_out=0.21,
        deadband_in=-0.31,
        position_min=1.22,
        position_max=1.58,
        limit_margin=0.01,
        deadman=0.6,
        ramp_time=0.5,
    )
    base.update(kw)
    return JogConfig(**base)


def _state(x: float = 1.4, v: float = 0.0) -> ActuatorState:
    return ActuatorState(position=(0.0, 1.5, x), velocity=(0.0, 0.0, v), stamp=0.0, counter=0)


def test_jog_refuses_without_confirmation(capsys) -> None:
    assert jog_mod.main(["--axis", "main"]) == 2
    assert "--confirm-hardware-motion" in capsys.readouterr().err


def test_jog_speed_cap_and_eq34() -> None:
    with pytest.raises(ConfigError, match="--speed"):
        JogCore(_cfg(speed=SPEED_CAP + 0.01))
    c = _cfg()
    assert c.u_for(1) == pytest.approx(0.21 + 0.79 * 0.05)
    assert c.u_for(-1) == pytest.approx(-0.31 - 0.69 * 0.05)


def test_jog_deadman_ramp_limits_overspeed() -> None:
    j = JogCore(_cfg())
    assert j.update(0.0, _state(), True) == (0.0, "idle")
    j.key(1, 0.0)
    u, why = j.update(0.25, _state(), True)
    assert why == "moving" and u == pytest.approx(0.5 * j.cfg.u_for(1))  # half-way up the ramp
    j.key(1, 0.5)  # key auto-repeat
    assert j.update(1.0, _state(), True)[0] == pytest.approx(j.cfg.u_for(1))
    assert j.update(1.2, _state(), True) == (0.0, "deadman released")  # 0.7 s without a key
    j.key(1, 2.0)
    assert j.update(2.1, _state(), False) == (0.0, "hw fault")
    assert j.update(2.1, None, True) == (0.0, "no state")
    assert j.update(2.1, _state(x=1.575), True) == (0.0, "at upper limit")
    j.key(-1, 2.2)
    assert j.update(2.3, _state(x=1.575), True)[0] < 0  # away from the limit is fine
    u, why = j.update(2.4, _state(v=-0.02), True)  # 20 mm/s measured: far above 5 % of 47 mm/s
    assert u == 0.0 and "overspeed" in why
    assert j.update(2.5, _state(v=0.0), True)[0] == 0.0  # latched until the key is released
    j.key(0, 2.6)
    j.key(-1, 2.7)
    assert j.update(2.8, _state(), True)[0] < 0

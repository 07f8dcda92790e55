"""The CAN-side I/O emulator in-process on python-can ``virtual``: its own command watchdog, its
command checks, every fault it injects (by call and by EMU_FAULT frame) as the hw core sees it,
ending in neutral and recovering, and a closed loop hw core -> CAN -> emulator -> hw core."""

from __future__ import annotations

import itertools

import can
import numpy as np
import pytest

from kbcrane_base.limits import ActuatorLimits
from kbcrane_base.params_file import load_node_params
from kbcrane_hw.codec import (
    IO_FAULT_CMD_TIMEOUT,
    Codec,
    CodecConfig,
    FaultKind,
    IoState,
    IoStatusSample,
    SensorSample,
)
from kbcrane_hw.emulator import EmulatorConfig, IdealPlant, IoEmulator, parse_fault, split_ros_args
from kbcrane_hw.hw_core import CommandInput, Fault, HwConfig, HwCore

_ch = itertools.count()


class Clock:
    def __init__(self) -> None:
        self.t = 50.0

    def __call__(self) -> float:
        return self.t


class Loop:
    """hw core and emulator on one virtual channel, ticked together at 1 kHz by a fake clock."""

    def __init__(self) -> None:
        ch = f"emutest{next(_ch)}"
        params = load_node_params("kbcrane_hw_node")
        self.codec = Codec(CodecConfig.from_params(params))
        self.clock = Clock()
        self.core = HwCore(
            self.codec, HwConfig.from_params(params), lambda: can.Bus(interface="virtual", channel=ch), clock=self.clock
        )
        self.emu_bus = can.Bus(interface="virtual", channel=ch)
        self.plant = IdealPlant(ActuatorLimits.from_params(params))
        self.emu = IoEmulator(self.codec, EmulatorConfig(), self.emu_bus, self.plant)
        self.tool = can.Bus(interface="virtual", channel=ch)  # a third node: the test rig
        assert self.core.open()
        self.states = []

    def run(self, seconds: float, u: tuple[float, ...] | None = (0.0, 0.5, 0.0)):
        res = None
        for _ in range(int(round(seconds * 1000))):
            self.clock.t += 0.001
            self.emu.tick(self.clock.t)
            res = self.core.step(CommandInput(u) if u is not None else None, now=self.clock.t)
            if res.state is not None:
                self.states.append(res.state)
        return res

    def close(self) -> None:
        self.core.close()
        self.emu_bus.shutdown()
        self.tool.shutdown()


@pytest.fixture
def loop():
    lp = Loop()
    yield lp
    lp.close()


def test_closed_loop_moves_the_plant(loop) -> None:
    res = loop.run(1.0)
    assert res.faults & ~Fault.NO_COMMAND_YET == Fault.NONE or res.faults == Fault.NONE
    # eq 8: v = v_max_out * u = 0.032 * 0.5 m/s on the main cylinder, after the spool lag.
    assert loop.states[-1].position[1] - 1.5 == pytest.approx(0.016 * (1.0 - 0.02 - 0.02), abs=1.5e-3)
    assert loop.states[-1].velocity[1] == pytest.approx(0.016, rel=0.05)
    assert loop.emu.stats.cmd_rejected == 0 and loop.emu.outputs_neutral is False
    assert loop.core.refresh_snapshot().level == 0  # heartbeat present: all OK


def test_emulator_own_watchdog(loop) -> None:
    loop.run(0.3)
    loop.run(0.09, u=None)  # the hw node goes neutral at 50 ms: the module sees NEUTRAL frames
    assert loop.emu.outputs_neutral and np.all(loop.emu.u == 0)
    # Now silence the hw side entirely (as if its process died): the module's watchdog trips.
    loop.core.close()
    for _ in range(150):
        loop.clock.t += 0.001
        loop.emu.tick(loop.clock.t)
    assert loop.emu.watchdog_tripped and np.all(loop.emu.u == 0) and loop.emu.stats.watchdog_trips == 1
    frames = []
    while (m := loop.tool.recv(0)) is not None:
        frames.append(loop.codec.decode(m))
    status = [f for f in frames if isinstance(f, IoStatusSample)][-1]
    assert status.state == IoState.NEUTRAL and status.faults & IO_FAULT_CMD_TIMEOUT
    sensor = [f for f in frames if isinstance(f, SensorSample)][-1]
    assert sensor.outputs_neutral


def test_emulator_rejects_bad_command_frames(loop) -> None:
    loop.run(0.1)
    loop.emu.tick(loop.clock.t)  # take the core's last frame first
    applied = loop.emu.stats.cmd_applied
    bad = loop.codec.encode_command((1.0, 1.0, 1.0), 3)
    bad.data[7] ^= 1
    loop.tool.send(bad)
    loop.emu.tick(loop.clock.t)
    assert loop.emu.stats.cmd_rejected == 1 and loop.emu.stats.cmd_applied == applied
    assert loop.emu.u.tolist() == [0.0, 0.5, 0.0]  # the last good command still holds


@pytest.mark.parametrize(
    ("kind", "fault"),
    [
        (FaultKind.DROP_SENSOR, Fault.SENSOR_STALE),
        (FaultKind.SILENT, Fault.SENSOR_STALE),
        (FaultKind.BAD_COUNTER, Fault.SENSOR_CORRUPT),
        (FaultKind.BAD_CHECKSUM, Fault.SENSOR_CORRUPT),
        (FaultKind.SENSOR_INVALID, Fault.SENSOR_INVALID),
    ],
)
@pytest.mark.parametrize("by_frame", [False, True])
def test_injected_faults_end_in_neutral_and_recover(loop, kind, fault, by_frame) -> None:
    loop.run(0.3)
    if by_frame:
        loop.tool.send(loop.codec.encode_fault(kind, 0.2))
    else:
        loop.emu.inject(kind, 0.2, loop.clock.t)
    res = loop.run(0.1)
    assert fault in res.faults
    assert loop.emu.outputs_neutral and np.all(loop.emu.u == 0)  # the module got neutral frames
    snap = loop.core.refresh_snapshot()
    assert snap.level == 2 and fault.name.lower() in snap.message
    res = loop.run(0.2)  # the fault ends after 0.2 s, the core recovers after recover_frames
    assert res.faults == Fault.NONE and not loop.emu.outputs_neutral


def test_ignore_commands_fault(loop) -> None:
    loop.run(0.3)
    loop.emu.inject(FaultKind.IGNORE_COMMANDS, 0.5, loop.clock.t)
    loop.run(0.2)
    assert loop.emu.watchdog_tripped and np.all(loop.emu.u == 0)
    loop.run(0.2)
    assert loop.core.warnings  # the hw node notices the module holding its outputs neutral
    loop.emu.inject(FaultKind.NONE, 0.0, loop.clock.t)
    loop.run(0.1)
    assert not loop.emu.outputs_neutral


def test_emulator_stall_is_seen_as_lost_frames(loop) -> None:
    loop.run(0.2)
    loop.clock.t += 0.012  # the emulator misses 12 samples: the alive counter jumps
    res = loop.run(0.002)
    assert Fault.SENSOR_CORRUPT in res.faults
    assert loop.run(0.05).faults == Fault.NONE


def test_cli_parsing() -> None:
    assert parse_fault("drop_sensor:1.5:0.2") == (FaultKind.DROP_SENSOR, 1.5, 0.2)
    assert parse_fault("silent:0.3") == (FaultKind.SILENT, 0.0, 0.3)
    rest, pf, ov = split_ros_args(
        [
            "--plant",
            "ideal",
            "--ros-args",
            "-r",
            "__ns:=/x",
            "--params-file",
            "f.yaml",
            "-p",
            "interface:=virtual",
            "-p",
            "cmd_timeout:=0.2",
        ]
    )
    assert rest == ["--plant", "ideal"] and pf == "f.yaml" and ov == {"interface": "virtual", "cmd_timeout": 0.2}


def test_override_files_merge_over_the_sim_section(tmp_path) -> None:
    """--override FILE: each file's own kbcrane_sim_node section over the crane file's, in
    order; its /** section and other nodes' sections are not the plant's."""
    from kbcrane_hw.emulator import build_parser, sim_section

    base = load_node_params("kbcrane_sim_node")
    first = tmp_path / "first.yaml"
    first.write_text(
        "/**:\n  ros__parameters:\n    bulk_modulus: 1.0\n"
        "/**/kbcrane_sim_node:\n  ros__parameters:\n    payload_mass: 79.0\n    valve_deadband_out: [0.2, 0.2, 0.2]\n"
        "/**/kbcrane_hw_node:\n  ros__parameters:\n    payload_mass: 5.0\n"
    )
    second = tmp_path / "second.yaml"
    second.write_text("/**/kbcrane_sim_node:\n  ros__parameters:\n    payload_mass: 150.0\n")
    merged = sim_section(None, [str(first), str(second)])
    assert merged["payload_mass"] == 150.0  # the later file wins
    assert merged["valve_deadband_out"] == [0.2, 0.2, 0.2]
    assert merged["bulk_modulus"] == base["bulk_modulus"]  # an override's /** is not read
    assert {k: v for k, v in merged.items() if k not in ("payload_mass", "valve_deadband_out")} == {
        k: v for k, v in base.items() if k not in ("payload_mass", "valve_deadband_out")
    }
    assert sim_section(None) == base
    args = build_parser().parse_args(["--override", str(first), "--override", str(second)])
    assert args.override == [str(first), str(second)]

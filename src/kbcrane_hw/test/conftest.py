"""Fixtures of the kbcrane_hw tests: an HwCore on a python-can ``virtual`` bus (through a FaultyBus),
the I/O side as a second virtual bus in the same process, and a hand-driven clock."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import can
import pytest

from kbcrane_base.params_file import load_node_params
from kbcrane_base.testing.fixtures import frozen_heap, launch, ros_isolated, test_node  # noqa: F401 (fixtures)
from kbcrane_hw.bus import FaultControl
from kbcrane_hw.codec import CmdMode, Codec, CodecConfig, CommandSample
from kbcrane_hw.hw_core import CommandInput, HwConfig, HwCore, StepResult

_channels = itertools.count()


class FakeClock:
    """Monotonic time the test advances by hand."""

    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


@dataclass
class Rig:
    codec: Codec
    core: HwCore
    io: can.BusABC
    control: FaultControl
    clock: FakeClock
    sensor_counter: int = 0
    x: list[float] = field(default_factory=lambda: [0.0, 1.5, 1.4])

    def sensor(self, valid: tuple[bool, ...] | None = None, counter: int | None = None, corrupt: bool = False) -> None:
        """Send one SENSOR_POS from the I/O side (counter advancing by itself)."""
        c = self.sensor_counter if counter is None else counter
        msg = self.codec.encode_sensor(self.x, c, valid=valid)
        if corrupt:
            msg.data[7] ^= 0xFF
        self.io.send(msg)
        if counter is None:
            self.sensor_counter += 1

    def tick(self, u: tuple[float, ...] | None = None, dt: float = 0.001, sensor: bool = True) -> StepResult:
        """Advance the clock, send a sensor frame (optional), run one core step."""
        self.clock.t += dt
        if sensor:
            self.sensor()
        return self.core.step(CommandInput(u) if u is not None else None, now=self.clock.t)

    def frames(self) -> list[CommandSample]:
        """VALVE_CMD frames the I/O side received since the last call, decoded."""
        out = []
        while (m := self.io.recv(0)) is not None:
            d = self.codec.decode_command(m)
            assert isinstance(d, CommandSample), d
            out.append(d)
        return out

    def run(self, n: int, u: tuple[float, ...] | None = (0.1, -0.2, 0.3), sensor: bool = True) -> list[StepResult]:
        return [self.tick(u, sensor=sensor) for _ in range(n)]

    def healthy(self) -> None:
        """Bring the rig to RUN: good sensor frames and fresh commands."""
        self.run(30)
        self.frames()
        assert self.tick((0.1, -0.2, 0.3)).sent is CmdMode.RUN, self.core.snapshot

    def close(self) -> None:
        self.core.close()
        self.io.shutdown()


def make_rig(**hw: float) -> Rig:
    channel = f"hwtest{next(_channels)}"
    codec = Codec(CodecConfig.from_params(load_node_params("kbcrane_hw_node")))
    clock = FakeClock()
    control = FaultControl(lambda: can.Bus(interface="virtual", channel=channel))
    core = HwCore(codec, HwConfig(**hw), control.factory, clock=clock)
    io = can.Bus(interface="virtual", channel=channel)
    assert core.open()
    return Rig(codec, core, io, control, clock)


@pytest.fixture
def rig() -> Iterator[Rig]:
    """An HwCore in RUN-ready state on a fresh virtual channel."""
    r = make_rig()
    yield r
    r.close()


@pytest.fixture
def rig_factory() -> Iterator[Callable[..., Rig]]:
    """Make rigs with HwConfig overrides; all are closed at teardown."""
    made: list[Rig] = []

    def _make(**hw: float) -> Rig:
        r = make_rig(**hw)
        made.append(r)
        return r

    yield _make
    for r in made:
        r.close()

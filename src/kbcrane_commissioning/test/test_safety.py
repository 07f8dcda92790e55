"""Safety of the experiment runner: guard, overspeed, stale state, interrupt, neutral at the end."""

from __future__ import annotations

import threading
from collections.abc import Sequence

import numpy as np
import pytest

from kbcrane_base.params_file import load_node_params
from kbcrane_commissioning.experiment import Identifier, IdentifyAborted, IdentifyConfig, Interrupted, plan_motions
from kbcrane_commissioning.plant_io import Sample, SimPlantIO, StaleState
from kbcrane_sim.sim_params import SimParams


def _config(**kw: object) -> IdentifyConfig:
    return IdentifyConfig.from_file(**kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def sim_params() -> SimParams:
    return SimParams.from_params(load_node_params("kbcrane_sim_node"))


class Recording:
    """Wraps a PlantIO and keeps every command and position."""

    def __init__(self, io: SimPlantIO) -> None:
        self.io = io
        self.u: list[np.ndarray] = []
        self.x: list[np.ndarray] = []

    def command(self, u: Sequence[float]) -> None:
        self.u.append(np.asarray(u, dtype=float))
        self.io.command(u)

    def read(self) -> Sample:
        s = self.io.read()
        self.x.append(s.position)
        return s


def test_full_speed_towards_a_limit_stops_inside_the_margin(sim_params: SimParams) -> None:
    cfg = _config(axes=["main"])
    rec = Recording(SimPlantIO(sim_params))
    ident = Identifier(rec, cfg)
    ident.rest(0.1)
    _, _, why = ident.hold(1, 1.0, 60.0)
    ident.rest(1.0)
    assert why == "guard"
    x = np.array(rec.x)[:, 1]
    assert x.max() <= cfg.position_max[1]  # never past the limit, the margin absorbs the stop
    assert np.all(rec.u[-1] == 0)


@pytest.mark.slow  # a whole three-axis identification on the core: about 14 s
def test_whole_run_stays_inside_the_limits_and_ends_neutral(sim_params: SimParams) -> None:
    cfg = _config(axes=["slew"])
    rec = Recording(SimPlantIO(sim_params))
    Identifier(rec, cfg).run()
    x = np.array(rec.x)
    assert np.all(x >= np.asarray(cfg.position_min)) and np.all(x <= np.asarray(cfg.position_max))
    assert np.all(rec.u[-1] == 0)
    assert max(abs(u[0]) for u in rec.u) <= cfg.speed_cap


def test_a_reversed_valve_aborts_before_the_limit(sim_params: SimParams) -> None:
    class Reversed(SimPlantIO):
        def command(self, u: Sequence[float]) -> None:
            super().command([-v for v in u])

    # A valve wired the other way round: the actuator runs against the command.
    cfg = _config(axes=["knuckle"])
    io = Reversed(sim_params)
    ident = Identifier(io, cfg)
    ident.rest(0.1)
    x0 = ident.x[2]
    with pytest.raises(IdentifyAborted, match="against"):
        ident.move_to(2, cfg.guard(2)[1])
    assert np.all(io.last_command == 0)
    assert x0 - ident.x[2] < 0.02  # stopped within half a second of motion, far inside the margin


def test_stale_state_stops_with_the_valves_neutral(sim_params: SimParams) -> None:
    class Dies(SimPlantIO):
        reads = 0

        def read(self) -> Sample:
            self.reads += 1
            if self.reads > 1500:
                raise StaleState("no actuator_state for 50 ms")
            return super().read()

    io = Dies(sim_params)
    with pytest.raises(StaleState):
        Identifier(io, _config(axes=["main"])).run()
    assert np.all(io.last_command == 0)


def test_interrupt_stops_with_the_valves_neutral(sim_params: SimParams) -> None:
    stop = threading.Event()
    io = SimPlantIO(sim_params)
    ident = Identifier(io, _config(axes=["main"]), progress=lambda s: stop.set() if "u = " in s else None,
                       interrupt=stop)
    with pytest.raises(Interrupted):
        ident.run()
    assert np.all(io.last_command == 0)


def test_dry_run_plan_names_every_experiment() -> None:
    cfg = _config()
    motions = plan_motions(cfg)
    kinds = {(m.axis, m.kind) for m in motions}
    assert kinds == {(a, k) for a in ("slew", "main", "knuckle") for k in ("noise", "velocity", "spring-back", "ring")} | {
        ("main", "position")}  # held retracted for the knuckle's ring-downs
    assert all(abs(m.u) <= 1 for m in motions)


@pytest.mark.parametrize(("publishers", "hardware"), [
    (("kbcrane_sim_node",), False),
    (("kbcrane_hw_node",), True),
    (("_NODE_NAME_UNKNOWN_",), True),  # discovery has the endpoint, not yet its node's name
    (("my_renamed_sim",), True),
    (("kbcrane_sim_node", "kbcrane_hw_node"), True),
])
def test_only_a_known_sim_runs_without_the_hardware_confirmation(publishers, hardware) -> None:
    """Fail-safe: identify moves whatever publishes actuator_state, so anything not known to be
    the sim needs --confirm-hardware-motion (a fresh-clone run once saw the hw node's name still
    unknown and went ahead)."""
    from kbcrane_commissioning.ros_io import GraphFacts

    assert GraphFacts(publishers, (), True).hardware is hardware

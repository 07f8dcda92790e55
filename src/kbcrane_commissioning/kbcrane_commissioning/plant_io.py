"""The plant the identification drives: valve inputs in, sampled positions out.

:class:`PlantIO` is all the experiments need (``command(u)``, ``read() -> Sample``). Two
implementations: :class:`SimPlantIO` here (the kbcrane_sim core stepped with held inputs, far
faster than real time: the seeded-draw tests and the benchmark's reference) and
:class:`kbcrane_commissioning.ros_io.RosPlantIO` (``valve_command`` / ``actuator_state`` of a
running sim or hw node). Imports neither rclpy nor messages.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray


class Sample(NamedTuple):
    """One measurement: time [s] (any origin, monotonic) and positions [rad, m, m]."""

    t: float
    position: NDArray[np.float64]


class PlantFault(RuntimeError):
    """The plant cannot be driven safely any more (the message says why): valves neutral, stop."""


class StaleState(PlantFault):
    """No fresh measurement within the stale timeout: the experiment stops (valves neutral)."""


class PlantIO(Protocol):
    """Valve inputs in, measurements out.

    ``command`` sets the inputs held from now on (-1..1 per actuator; 0 = neutral); ``read``
    returns the next measurement after the previous one (blocking on a real plant) and raises
    :class:`StaleState` when none comes in time.
    """

    def command(self, u: Sequence[float]) -> None: ...

    def read(self) -> Sample: ...


class SimPlantIO:
    """The kbcrane_sim core (one crane) as a :class:`PlantIO`: each ``read`` advances one step
    of ``params.dt`` with the commanded inputs held (as the sim node does per tick) and returns
    what its sensors report (quantized, noisy, delayed).

    :param params: the simulated crane (``kbcrane_sim.sim_params.SimParams``).
    :param seed: sensor-noise seed.
    :param x0: start position (default the configured initial position).
    """

    def __init__(self, params: object, seed: int = 0, x0: ArrayLike | None = None) -> None:
        from kbcrane_sim.plant import CraneSim

        self.sim = CraneSim(params, k=1, seed=seed)  # type: ignore[arg-type]
        self.sim.reset(x0)
        self._u = np.zeros(self.sim.n)
        self.commands = 0  #: command() calls (tests: neutral on exit)

    def command(self, u: Sequence[float]) -> None:
        self._u[:] = np.clip(np.asarray(u, dtype=float), -1.0, 1.0)
        self.commands += 1

    @property
    def last_command(self) -> NDArray[np.float64]:
        return self._u.copy()

    def read(self) -> Sample:
        self.sim.step(self._u)
        return Sample(self.sim.time, self.sim.measure().position[0].copy())

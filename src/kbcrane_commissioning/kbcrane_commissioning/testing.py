"""Hidden-parameter cranes for the tests and the benchmark: the sim plays a crane that differs
from the crane file the identification reads (tests only; not used by ``kbcrane identify``).

A draw changes, in the sim node's own section only (so path, control and the tool still read
Table 2 and Table 5 from ``/**`` and the control section): the valve deadbands (by 0.015-0.035
either way, the issue's 0.02-0.03), the top speeds the sim derives its flows from (v_max_out /
v_max_in, +-12 %), the oil's bulk modulus (x 0.6-1.4: the natural frequencies), the payload
(0-300 kg) and the friction (x 1-1.5).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from kbcrane_base.params_file import load_node_params


def hidden_crane(seed: int, path: str | Path | None = None) -> dict[str, Any]:
    """Overrides of the ``/**/kbcrane_sim_node`` section for draw ``seed`` (plain YAML values)."""
    base = load_node_params("kbcrane_sim_node", path)
    rng = np.random.default_rng(seed)

    def shift(n: int) -> np.ndarray:
        return rng.choice([-1.0, 1.0], n) * rng.uniform(0.015, 0.035, n)

    db_out = np.clip(np.asarray(base["valve_deadband_out"]) + shift(3), 0.05, 0.6)
    db_in = np.clip(np.asarray(base["valve_deadband_in"]) + shift(3), -0.6, -0.05)
    fric = rng.uniform(1.0, 1.5, 3)
    out = {
        "valve_deadband_out": db_out,
        "valve_deadband_in": db_in,
        "v_max_out": np.asarray(base["v_max_out"]) * rng.uniform(0.88, 1.12, 3),
        "v_max_in": np.asarray(base["v_max_in"]) * rng.uniform(0.88, 1.12, 3),
        "bulk_modulus": float(base["bulk_modulus"]) * rng.uniform(0.6, 1.4),
        "payload_mass": float(rng.uniform(0.0, 300.0)),
        "friction_static": np.asarray(base["friction_static"]) * fric,
        "friction_coulomb": np.asarray(base["friction_coulomb"]) * fric,
    }
    return {k: ([round(float(x), 6) for x in v] if isinstance(v, np.ndarray) else round(v, 6)) for k, v in out.items()}


def hidden_sim_params(seed: int, path: str | Path | None = None) -> Any:
    """The hidden crane of draw ``seed`` as ``kbcrane_sim.sim_params.SimParams``."""
    from kbcrane_sim.sim_params import SimParams

    return SimParams.from_params({**load_node_params("kbcrane_sim_node", path), **hidden_crane(seed, path)})


def write_hidden_file(seed: int, path: str | Path) -> Path:
    """Write draw ``seed`` as a parameters override file (``--override`` / a second
    ``--params-file``; the emulator's ``--override``)."""
    p = Path(path)
    doc = {"/**/kbcrane_sim_node": {"ros__parameters": hidden_crane(seed)}}
    p.write_text("# hidden-parameter crane, draw %d (kbcrane_commissioning.testing)\n" % seed
                 + yaml.safe_dump(doc, sort_keys=False))
    return p

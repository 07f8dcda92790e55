"""Parameters of the crane simulation: a frozen dataclass read from the parameters file.

Sources (one source of truth per number):

- Table 2 top speeds, Table 1 natural frequencies and the position limits come from the
  shared ``/**`` section through :class:`kbcrane_base.limits.ActuatorLimits`.
- Valve flows are *derived*, never configured: ``Q_max_out = v_max_out * area_out[A_a]`` and
  ``Q_max_in = v_max_in * area_in[A_b]`` (paper eq 8 with Table 2), so the simulated top speed
  is Table 2 by construction.
- Everything else is in the ``kbcrane_sim_node`` section of ``config/hmf2020k4.yaml``; the
  values the paper does not give are marked ASSUMPTION there.

Actuator order and roles are fixed by the model (paper eq 14): index 0 slew [rad], 1 main
cylinder [m], 2 knuckle cylinder [m]. Forces are [N] for cylinders and [N m] for the slew;
the slew "area" is the displacement per radian [m^3/rad].

Imports neither rclpy nor messages.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Mapping, Sequence

from kbcrane_base.limits import ActuatorLimits
from kbcrane_base.param_values import ConfigError, booleans, integer, number, numbers

#: Number of actuators the model has (slew, main, knuckle).
N_ACTUATORS = 3


def _vec(params: Mapping[str, Any], key: str, default: Sequence[float] | None = None) -> tuple[float, ...]:
    return numbers(params, key, N_ACTUATORS, default)


def _bools(params: Mapping[str, Any], key: str, default: Sequence[bool]) -> tuple[bool, ...]:
    return booleans(params, key, N_ACTUATORS, default)


_num = number
_int = integer


@dataclass(frozen=True)
class SimParams:
    """Every number the simulation uses. Per-actuator values are 3-tuples (slew, main, knuckle).

    Units: SI throughout (m, rad, s, kg, N, Pa, m^3); pressures are gauge (tank = 0 Pa).
    """

    limits: ActuatorLimits  #: shared /** limits: Table 2 speeds, Table 1 omega_n, position range
    # --- integration and node timing
    dt: float  #: fixed step [s] (1 ms: the node advances one step per tick)
    substeps: int  #: integrator substeps per step (1 is stable by measurement; see bench)
    publish_rate_hz: float  #: node loop rate [Hz]; real time means 1 / dt
    command_timeout: float  #: valve-command watchdog [s]
    seed: int  #: sensor-noise seed of the node
    initial_position: tuple[float, ...]  #: [rad, m, m]; default the middle of each position range
    # --- valves (eqs 7, 8; Table 5 as the valve's own deadband)
    area_out: tuple[float, ...]  #: A_a: flow per extending velocity [m^2; slew m^3/rad]
    area_in: tuple[float, ...]  #: A_b: flow per retracting velocity [m^2; slew m^3/rad]
    valve_deadband_out: tuple[float, ...]  #: u+ in (0, 1): spool overlap, extending side
    valve_deadband_in: tuple[float, ...]  #: u- in (-1, 0): spool overlap, retracting side
    spool_time_constant: tuple[float, ...]  #: first-order spool lag [s]
    compensator_pressure: float  #: p_set of eq 7 [Pa] (10 bar)
    supply_pressure: float  #: load-sensing pump's top pressure [Pa]
    meter_out_pressure_drop: float  #: drop over the return edge at full flow [Pa]
    neutral_vent_ratio: float  #: neutral A/B->T vent conductance / full return-edge conductance
    orifice_transition_pressure: float  #: laminar-turbulent blend pressure of the orifices [Pa]
    # --- cylinders (eqs 3-6)
    bulk_modulus: float  #: effective bulk modulus of oil, hoses and cylinder [Pa]
    dead_volume_a: tuple[float, ...]  #: chamber-a volume at the lower stop, hoses included [m^3]
    dead_volume_b: tuple[float, ...]  #: chamber-b volume at the upper stop, hoses included [m^3]
    stop_min: tuple[float, ...]  #: end stops [rad, m, m]
    stop_max: tuple[float, ...]
    internal_leakage: tuple[float, ...]  #: piston-seal leakage a -> b [m^3/(s Pa)]
    rest_pressure: float  #: trapped pressure of the lighter chamber at reset [Pa]
    # --- counterbalance valves (eqs 10-13)
    cb_side_a: tuple[bool, ...]  #: a counterbalance valve on chamber a
    cb_side_b: tuple[bool, ...]  #: a counterbalance valve on chamber b
    cb_crack_pressure_a: tuple[float, ...]  #: p_crack,a [Pa]
    cb_crack_pressure_b: tuple[float, ...]  #: p_crack,b [Pa]
    cb_pilot_ratio: tuple[float, ...]  #: rho of eqs 10, 12 [-]
    cb_delta_p: float  #: Delta p of eqs 10, 12: closed to fully open [Pa] (10 bar)
    cb_time_constant: float  #: first-order lag of the counterbalance poppet [s]
    cb_open_pressure_drop: float  #: drop over a fully open CB valve at full return flow [Pa]
    # --- friction (per actuator, in actuator space)
    friction_static: tuple[float, ...]  #: stiction [N m, N, N]
    friction_coulomb: tuple[float, ...]  #: Coulomb [N m, N, N]
    friction_viscous: tuple[float, ...]  #: viscous [N m s/rad, N s/m, N s/m]
    # --- mechanics
    gravity: float  #: [m/s^2]
    column_inertia: float  #: slew column about the slew axis [kg m^2]
    main_hinge_offset: float  #: main hinge distance from the slew axis [m]
    main_hinge_height: float  #: main hinge height above the base frame [m]
    main_boom_mass: float  #: 700 kg (paper Section 3)
    main_boom_length: float  #: hinge to knuckle hinge, 2.4 m (paper)
    main_boom_cog: float  #: hinge to centre of gravity [m]
    main_boom_inertia: float  #: about the main hinge, 1350 kg m^2 (paper)
    knuckle_boom_mass: float
    knuckle_boom_length: float  #: knuckle hinge to tool point [m]
    knuckle_boom_cog: float
    knuckle_boom_inertia: float  #: about the knuckle hinge [kg m^2]
    main_linkage: tuple[float, ...]  #: (a, b, phi0): pin distances [m] and angle offset [rad]
    knuckle_linkage: tuple[float, ...]
    payload_mass: float  #: the payload [kg]: a point mass at the tool point, or on the rope
    # --- sensors
    position_resolution: tuple[float, ...]  #: quantization step [rad, m, m]
    position_noise: tuple[float, ...]  #: white noise std [rad, m, m]
    pressure_resolution: float  #: pressure-transducer quantization [Pa]
    pressure_noise: float  #: pressure-transducer noise std [Pa]
    sample_delay: float  #: delay of every measurement [s] (rounded to whole steps)
    velocity_filter_hz: float  #: cut-off of the filtered position difference [Hz]
    # --- hanging payload (beyond the paper: its future work)
    #: rope from the tool point to the payload [m] (shared ``/**``: the path generator's sway
    #: suppression plans for it); 0 = the payload rigid at the tool point (the paper)
    rope_length: float = 0.0
    #: damping ratio of the rope pendulum's light damping [-] (ASSUMPTION in the crane file)
    rope_damping: float = 0.0

    @property
    def n(self) -> int:
        """Number of actuators (3)."""
        return N_ACTUATORS

    @property
    def names(self) -> tuple[str, ...]:
        return self.limits.names

    @property
    def q_max_out(self) -> tuple[float, ...]:
        """Full-opening flow P->A [m^3/s], eq 8: v_max_out (Table 2) * A_a."""
        return tuple(v * a for v, a in zip(self.limits.v_max_out, self.area_out))

    @property
    def q_max_in(self) -> tuple[float, ...]:
        """Full-opening flow P->B [m^3/s], eq 8: v_max_in (Table 2) * A_b."""
        return tuple(v * a for v, a in zip(self.limits.v_max_in, self.area_in))

    def replace(self, **changes: Any) -> "SimParams":
        """A copy with some fields changed (validated)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        unknown = set(changes) - set(values)
        if unknown:
            raise ConfigError(f"unknown simulation parameter(s): {sorted(unknown)}")
        values.update(changes)
        out = SimParams(**values)
        reason = out.validate()
        if reason is not None:
            raise ConfigError(reason)
        return out

    def validate(self) -> str | None:
        """Return why these parameters are unusable, or None when they are fine."""
        reason = self.limits.validate()
        if reason is not None:
            return reason
        if self.limits.n != N_ACTUATORS:
            return f"actuator_names must name {N_ACTUATORS} actuators (slew, main, knuckle), got {list(self.limits.names)}"
        if not 0 < self.dt <= 0.01:
            return f"dt must be in (0, 0.01] s, got {self.dt}"
        if not 1 <= self.substeps <= 100:
            return f"substeps must be in 1..100, got {self.substeps}"
        if not self.publish_rate_hz > 0:
            return f"publish_rate_hz must be > 0, got {self.publish_rate_hz}"
        if not self.command_timeout > 0:
            return f"command_timeout must be > 0, got {self.command_timeout}"
        positive_vectors = (
            "area_out", "area_in", "spool_time_constant", "dead_volume_a", "dead_volume_b",
            "cb_pilot_ratio", "position_resolution",
        )
        for key in positive_vectors:
            for name, v in zip(self.names, getattr(self, key)):
                if not v > 0:
                    return f"{key} of '{name}' must be > 0, got {v}"
        non_negative_vectors = (
            "internal_leakage", "friction_static", "friction_coulomb", "friction_viscous",
            "position_noise", "cb_crack_pressure_a", "cb_crack_pressure_b",
        )
        for key in non_negative_vectors:
            for name, v in zip(self.names, getattr(self, key)):
                if v < 0:
                    return f"{key} of '{name}' must be >= 0, got {v}"
        for name, up, un in zip(self.names, self.valve_deadband_out, self.valve_deadband_in):
            if not 0 <= up < 1:
                return f"valve_deadband_out of '{name}' must be in [0, 1), got {up}"
            if not -1 < un <= 0:
                return f"valve_deadband_in of '{name}' must be in (-1, 0], got {un}"
        for name, fs, fc in zip(self.names, self.friction_static, self.friction_coulomb):
            if fs < fc:
                return f"friction_static of '{name}' ({fs}) must be >= friction_coulomb ({fc})"
        positive_scalars = (
            "compensator_pressure", "supply_pressure", "meter_out_pressure_drop", "neutral_vent_ratio",
            "orifice_transition_pressure", "bulk_modulus", "cb_delta_p", "cb_time_constant",
            "cb_open_pressure_drop", "gravity", "column_inertia", "main_boom_mass", "main_boom_length",
            "main_boom_cog", "main_boom_inertia", "knuckle_boom_mass", "knuckle_boom_length",
            "knuckle_boom_cog", "knuckle_boom_inertia", "velocity_filter_hz", "pressure_resolution",
        )
        for key in positive_scalars:
            if not getattr(self, key) > 0:
                return f"{key} must be > 0, got {getattr(self, key)}"
        for key in ("payload_mass", "pressure_noise", "sample_delay", "rest_pressure", "main_hinge_offset",
                    "rope_length", "rope_damping"):
            if getattr(self, key) < 0:
                return f"{key} must be >= 0, got {getattr(self, key)}"
        if not (self.rope_length == 0.0 or 0.05 <= self.rope_length <= 50.0):
            # Below 5 cm the pendulum's period (0.45 s) nears the booms' modes and the 1 ms
            # step resolves it poorly; 0 is the rigid payload.
            return f"rope_length must be 0 (payload at the tool point) or in [0.05, 50] m, got {self.rope_length}"
        if self.rope_damping >= 1.0:
            return f"rope_damping (a damping ratio) must be in [0, 1), got {self.rope_damping}"
        if self.supply_pressure <= self.compensator_pressure:
            return f"supply_pressure ({self.supply_pressure}) must exceed compensator_pressure ({self.compensator_pressure})"
        if self.main_boom_inertia < self.main_boom_mass * self.main_boom_cog**2:
            return "main_boom_inertia is below main_boom_mass * main_boom_cog^2 (inertia about the hinge includes it)"
        if self.knuckle_boom_inertia < self.knuckle_boom_mass * self.knuckle_boom_cog**2:
            return "knuckle_boom_inertia is below knuckle_boom_mass * knuckle_boom_cog^2"
        lim = self.limits
        for i, name in enumerate(self.names):
            if not self.stop_min[i] < lim.position_min[i] < lim.position_max[i] < self.stop_max[i]:
                return (
                    f"end stops of '{name}' must lie outside the position limits: stop_min {self.stop_min[i]} < "
                    f"position_min {lim.position_min[i]} < position_max {lim.position_max[i]} < stop_max {self.stop_max[i]}"
                )
            if not self.stop_min[i] <= self.initial_position[i] <= self.stop_max[i]:
                return f"initial_position of '{name}' ({self.initial_position[i]}) is outside the end stops"
        for key, idx in (("main_linkage", 1), ("knuckle_linkage", 2)):
            link = getattr(self, key)
            if len(link) != 3:
                return f"{key} must be [a, b, phi0], got {list(link)}"
            a, b, _ = link
            if not (a > 0 and b > 0):
                return f"{key}: pin distances a, b must be > 0, got {a}, {b}"
            if not (abs(a - b) < self.stop_min[idx] and self.stop_max[idx] < a + b):
                return (
                    f"{key}: a triangle with sides {a}, {b} cannot reach cylinder lengths "
                    f"{self.stop_min[idx]}..{self.stop_max[idx]} m (need |a-b| < length < a+b)"
                )
        for name, side_a, side_b in zip(self.names, self.cb_side_a, self.cb_side_b):
            if not (side_a or side_b):
                # Without any counterbalance valve the vented neutral would let the load fall.
                return f"actuator '{name}' needs a counterbalance valve on at least one side"
        return None

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "SimParams":
        """Build from a parameters mapping: ``load_node_params("kbcrane_sim_node")`` or a node's.

        :raises ConfigError: naming the bad key.
        """
        limits = ActuatorLimits.from_params(params)
        if limits.n != N_ACTUATORS:
            raise ConfigError(f"actuator_names must name {N_ACTUATORS} actuators (slew, main, knuckle), got {list(limits.names)}")
        mid = tuple(0.5 * (lo + hi) for lo, hi in zip(limits.position_min, limits.position_max))
        initial = params.get("initial_position")
        if initial is None or (isinstance(initial, Sequence) and not isinstance(initial, str) and len(initial) == 0):
            initial_position = mid
        else:
            initial_position = _vec(params, "initial_position")
        link_keys = ("main_linkage", "knuckle_linkage")
        links = {}
        for key in link_keys:
            links[key] = _vec(params, key)  # three numbers: a, b, phi0
        out = cls(
            limits=limits,
            dt=_num(params, "dt", 0.001),
            substeps=_int(params, "substeps", 1),
            publish_rate_hz=_num(params, "publish_rate_hz", 1000.0),
            command_timeout=_num(params, "command_timeout", 0.05),
            seed=_int(params, "seed", 0),
            initial_position=initial_position,
            area_out=_vec(params, "area_out"),
            area_in=_vec(params, "area_in"),
            valve_deadband_out=_vec(params, "valve_deadband_out"),
            valve_deadband_in=_vec(params, "valve_deadband_in"),
            spool_time_constant=_vec(params, "spool_time_constant"),
            compensator_pressure=_num(params, "compensator_pressure", 10.0e5),
            supply_pressure=_num(params, "supply_pressure"),
            meter_out_pressure_drop=_num(params, "meter_out_pressure_drop"),
            neutral_vent_ratio=_num(params, "neutral_vent_ratio"),
            orifice_transition_pressure=_num(params, "orifice_transition_pressure", 0.5e5),
            bulk_modulus=_num(params, "bulk_modulus"),
            dead_volume_a=_vec(params, "dead_volume_a"),
            dead_volume_b=_vec(params, "dead_volume_b"),
            stop_min=_vec(params, "stop_min"),
            stop_max=_vec(params, "stop_max"),
            internal_leakage=_vec(params, "internal_leakage"),
            rest_pressure=_num(params, "rest_pressure"),
            cb_side_a=_bools(params, "cb_side_a", (True, True, True)),
            cb_side_b=_bools(params, "cb_side_b", (True, False, True)),
            cb_crack_pressure_a=_vec(params, "cb_crack_pressure_a"),
            cb_crack_pressure_b=_vec(params, "cb_crack_pressure_b"),
            cb_pilot_ratio=_vec(params, "cb_pilot_ratio"),
            cb_delta_p=_num(params, "cb_delta_p", 10.0e5),
            cb_time_constant=_num(params, "cb_time_constant"),
            cb_open_pressure_drop=_num(params, "cb_open_pressure_drop"),
            friction_static=_vec(params, "friction_static"),
            friction_coulomb=_vec(params, "friction_coulomb"),
            friction_viscous=_vec(params, "friction_viscous"),
            gravity=_num(params, "gravity", 9.81),
            column_inertia=_num(params, "column_inertia"),
            main_hinge_offset=_num(params, "main_hinge_offset"),
            main_hinge_height=_num(params, "main_hinge_height"),
            main_boom_mass=_num(params, "main_boom_mass"),
            main_boom_length=_num(params, "main_boom_length"),
            main_boom_cog=_num(params, "main_boom_cog"),
            main_boom_inertia=_num(params, "main_boom_inertia"),
            knuckle_boom_mass=_num(params, "knuckle_boom_mass"),
            knuckle_boom_length=_num(params, "knuckle_boom_length"),
            knuckle_boom_cog=_num(params, "knuckle_boom_cog"),
            knuckle_boom_inertia=_num(params, "knuckle_boom_inertia"),
            main_linkage=links["main_linkage"],
            knuckle_linkage=links["knuckle_linkage"],
            payload_mass=_num(params, "payload_mass", 0.0),
            rope_length=_num(params, "rope_length", 0.0),
            rope_damping=_num(params, "rope_damping", 0.0),
            position_resolution=_vec(params, "position_resolution"),
            position_noise=_vec(params, "position_noise"),
            pressure_resolution=_num(params, "pressure_resolution"),
            pressure_noise=_num(params, "pressure_noise"),
            sample_delay=_num(params, "sample_delay"),
            velocity_filter_hz=_num(params, "velocity_filter_hz"),
        )
        reason = out.validate()
        if reason is not None:
            raise ConfigError(reason)
        return out

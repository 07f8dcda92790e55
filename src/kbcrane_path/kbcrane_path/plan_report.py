"""What a plan will do, for a person: the report behind ``kbcrane plan`` (no rclpy).

A crane engineer checks a waypoint list before the crane moves: how long each segment takes,
which actuator sets that time (eq 24: T~ = max_i T^_i, the slowest actuator; the others are
slowed to finish with it, eq 25), how fast each actuator goes (eq 25, 27), and the pump flow
it asks for. The path node plans the same way from the same parameters file, so its
``move_waypoints`` answer gives the same duration from the same start point.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from kbcrane_path.planner import Plan

#: 1 m^3/s in L/min, the unit a hydraulics engineer reads pump flow in.
L_PER_MIN = 60_000.0


def plan_report(
    plan: Plan, names: Sequence[str], units: Sequence[str], pump_flow_max: float | None = None
) -> dict[str, Any]:
    """A path plan as plain data (JSON-ready).

    :param plan: from :func:`kbcrane_path.planner.plan_waypoints`.
    :param names: actuator names, configured order; ``units`` their position units.
    :param pump_flow_max: the budget [m^3/s] when it is on, else None.
    :returns: ``duration`` [s], ``speed_scale``, ``start``, ``peak_flow`` [m^3/s] (None
        without areas), ``pump_flow_max``, and ``segments``: per segment ``to`` (the
        waypoint), ``time`` [s], ``limited_by`` (an actuator name, or ``"pump budget"``),
        ``peak_velocity`` (signed, per actuator, eq 25/27), ``acceleration`` (magnitude),
        ``peak_flow`` [m^3/s] or None; ``sway_period`` [s] (0 without sway suppression),
        ``unsuppressed_duration`` (the paper's plan of the same goal) and ``sway_added_time`` [s].
    """
    limiting = plan.limiting_actuator
    if limiting is None:
        raise ValueError(f"not a path plan: {plan!r}")
    velocity = plan.segment_peak_velocity
    acceleration = plan.segment_acceleration
    flows = plan.segment_peak_flow
    segments = []
    for k in range(plan.segment_count):
        segments.append({
            "to": plan.waypoints[k].tolist(),
            "time": float(plan.segment_times[k]),
            "limited_by": "pump budget" if limiting[k] < 0 else str(names[int(limiting[k])]),
            "peak_velocity": velocity[k].tolist(),
            "acceleration": acceleration[k].tolist(),
            "peak_flow": None if flows is None else float(flows[k]),
        })
    return {
        "names": list(names),
        "units": list(units),
        "duration": plan.duration,
        "speed_scale": plan.speed_scale,
        "start": plan.start.tolist(),
        "peak_flow": plan.peak_flow,
        "pump_flow_max": pump_flow_max,
        "sway_period": plan.sway_period,
        "unsuppressed_duration": plan.unsuppressed_duration,
        "sway_added_time": plan.duration - plan.unsuppressed_duration,
        "segments": segments,
    }


def _vector(values: Sequence[float], units: Sequence[str], digits: int = 3) -> str:
    return "[" + ", ".join(f"{v:.{digits}f} {u}".rstrip() for v, u in zip(values, units)) + "]"


def format_plan(report: dict[str, Any]) -> str:
    """The report as text: ``planned duration=... segments=...``, the start, then a line per
    segment."""
    units = report["units"]
    speed_units = [f"{u}/s" if u else "" for u in units]
    flow = report["peak_flow"]
    budget = report["pump_flow_max"]
    # The CLI's output rule: a keyword, then key=value words; the human lines follow.
    head = f"planned duration={report['duration']:.3f} segments={len(report['segments'])} speed_scale={report['speed_scale']:g}"
    if flow is not None:
        head += f" peak_flow_l_min={flow * L_PER_MIN:.1f}"
        if budget:
            head += f" budget_l_min={budget * L_PER_MIN:.1f}"
    if report.get("sway_period", 0.0) > 0.0:
        head += f" sway_added_s={report['sway_added_time']:.3f}"
    lines = [head]
    if report.get("sway_period", 0.0) > 0.0:
        added = report["sway_added_time"]
        lines.append(
            f"  sway suppression for a pendulum period of {report['sway_period']:.3f} s: +{added:.3f} s over the "
            f"paper's {report['unsuppressed_duration']:.3f} s ({100.0 * added / max(report['unsuppressed_duration'], 1e-12):.1f} %)"
        )
    lines.append(f"  from {_vector(report['start'], units)}")
    for k, seg in enumerate(report["segments"], start=1):
        line = (
            f"  segment {k}: {seg['time']:.3f} s, set by {seg['limited_by']}; to {_vector(seg['to'], units)},"
            f" peak velocity {_vector(seg['peak_velocity'], speed_units, 4)}"
        )
        if seg["peak_flow"] is not None:
            line += f", flow {seg['peak_flow'] * L_PER_MIN:.1f} L/min"
        lines.append(line)
    return "\n".join(lines) + "\n"

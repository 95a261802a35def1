"""Canonical signal names and their SI units: the one vocabulary every lugretool module uses.

Logs are mapped onto these names when they are read; the simulator, replay, identification and
reports use nothing else. Pressures are absolute. ``time`` is kept as int64 nanoseconds in a
:class:`~lugretool.logs.BenchLog` and as float seconds in simulation results.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Signal:
    name: str
    unit: str
    description: str


_SIGNALS = (
    Signal("time", "s", "time since the start of the record"),
    Signal("position", "m", "measured piston position"),
    Signal("velocity", "m/s", "piston velocity (measured or differentiated)"),
    Signal("acceleration", "m/s^2", "piston acceleration (measured or differentiated)"),
    Signal("pressure_1", "Pa", "absolute pressure in chamber 1"),
    Signal("pressure_2", "Pa", "absolute pressure in chamber 2"),
    Signal("valve_command", "1", "normalized servovalve command, -1..1 (0 = closed)"),
    Signal("position_ref", "m", "reference position"),
    Signal("velocity_ref", "m/s", "reference velocity"),
    Signal("acceleration_ref", "m/s^2", "reference acceleration"),
    Signal("jerk_ref", "m/s^3", "reference jerk"),
    Signal("differential_pressure_ref", "Pa", "reference of p1 - p2 (differential-pressure loop, presliding test)"),
    Signal("force", "N", "measured force on the piston (load cell), or the drive force of a force-driven axis"),
    Signal("external_force", "N", "external force on a force-driven axis, adding to the drive force"),
    Signal("mode", "1", "compensation mode: 0 none, 1 fixed estimates, 2 adaptive"),
    Signal("sigma0_hat", "N/m", "estimated bristle stiffness"),
    Signal("sigma1_hat", "N s/m", "estimated bristle damping"),
    Signal("sigma2_hat", "N s/m", "estimated viscous coefficient"),
    Signal("z_hat", "m", "observer estimate of the bristle deflection"),
    Signal("friction_hat", "N", "estimated friction force"),
    Signal("measured_friction", "N", "friction from a log, A (p1 - p2) - M a (or force - M a)"),
    Signal("true_position", "m", "simulated true piston position"),
    Signal("true_velocity", "m/s", "simulated true piston velocity"),
    Signal("true_pressure_1", "Pa", "simulated true absolute pressure in chamber 1"),
    Signal("true_pressure_2", "Pa", "simulated true absolute pressure in chamber 2"),
    Signal("true_z", "m", "simulated true bristle deflection"),
    Signal("true_friction", "N", "simulated true friction force"),
)

SIGNALS: dict[str, Signal] = {s.name: s for s in _SIGNALS}
UNITS: dict[str, str] = {s.name: s.unit for s in _SIGNALS}

"""Frozen, validated parameter records: the plant (cylinder, air, valve, friction, sensors),
the controller and the numerical settings. Everything is SI inside (pressures absolute).

Each field carries its unit and a description in its metadata; construction validates every
value and an error names the record, the field and the value. File I/O is in
:mod:`lugretool.params`, the built-in sets in :mod:`lugretool.presets`.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Any

from lugretool.errors import ParameterError

# ---------------------------------------------------------------------------------------------
# helpers


def _param(unit: str, doc: str, **kwargs):
    return field(metadata={"unit": unit, "doc": doc}, **kwargs)


def _fmt(value: Any, unit: str = "") -> str:
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return f"{text} {unit}".strip() if unit and unit != "1" else text


def _unit(record, name: str) -> str:
    for f in dataclasses.fields(record):
        if f.name == name:
            return f.metadata.get("unit", "")
    return ""


def _check(record, name: str, condition: bool, expectation: str) -> None:
    if not condition:
        value = getattr(record, name)
        raise ParameterError(f"{type(record).GROUP}.{name} {_fmt(value, _unit(record, name))} must be {expectation}")


def _positive(record, *names: str) -> None:
    for name in names:
        value = getattr(record, name)
        _check(record, name, math.isfinite(value) and value > 0.0, "a finite number > 0")


#: largest value a plant parameter can physically take, in SI: far beyond any pneumatic or
#: hydraulic bench (the pressure is the limit the log readers apply to pressure signals), so
#: only a wrong unit or garbage exceeds it, and the model's arithmetic stays in range
PHYSICAL_LIMITS = {
    "supply_pressure": 1e9,  # Pa (10 kbar)
    "atmospheric_pressure": 1e9,  # Pa
    "moving_mass": 1e6,  # kg (1000 t)
}


def _physical(record, *names: str) -> None:
    for name in names:
        limit = PHYSICAL_LIMITS[name]
        _check(record, name, getattr(record, name) <= limit, f"at most {limit:g} {_unit(record, name)} (physically)")


def _non_negative(record, *names: str) -> None:
    for name in names:
        value = getattr(record, name)
        _check(record, name, math.isfinite(value) and value >= 0.0, "a finite number >= 0")


def _compare(record, name: str, other: str, relation: str) -> None:
    a, b = getattr(record, name), getattr(record, other)
    ok = {">=": a >= b, ">": a > b, "<": a < b, "<=": a <= b}[relation]
    if not ok:
        raise ParameterError(
            f"{type(record).GROUP}.{name} {_fmt(a, _unit(record, name))} must be {relation} "
            f"{other} {_fmt(b, _unit(record, other))}"
        )


def _one_of(record, name: str, choices: tuple[str, ...]) -> None:
    _check(record, name, getattr(record, name) in choices, f"one of {', '.join(choices)}")


# ---------------------------------------------------------------------------------------------
# records


@dataclass(frozen=True)
class Cylinder:
    """Double-acting cylinder; chamber 1 is at the ``y = 0`` end."""

    GROUP: typing.ClassVar[str] = "cylinder"
    area: float = _param("m^2", "piston area A")
    stroke: float = _param("m", "stroke L; the piston moves in [0, L]")
    dead_volume_1: float = _param("m^3", "dead volume of chamber 1, V10")
    dead_volume_2: float = _param("m^3", "dead volume of chamber 2, V20")
    moving_mass: float = _param("kg", "moving mass M")

    def __post_init__(self):
        _positive(self, "area", "stroke", "dead_volume_1", "dead_volume_2", "moving_mass")
        _physical(self, "moving_mass")


@dataclass(frozen=True)
class Air:
    """Air and supply."""

    GROUP: typing.ClassVar[str] = "air"
    heat_ratio: float = _param("1", "ratio of specific heats r")
    gas_constant: float = _param("J/(kg K)", "gas constant of air R")
    temperature: float = _param("K", "air temperature T")
    supply_pressure: float = _param("Pa", "absolute supply pressure Ps")
    atmospheric_pressure: float = _param("Pa", "absolute atmospheric pressure P0")

    def __post_init__(self):
        _positive(self, "heat_ratio", "gas_constant", "temperature", "supply_pressure", "atmospheric_pressure")
        _physical(self, "supply_pressure", "atmospheric_pressure")
        _compare(self, "supply_pressure", "atmospheric_pressure", ">")


def _cubic_tuple(values, where: str) -> tuple[float, float, float, float]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ParameterError(f"{where} must be 4 numbers (x^3, x^2, x, 1), got {values!r}") from None
    if len(out) != 4 or not all(math.isfinite(v) for v in out):
        raise ParameterError(f"{where} must be 4 finite numbers (x^3, x^2, x, 1), got {values!r}")
    return out


@dataclass(frozen=True)
class ValveProcess:
    """One flow process (fill or exhaust of one chamber): qm = qmax fp(pb) max(fu(|ub|), 0)."""

    GROUP: typing.ClassVar[str] = "valve.<process>"
    max_flow: float = _param("kg/s", "largest mass flow qmax")
    pressure_cubic: tuple = _param("1", "fp(pb) coefficients of pb^3, pb^2, pb, 1")
    command_cubic: tuple = _param("1", "fu(|ub|) coefficients of u^3, u^2, u, 1")

    def __post_init__(self):
        _positive(self, "max_flow")
        object.__setattr__(self, "pressure_cubic", _cubic_tuple(self.pressure_cubic, "valve pressure_cubic"))
        object.__setattr__(self, "command_cubic", _cubic_tuple(self.command_cubic, "valve command_cubic"))


@dataclass(frozen=True)
class Valve:
    """Proportional 5/3 servovalve: four flow processes and the command scaling from volts."""

    GROUP: typing.ClassVar[str] = "valve"
    fill_1: ValveProcess
    exhaust_1: ValveProcess
    fill_2: ValveProcess
    exhaust_2: ValveProcess
    closed_voltage: float = _param("V", "command voltage at which the valve is closed")
    half_span_voltage: float = _param("V", "voltage from closed to fully open, ub = (u - closed)/half_span")
    spool_frequency: float = _param(
        "Hz", "natural frequency of the 2nd-order spool; the flows follow the spool (inf = instant)", default=math.inf
    )
    spool_damping: float = _param("1", "damping ratio of the spool dynamics", default=0.7)
    spool_rate_limit: float = _param(
        "1/s", "largest spool speed, normalized stroke per s (inf = none)", default=math.inf
    )

    def __post_init__(self):
        _positive(self, "half_span_voltage", "spool_damping")
        _check(self, "closed_voltage", math.isfinite(self.closed_voltage), "finite")
        for name in ("spool_frequency", "spool_rate_limit"):
            value = getattr(self, name)
            _check(self, name, not math.isnan(value) and value > 0.0, "a number > 0 (inf = off)")

    @property
    def processes(self) -> tuple[ValveProcess, ValveProcess, ValveProcess, ValveProcess]:
        """The processes in the order of :data:`lugretool.model.valve.PROCESSES`."""
        return (self.fill_1, self.exhaust_1, self.fill_2, self.exhaust_2)


FRICTION_MODELS = ("lugre", "continuous")


@dataclass(frozen=True)
class Friction:
    """LuGre friction parameters (original ``lugre`` or the paper's ``continuous`` version)."""

    GROUP: typing.ClassVar[str] = "friction"
    model: str = _param("", "lugre (original, eq. 7) or continuous (eq. 10)")
    sigma0: float = _param("N/m", "bristle stiffness")
    sigma1: float = _param("N s/m", "bristle damping")
    sigma2: float = _param("N s/m", "viscous coefficient")
    coulomb_friction: float = _param("N", "Coulomb friction Fc")
    static_friction: float = _param("N", "static friction Fs")
    stribeck_velocity: float = _param("m/s", "Stribeck velocity vs")
    kv: float = _param("s/m", "steepness of the smooth sign (2/pi) atan(kv v)")

    def __post_init__(self):
        _one_of(self, "model", FRICTION_MODELS)
        _positive(self, "sigma0", "coulomb_friction", "static_friction", "stribeck_velocity", "kv")
        _non_negative(self, "sigma1", "sigma2")
        _compare(self, "static_friction", "coulomb_friction", ">=")


DIFFERENTIATORS = ("backward", "lowpass")


@dataclass(frozen=True)
class Sensors:
    """What the bench measures and how velocity and acceleration are derived."""

    GROUP: typing.ClassVar[str] = "sensors"
    position_noise: float = _param("m", "rms position noise")
    position_resolution: float = _param("m", "position quantization step (0 = none)")
    pressure_noise: float = _param("Pa", "rms pressure noise")
    differentiator: str = _param("", "backward (difference) or lowpass (2nd-order causal filter)")
    cutoff_frequency: float = _param("Hz", "cutoff of the low-pass differentiator")
    damping_ratio: float = _param("1", "damping ratio of the low-pass differentiator")
    pressure_resolution: float = _param("Pa", "ADC quantization step of both pressure channels (0 = none)", default=0.0)
    loop_delay: int = _param(
        "periods", "computation delay: the command applied at step k is the one computed at k - delay", default=0
    )

    def __post_init__(self):
        _non_negative(self, "position_noise", "position_resolution", "pressure_noise", "pressure_resolution")
        _one_of(self, "differentiator", DIFFERENTIATORS)
        _positive(self, "cutoff_frequency", "damping_ratio")
        delay = self.loop_delay
        _check(
            self,
            "loop_delay",
            not isinstance(delay, bool) and isinstance(delay, int) and 0 <= delay <= 10_000,
            "an integer in 0..10000",
        )


ADAPTATION_LAWS = ("paper", "projection", "leakage", "deadzone")


@dataclass(frozen=True)
class Controller:
    """Cascade controller (21)-(25) with its observer, adaptation law and schedule."""

    GROUP: typing.ClassVar[str] = "controller"
    friction: Friction  # nominal model: initial estimates; its sigma0 stays fixed inside g
    sliding_gain: float = _param("1/s", "lambda of s = ed + lambda e")
    damping_gain: float = _param("N s/m", "KD of the mechanical law (21)")
    pressure_gain: float = _param("1/s", "KP of the pressure law (22)")
    observer_gain: float = _param("1/s", "mu0 of the observer (24)")
    # units from (25): [N/(m s)] = gamma [m] [m/s]; [N/m] = beta [m/s] [m/s]; [N/m] = chi [m/s] [m/s]
    adaptation_gain_sigma0: float = _param("N/m^3", "gamma of (25), s0h_d = -gamma zh s")
    adaptation_gain_sigma1: float = _param("N s^2/m^3", "beta of (25), s1h_d = -beta zhd s")
    adaptation_gain_sigma2: float = _param("N s^2/m^3", "chi of (25), s2h_d = -chi v s")
    law: str = _param("", "adaptation law: paper, projection, leakage or deadzone")
    lower_bounds: tuple[float, float, float] = _param(
        "N/m, N s/m, N s/m", "lower bounds of sigma0_hat, sigma1_hat, sigma2_hat"
    )
    upper_bounds: tuple[float, float, float] = _param(
        "N/m, N s/m, N s/m", "upper bounds of sigma0_hat, sigma1_hat, sigma2_hat (every law but paper; inf = none)"
    )
    leakage_rate: float = _param("1/s", "sigma-modification rate toward the nominal values (leakage law)")
    deadzone_width: float = _param("m/s", "no adaptation while |s| is below this (deadzone law)")
    compensation_start: float = _param("s", "time at which friction compensation starts")
    adaptation_start: float = _param("s", "time at which adaptation starts")
    adaptation_rate_terms: bool = _param("", "include the estimates' rates in the force rate fhd")
    control_period: float = _param("s", "control period (zero-order hold on the command)")

    def __post_init__(self):
        for name in ("lower_bounds", "upper_bounds"):
            values = getattr(self, name)
            try:
                values = tuple(float(v) for v in values)
            except (TypeError, ValueError):
                raise ParameterError(f"controller.{name} must be 3 numbers, got {values!r}") from None
            if len(values) != 3 or any(math.isnan(v) for v in values):
                raise ParameterError(f"controller.{name} must be 3 numbers, got {values!r}")
            object.__setattr__(self, name, values)
        _positive(self, "sliding_gain", "damping_gain", "pressure_gain", "control_period")
        _non_negative(
            self,
            "observer_gain",
            "adaptation_gain_sigma0",
            "adaptation_gain_sigma1",
            "adaptation_gain_sigma2",
            "leakage_rate",
            "deadzone_width",
            "compensation_start",
            "adaptation_start",
        )
        _one_of(self, "law", ADAPTATION_LAWS)
        for i, label in enumerate(("sigma0", "sigma1", "sigma2")):
            low, high = self.lower_bounds[i], self.upper_bounds[i]
            if not (low <= high):
                raise ParameterError(f"controller.lower_bounds {label} {low:g} must be <= upper_bounds {high:g}")
            if low < 0.0:
                raise ParameterError(f"controller.lower_bounds {label} {low:g} must be >= 0")
        initial = (self.friction.sigma0, self.friction.sigma1, self.friction.sigma2)
        for i, label in enumerate(("sigma0", "sigma1", "sigma2")):
            if not (self.lower_bounds[i] <= initial[i] <= self.upper_bounds[i]):
                raise ParameterError(
                    f"controller.friction.{label} {initial[i]:g} must lie within the bounds "
                    f"[{self.lower_bounds[i]:g}, {self.upper_bounds[i]:g}]"
                )
        if self.friction.model != "continuous":
            raise ParameterError(
                f"controller.friction.model {self.friction.model} must be continuous "
                "(the observer is the continuous LuGre model, eq. 24)"
            )
        _compare(self, "adaptation_start", "compensation_start", ">=")


@dataclass(frozen=True)
class Simulation:
    """Numerical settings of the simulated bench."""

    GROUP: typing.ClassVar[str] = "simulation"
    substeps: int = _param("1", "RK4 steps of the plant in each control period")

    def __post_init__(self):
        if isinstance(self.substeps, bool) or not (isinstance(self.substeps, int) and 1 <= self.substeps <= 10_000):
            raise ParameterError(f"simulation.substeps {self.substeps!r} must be an integer in 1..10000")


@dataclass(frozen=True)
class Plant:
    """The bench: cylinder, air, valve, the true friction and the sensors."""

    cylinder: Cylinder
    air: Air
    valve: Valve
    friction: Friction
    sensors: Sensors


@dataclass(frozen=True)
class Setup:
    """Everything a simulation needs: the bench, the controller and numerical settings."""

    plant: Plant
    controller: Controller
    simulation: Simulation

    def replace(self, **changes) -> Setup:
        return dataclasses.replace(self, **changes)


PLANT_GROUPS = ("cylinder", "air", "valve", "friction", "sensors")
ALL_GROUPS = PLANT_GROUPS + ("controller", "simulation")


def flatten(setup: Setup, groups: tuple[str, ...] = ALL_GROUPS) -> list[tuple[str, Any, str]]:
    """(dotted key, value, unit) for every parameter, in file order."""
    rows: list[tuple[str, Any, str]] = []

    def walk(prefix: str, record) -> None:
        for f in dataclasses.fields(record):
            value = getattr(record, f.name)
            if dataclasses.is_dataclass(value):
                walk(f"{prefix}.{f.name}", value)
            else:
                rows.append((f"{prefix}.{f.name}", value, f.metadata.get("unit", "")))

    for group in groups:
        record = getattr(setup.plant, group) if group in PLANT_GROUPS else getattr(setup, group)
        walk(group, record)
    return rows

"""Built-in parameter sets.

``sobczyk2016`` is every value of docs/model.md: the bench of Sobczyk et al. (2016), with the
friction map of its static identification, the controller of its experiments (gain set 1 of
Table 1) and, for the simulated bench only, an assumed true sigma0 and sigma1 that differ from
the controller's initial estimates. Each value's source is ``paper`` or ``assumed``.
"""

from __future__ import annotations

import dataclasses
import math

from lugretool.errors import UsageError
from lugretool.params.records import (
    DEFAULT_SUBSTEPS,
    Air,
    Controller,
    Cylinder,
    Friction,
    Plant,
    Sensors,
    Setup,
    Simulation,
    Valve,
    ValveProcess,
    flatten,
)

#: Table 1 of the paper: (lambda [1/s], KD [N s/m]) of gain sets 1..5
GAIN_SETS = ((50.0, 10.0), (60.0, 15.0), (70.0, 20.0), (80.0, 25.0), (90.0, 30.0))

# qmax per process is not in the paper: 7e-3 kg/s is about 350 Nl/min (docs/model.md section 2)
_QMAX = 7.0e-3


def _sobczyk2016() -> Setup:
    cylinder = Cylinder(area=4.19e-4, stroke=1.0, dead_volume_1=1.96e-6, dead_volume_2=4.91e-6, moving_mass=3.66)
    air = Air(
        heat_ratio=1.4, gas_constant=286.9, temperature=293.15, supply_pressure=7.0e5, atmospheric_pressure=1.013e5
    )
    valve = Valve(
        fill_1=ValveProcess(_QMAX, (-1.888, 1.157, -0.191, 1.007), (1.2, -3.5, 3.58, -0.3)),
        exhaust_1=ValveProcess(_QMAX, (0.346, -1.747, 2.312, 0.09), (1.265, -3.282, 3.148, -0.112)),
        fill_2=ValveProcess(_QMAX, (-2.395, 1.851, -0.362, 1.014), (1.198, -3.446, 3.42, -0.161)),
        exhaust_2=ValveProcess(_QMAX, (-0.029, -0.857, 1.88, 0.109), (1.2, -3.5, 3.6, -0.3)),
        closed_voltage=5.0,
        half_span_voltage=5.0,
    )
    bench_friction = Friction(
        model="lugre",
        sigma0=5.0e4,
        sigma1=150.0,
        sigma2=89.9,
        coulomb_friction=64.3,
        static_friction=75.0,
        stribeck_velocity=0.02,
        kv=1000.0,
    )
    nominal_friction = Friction(
        model="continuous",
        sigma0=4500.0,
        sigma1=93.1,
        sigma2=89.9,
        coulomb_friction=64.3,
        static_friction=75.0,
        stribeck_velocity=0.02,
        kv=1000.0,
    )
    sensors = Sensors(
        position_noise=2e-5,
        position_resolution=1.0 / 65536.0,
        pressure_noise=300.0,
        differentiator="lowpass",
        cutoff_frequency=60.0,
        damping_ratio=0.7071067811865476,
    )
    controller = Controller(
        friction=nominal_friction,
        sliding_gain=GAIN_SETS[0][0],
        damping_gain=GAIN_SETS[0][1],
        pressure_gain=150.0,
        observer_gain=10.0,
        adaptation_gain_sigma0=1000.0,
        adaptation_gain_sigma1=20.0,
        adaptation_gain_sigma2=1.0,
        law="paper",
        lower_bounds=(0.0, 0.0, 0.0),
        upper_bounds=(math.inf, math.inf, math.inf),
        leakage_rate=0.01,
        deadzone_width=0.005,
        compensation_start=15.0,
        adaptation_start=30.0,
        adaptation_rate_terms=False,
        control_period=1e-3,
    )
    plant = Plant(cylinder=cylinder, air=air, valve=valve, friction=bench_friction, sensors=sensors)
    return Setup(plant=plant, controller=controller, simulation=Simulation(substeps=DEFAULT_SUBSTEPS))


_PAPER = {
    "cylinder.area",
    "cylinder.stroke",
    "cylinder.dead_volume_1",
    "cylinder.dead_volume_2",
    "cylinder.moving_mass",
    "air.heat_ratio",
    "air.gas_constant",
    "air.temperature",
    "friction.sigma2",
    "friction.coulomb_friction",
    "friction.static_friction",
    "friction.stribeck_velocity",
    "controller.friction.sigma0",
    "controller.friction.sigma1",
    "controller.friction.sigma2",
    "controller.friction.coulomb_friction",
    "controller.friction.static_friction",
    "controller.friction.stribeck_velocity",
    "controller.friction.model",
    "controller.sliding_gain",
    "controller.damping_gain",
    "controller.pressure_gain",
    "controller.law",
    "controller.lower_bounds",
    "controller.compensation_start",
    "controller.adaptation_start",
    "controller.adaptation_rate_terms",
    "controller.control_period",
}
_PAPER |= {
    f"valve.{p}.{c}"
    for p in ("fill_1", "exhaust_1", "fill_2", "exhaust_2")
    for c in ("pressure_cubic", "command_cubic")
}

_PRESETS = {"sobczyk2016": _sobczyk2016}
NAMES = tuple(_PRESETS)


def get(name: str) -> Setup:
    try:
        return _PRESETS[name]()
    except KeyError:
        raise UsageError(f"unknown preset {name!r}; available: {', '.join(NAMES)}") from None


def sources(name: str) -> dict[str, str]:
    setup = get(name)
    return {key: ("paper" if key in _PAPER else "assumed") for key, _, _ in flatten(setup)}


def with_gain_set(setup: Setup, number: int) -> Setup:
    """``setup`` with lambda and KD of Table 1's gain set ``number`` (1..5)."""
    if not 1 <= number <= len(GAIN_SETS):
        raise UsageError(f"gain set {number} does not exist; Table 1 has sets 1..{len(GAIN_SETS)}")
    sliding, damping = GAIN_SETS[number - 1]
    controller = dataclasses.replace(setup.controller, sliding_gain=sliding, damping_gain=damping)
    return dataclasses.replace(setup, controller=controller)


def parse_gain_sets(text: str, name: str = "gain sets") -> list[int] | None:
    """``all`` (None) or a comma-separated list of Table 1 gain-set numbers, e.g. ``1,3,5``.

    ``name`` labels ``text`` in the error messages (an option, a manifest field).
    """
    if text.strip().lower() == "all":
        return None
    try:
        numbers = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise UsageError(f"{name} {text!r} must be 'all' or numbers like 1,3,5") from None
    if not numbers:
        raise UsageError(f"{name} needs at least one number")
    for n in numbers:
        if not 1 <= n <= len(GAIN_SETS):
            raise UsageError(f"gain set {n} does not exist; Table 1 has sets 1..{len(GAIN_SETS)}")
    return numbers

"""Built-in parameter sets.

``sobczyk2016`` is every value of docs/model.md: the bench of Sobczyk et al. (2016), with the
friction map of its static identification, the controller of its experiments (gain set 1 of
Table 1) and, for the simulated bench only, an assumed true sigma0 and sigma1 that differ from
the controller's initial estimates. Each value's source is ``paper`` or ``assumed``.

``sobczyk2016-rig`` is the same bench made rig-like: a finite, rate-limited servovalve spool
(the class of the paper's FESTO MPYE-5), the noise and quantization of a potentiometer and
pressure transducers read by a 16/12-bit dSPACE DS1104, a 40 Hz differentiator and one control
period of computation delay. Only ``valve.spool_*`` and ``sensors`` differ; each changed value's
source is ``rig-like: <why>``. On it, 3 of the paper's 6 findings hold (docs/model.md section 6).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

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

#: the values ``sobczyk2016-rig`` changes: dotted key -> (value, why); the why is the source
_RIG: dict[str, tuple[float | int, str]] = {
    "valve.spool_frequency": (
        100.0,
        "catalog class: a FESTO MPYE-5 small-signal cut-off is of the order of 100 Hz; check the data sheet",
    ),
    "valve.spool_damping": (
        0.7,
        "assumed: a position-controlled spool without overshoot; 0.4-1.0 moves the peak 5-10 mm",
    ),
    "valve.spool_rate_limit": (200.0, "assumed: closed to fully open in about 5 ms, the MPYE switching-time class"),
    "sensors.position_noise": (1e-4, "assumed: potentiometer at 10 V over 1 m, 1 mV rms of cable and ADC noise"),
    "sensors.position_resolution": (1.0 / 32768.0, "DS1104 16-bit ADC over +-10 V at 10 V/m"),
    "sensors.pressure_noise": (1000.0, "assumed: 0.1 % of a 0-10 bar transducer; no finding moves with it"),
    "sensors.cutoff_frequency": (
        40.0,
        "assumed: the paper says only numerical differentiation; 24-60 Hz keep the peak-error finding",
    ),
    "sensors.pressure_resolution": (1e6 / 2048.0, "DS1104 12-bit ADC over +-10 V at 1 V/bar"),
    "sensors.loop_delay": (1, "assumed: DS1104 samples at the 1 ms interrupt, writes the command at the next"),
}


def _sobczyk2016_rig() -> Setup:
    setup = _sobczyk2016()
    values: dict[str, Any] = {key.split(".", 1)[1]: value for key, (value, _) in _RIG.items()}
    valve = dataclasses.replace(setup.plant.valve, **{k: v for k, v in values.items() if k.startswith("spool_")})
    sensors = dataclasses.replace(
        setup.plant.sensors, **{k: v for k, v in values.items() if not k.startswith("spool_")}
    )
    return dataclasses.replace(setup, plant=dataclasses.replace(setup.plant, valve=valve, sensors=sensors))


_PRESETS = {"sobczyk2016": _sobczyk2016, "sobczyk2016-rig": _sobczyk2016_rig}
NAMES = tuple(_PRESETS)


def get(name: str) -> Setup:
    try:
        return _PRESETS[name]()
    except KeyError:
        raise UsageError(f"unknown preset {name!r}; available: {', '.join(NAMES)}") from None


def sources(name: str) -> dict[str, str]:
    """Source of each value of preset ``name``: ``paper``, ``assumed`` or, for the values
    ``sobczyk2016-rig`` changes, ``rig-like: <why>``."""
    setup = get(name)
    rig = {key: f"rig-like: {why}" for key, (_, why) in _RIG.items()} if name == "sobczyk2016-rig" else {}
    return {key: rig.get(key, "paper" if key in _PAPER else "assumed") for key, _, _ in flatten(setup)}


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

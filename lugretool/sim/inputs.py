"""What the closed-loop kernel takes from a setup: its parameter vectors and arrays, and the
plant's state at rest."""

from __future__ import annotations

from typing import Any

import numpy as np

from lugretool.control import controller_vector, plant_vector, valve_arrays
from lugretool.errors import SimulationError
from lugretool.filters import differentiator_coefficients
from lugretool.params import Setup
from lugretool.sim.plant import PLANT_STATE_SIZE


def kernel_inputs(setup: Setup, noise: bool) -> Any:
    """The closed loop's parameter inputs for ``setup``: plant and controller records, the valve
    arrays (max_flow, pressure and command cubics), the differentiator's coefficients and the
    sensor amplitudes (position noise [m] and resolution [m], pressure noise and resolution
    [Pa]; all 0 with ``noise`` False)."""
    plant, controller, sensors = setup.plant, setup.controller, setup.plant.sensors
    filt = differentiator_coefficients(
        sensors.differentiator, controller.control_period, sensors.cutoff_frequency, sensors.damping_ratio
    )
    amplitudes = (
        (sensors.position_noise, sensors.position_resolution, sensors.pressure_noise, sensors.pressure_resolution)
        if noise
        else (0.0, 0.0, 0.0, 0.0)
    )
    return plant_vector(plant), controller_vector(controller), valve_arrays(plant.valve), filt, amplitudes


def initial_plant_state(setup: Setup, position: float) -> np.ndarray:
    """At rest at ``position`` with both chambers at mid pressure (zero net force) and the
    spool at rest, closed: (y, v, p1, p2, z, spool, spool_rate). [m, Pa, -]"""
    air = setup.plant.air
    middle = 0.5 * (air.supply_pressure + air.atmospheric_pressure)
    return np.array([position, 0.0, middle, middle, 0.0, 0.0, 0.0])


def full_plant_state(state: Any) -> np.ndarray:
    """A plant state of 5 (y, v, p1, p2, z) or 7 values as the kernel's 7: a spool at rest,
    closed, when not given. Raises SimulationError for another size."""
    values = np.array(state, dtype=float).reshape(-1)
    if values.size == PLANT_STATE_SIZE - 2:
        values = np.concatenate([values, np.zeros(2)])
    if values.size != PLANT_STATE_SIZE:
        raise SimulationError(f"a plant state has 5 or {PLANT_STATE_SIZE} values, got {values.size}")
    return values

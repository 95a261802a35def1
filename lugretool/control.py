"""The cascade controller of Sobczyk et al. (2016): observer (24), adaptation laws (25 and
alternatives), mechanical law (21), pressure law (22) and the valve inversion.

The observer-and-adaptation step, :func:`observer_step`, is the one function both the
simulator's controller and the offline replay call. Kernel parameters come as float tuples
built by :func:`controller_vector` and :func:`plant_vector` from the parameter records.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from lugretool._jit import jit
from lugretool.model.lugre import (
    MODEL_CODES,
    continuous_force_rate,
    continuous_z_accel,
    continuous_z_rate,
    lugre_force,
)
from lugretool.model.pneumatics import chamber_volumes, motion_pressure_term
from lugretool.model.valve import command_for_demand
from lugretool.params import ADAPTATION_LAWS, Controller, Plant, Valve


class Law(IntEnum):
    """Adaptation laws as the kernels take them (``ControllerVector.law``); the names are
    :data:`lugretool.params.ADAPTATION_LAWS`, in upper case."""

    PAPER = 0
    PROJECTION = 1
    LEAKAGE = 2
    DEADZONE = 3


class Mode(IntEnum):
    """Compensation modes of the paper's schedule (the ``mode`` signal)."""

    NONE = 0  # no compensation
    FIXED = 1  # compensation with fixed estimates
    ADAPTIVE = 2  # compensation and adaptation


#: adaptation law name -> kernel code
LAW_CODES = {name: Law[name.upper()] for name in ADAPTATION_LAWS}

#: observer state layout, in the order of the state array
OBSERVER_STATE = ("z_hat", "sigma0_hat", "sigma1_hat", "sigma2_hat")
Z_HAT = OBSERVER_STATE.index("z_hat")
SIGMA0_HAT = OBSERVER_STATE.index("sigma0_hat")
SIGMA1_HAT = OBSERVER_STATE.index("sigma1_hat")
SIGMA2_HAT = OBSERVER_STATE.index("sigma2_hat")
OBSERVER_STATE_SIZE = len(OBSERVER_STATE)


class PlantVector(NamedTuple):
    """Plant constants as the kernels take them (SI)."""

    area: float
    stroke: float
    dead_volume_1: float
    dead_volume_2: float
    mass: float
    heat_ratio: float
    gas_constant: float
    temperature: float
    supply_pressure: float
    atmospheric_pressure: float
    friction_model: int  # MODEL_CODES: 0 original LuGre, 1 continuous
    sigma0: float
    sigma1: float
    sigma2: float
    coulomb: float
    static: float
    stribeck_velocity: float
    kv: float
    spool_omega: float  # natural frequency of the spool [rad/s]; 0 = instant valve
    spool_damping: float
    spool_rate_limit: float  # [1/s]; inf = none


class ControllerVector(NamedTuple):
    """Controller constants as the kernels take them (SI)."""

    sliding_gain: float
    damping_gain: float
    pressure_gain: float
    observer_gain: float
    gamma: float
    beta: float
    chi: float
    law: int  # a Law
    lower_0: float
    lower_1: float
    lower_2: float
    upper_0: float
    upper_1: float
    upper_2: float
    leakage_rate: float
    deadzone_width: float
    nominal_sigma0: float
    nominal_sigma1: float
    nominal_sigma2: float
    coulomb: float
    static: float
    stribeck_velocity: float
    kv: float
    rate_terms: float
    control_period: float
    compensation_start: float
    adaptation_start: float


def plant_vector(plant: Plant) -> PlantVector:
    c, a, f, v = plant.cylinder, plant.air, plant.friction, plant.valve
    return PlantVector(
        c.area,
        c.stroke,
        c.dead_volume_1,
        c.dead_volume_2,
        c.moving_mass,
        a.heat_ratio,
        a.gas_constant,
        a.temperature,
        a.supply_pressure,
        a.atmospheric_pressure,
        MODEL_CODES[f.model],
        f.sigma0,
        f.sigma1,
        f.sigma2,
        f.coulomb_friction,
        f.static_friction,
        f.stribeck_velocity,
        f.kv,
        2.0 * math.pi * v.spool_frequency if math.isfinite(v.spool_frequency) else 0.0,
        v.spool_damping,
        v.spool_rate_limit,
    )


def valve_arrays(valve: Valve) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(max_flow (4,), pressure cubics (4, 4), command cubics (4, 4)) in process order."""
    processes = valve.processes
    max_flow = np.array([p.max_flow for p in processes])
    pressure = np.array([p.pressure_cubic for p in processes])
    command = np.array([p.command_cubic for p in processes])
    return max_flow, pressure, command


def controller_vector(controller: Controller) -> ControllerVector:
    c, f = controller, controller.friction
    return ControllerVector(
        c.sliding_gain,
        c.damping_gain,
        c.pressure_gain,
        c.observer_gain,
        c.adaptation_gain_sigma0,
        c.adaptation_gain_sigma1,
        c.adaptation_gain_sigma2,
        int(LAW_CODES[c.law]),
        *c.lower_bounds,
        *c.upper_bounds,
        c.leakage_rate,
        c.deadzone_width,
        f.sigma0,
        f.sigma1,
        f.sigma2,
        f.coulomb_friction,
        f.static_friction,
        f.stribeck_velocity,
        f.kv,
        1.0 if c.adaptation_rate_terms else 0.0,
        c.control_period,
        c.compensation_start,
        c.adaptation_start,
    )


def initial_observer_state(controller: Controller) -> np.ndarray:
    """z_hat = 0 and the initial estimates sigma0, sigma1, sigma2 of the nominal model."""
    f = controller.friction
    state = np.empty(OBSERVER_STATE_SIZE)
    state[Z_HAT] = 0.0
    state[SIGMA0_HAT], state[SIGMA1_HAT], state[SIGMA2_HAT] = f.sigma0, f.sigma1, f.sigma2
    return state


@jit
def scheduled_mode(time, compensation_start, adaptation_start):
    """The paper's schedule: 0 before compensation starts, 1 with fixed estimates, 2 adaptive."""
    if time < compensation_start:
        return Mode.NONE
    if time < adaptation_start:
        return Mode.FIXED
    return Mode.ADAPTIVE


@jit
def _bounded(value, lower, upper, use_upper):
    value = max(value, lower)
    if use_upper:
        value = min(value, upper)
    return value


@jit
def adaptation_rates(ctrl, z_hat, z_hat_rate, velocity, sliding, sigma0_hat, sigma1_hat, sigma2_hat):
    """Rates of the estimates, eq. (25) and its alternatives. [N/(m s)], [N/m], [N/m]

    ``paper`` and ``projection``: s0h_d = -gamma zh s, s1h_d = -beta zhd s, s2h_d = -chi v s.
    ``leakage`` adds ``-leakage_rate (estimate - nominal)`` (sigma-modification).
    ``deadzone`` stops adaptation while ``|s| < deadzone_width``.
    The bounds are applied by :func:`observer_step` (projection of the updated values).
    """
    rate0 = -ctrl.gamma * z_hat * sliding
    rate1 = -ctrl.beta * z_hat_rate * sliding
    rate2 = -ctrl.chi * velocity * sliding
    law = ctrl.law
    if law == Law.LEAKAGE:
        rate0 -= ctrl.leakage_rate * (sigma0_hat - ctrl.nominal_sigma0)
        rate1 -= ctrl.leakage_rate * (sigma1_hat - ctrl.nominal_sigma1)
        rate2 -= ctrl.leakage_rate * (sigma2_hat - ctrl.nominal_sigma2)
    elif law == Law.DEADZONE and abs(sliding) < ctrl.deadzone_width:
        rate0 = 0.0
        rate1 = 0.0
        rate2 = 0.0
    return rate0, rate1, rate2


@jit
def observer_step(state, ctrl, mode, velocity, acceleration, sliding, sliding_rate):
    """One control period of the friction observer (24) and the adaptation (25).

    Computes, from the state at the start of the period, the estimated friction and its rate,
    then advances ``state`` (z_hat, sigma0_hat, sigma1_hat, sigma2_hat) in place by forward
    Euler over ``ctrl.control_period``. Estimates move only in ``mode`` 2 and are projected onto
    their bounds: the lower bounds for every law, the upper bounds too for every law but
    ``paper`` (whose projection is onto >= 0 only, as in the paper).

    Parameters
    ----------
    state : array (4,)
        Observer state z_hat [m], sigma0_hat [N/m], sigma1_hat, sigma2_hat [N s/m], updated
        in place.
    ctrl : ControllerVector
    mode : int
        0 no compensation, 1 fixed estimates, 2 adaptive.
    velocity, acceleration : float
        Measured (differentiated) piston velocity [m/s] and acceleration [m/s^2].
    sliding, sliding_rate : float
        s = ed + lambda e [m/s] and its rate sd = edd + lambda ed [m/s^2].

    Returns
    -------
    (friction_hat, friction_hat_rate, z_hat_rate) : tuple of float
        fh (23) [N], fhd from (12)-(18) applied to the observer [N/s], and zhd (24) [m/s].
    """
    z_hat = state[Z_HAT]
    s0h = state[SIGMA0_HAT]
    s1h = state[SIGMA1_HAT]
    s2h = state[SIGMA2_HAT]
    # g inside the observer uses the nominal sigma0, held fixed (docs/model.md section 4)
    z_hat_rate = continuous_z_rate(
        velocity, z_hat, ctrl.nominal_sigma0, ctrl.coulomb, ctrl.static, ctrl.stribeck_velocity, ctrl.kv
    )
    z_hat_rate -= ctrl.observer_gain * sliding
    z_hat_accel = continuous_z_accel(
        velocity,
        acceleration,
        z_hat,
        z_hat_rate,
        ctrl.nominal_sigma0,
        ctrl.coulomb,
        ctrl.static,
        ctrl.stribeck_velocity,
        ctrl.kv,
    )
    z_hat_accel -= ctrl.observer_gain * sliding_rate
    # (23): eq. (9) with the estimates; its rate: eq. (12) with the estimates held
    friction_hat = lugre_force(z_hat, z_hat_rate, velocity, s0h, s1h, s2h)
    friction_hat_rate = continuous_force_rate(z_hat_rate, z_hat_accel, acceleration, s0h, s1h, s2h)
    rate0, rate1, rate2 = 0.0, 0.0, 0.0
    if mode == Mode.ADAPTIVE:
        rate0, rate1, rate2 = adaptation_rates(ctrl, z_hat, z_hat_rate, velocity, sliding, s0h, s1h, s2h)
        if ctrl.rate_terms != 0.0:
            # the product rule's other half: the estimates' rates times the regressors of (9)
            friction_hat_rate += lugre_force(z_hat, z_hat_rate, velocity, rate0, rate1, rate2)
    dt = ctrl.control_period
    use_upper = ctrl.law != Law.PAPER
    state[Z_HAT] = z_hat + dt * z_hat_rate
    state[SIGMA0_HAT] = _bounded(s0h + dt * rate0, ctrl.lower_0, ctrl.upper_0, use_upper)
    state[SIGMA1_HAT] = _bounded(s1h + dt * rate1, ctrl.lower_1, ctrl.upper_1, use_upper)
    state[SIGMA2_HAT] = _bounded(s2h + dt * rate2, ctrl.lower_2, ctrl.upper_2, use_upper)
    return friction_hat, friction_hat_rate, z_hat_rate


@jit
def tracking_errors(ctrl, position, velocity, acceleration, position_ref, velocity_ref, acceleration_ref):
    """(e, ed, edd, s, sd) of eqs. (19)-(20). [m], [m/s], [m/s^2], [m/s], [m/s^2]"""
    error = position - position_ref
    error_rate = velocity - velocity_ref
    error_accel = acceleration - acceleration_ref
    lam = ctrl.sliding_gain
    return (error, error_rate, error_accel, error_rate + lam * error, error_accel + lam * error_rate)


@jit
def pressure_demand(
    plant,
    ctrl,
    position,
    velocity,
    pressure_1,
    pressure_2,
    error_rate,
    error_accel,
    sliding,
    sliding_rate,
    acceleration_ref,
    jerk_ref,
    friction_hat,
    friction_hat_rate,
):
    """Flow demand uh* of the pressure law (22), with pDd_ref from (21). [Pa/s]

    A pDd_ref = -KD s + M (a_ref - lambda ed) + fh, and its analytic rate
    A d/dt(pDd_ref) = -KD sd + M (j_ref - lambda edd) + fhd; then
    uh* = -h - A s - KP (pD - pDd_ref) + d/dt(pDd_ref). Returns (uh*, pDd_ref).
    """
    area = plant.area
    lam = ctrl.sliding_gain
    kd = ctrl.damping_gain
    reference = (-kd * sliding + plant.mass * (acceleration_ref - lam * error_rate) + friction_hat) / area
    reference_rate = (-kd * sliding_rate + plant.mass * (jerk_ref - lam * error_accel) + friction_hat_rate) / area
    y = min(max(position, 0.0), plant.stroke)
    h = motion_pressure_term(
        y,
        velocity,
        pressure_1,
        pressure_2,
        area,
        plant.stroke,
        plant.dead_volume_1,
        plant.dead_volume_2,
        plant.heat_ratio,
    )
    demand = -h - area * sliding - ctrl.pressure_gain * (pressure_1 - pressure_2 - reference) + reference_rate
    return demand, reference


@jit
def controller_step(
    state,
    plant,
    ctrl,
    max_flow,
    pressure_cubics,
    command_cubics,
    mode,
    position,
    velocity,
    acceleration,
    pressure_1,
    pressure_2,
    position_ref,
    velocity_ref,
    acceleration_ref,
    jerk_ref,
):
    """One control period of the cascade controller; returns (command, friction_hat, z_hat_rate).

    Runs the observer (always) and applies the compensation in modes 1 and 2, computes the
    demand of (21)-(22) and inverts the valve model into a normalized command in [-1, 1].
    ``state`` is the observer state, advanced in place.
    """
    _, error_rate, error_accel, sliding, sliding_rate = tracking_errors(
        ctrl, position, velocity, acceleration, position_ref, velocity_ref, acceleration_ref
    )
    friction_hat, friction_hat_rate, z_hat_rate = observer_step(
        state, ctrl, mode, velocity, acceleration, sliding, sliding_rate
    )
    compensation = friction_hat if mode != Mode.NONE else 0.0
    compensation_rate = friction_hat_rate if mode != Mode.NONE else 0.0
    demand, _ = pressure_demand(
        plant,
        ctrl,
        position,
        velocity,
        pressure_1,
        pressure_2,
        error_rate,
        error_accel,
        sliding,
        sliding_rate,
        acceleration_ref,
        jerk_ref,
        compensation,
        compensation_rate,
    )
    command = valve_command(plant, max_flow, pressure_cubics, command_cubics, position, pressure_1, pressure_2, demand)
    return command, friction_hat, z_hat_rate


@jit
def valve_command(plant, max_flow, pressure_cubics, command_cubics, position, pressure_1, pressure_2, demand):
    """The normalized command that delivers the pressure-loop demand uh* [Pa/s]: eq. (6)
    inverted through the valve model at the measured state."""
    y = min(max(position, 0.0), plant.stroke)
    volume_1, volume_2 = chamber_volumes(y, plant.area, plant.stroke, plant.dead_volume_1, plant.dead_volume_2)
    rrt = plant.heat_ratio * plant.gas_constant * plant.temperature
    return command_for_demand(
        demand / rrt,
        pressure_1,
        pressure_2,
        volume_1,
        volume_2,
        max_flow,
        pressure_cubics,
        command_cubics,
        plant.supply_pressure,
        plant.atmospheric_pressure,
    )


@jit(inline=True)
def position_pd_command(reference, position, filtered, filtered_previous, period, position_gain, velocity_gain, limit):
    """Linear position law nu = kp kv (qr - q) - kv (qf - qf_prev) / T, saturated at +-limit.

    The EMPS controller, eq. (6) of Janot, Gautier, Brunot (2019): the position error from the
    measured position, the velocity from the filtered one (their section 2.2).

    Parameters
    ----------
    reference : float
        Reference position qr. [m]
    position : float
        Measured position q. [m]
    filtered, filtered_previous : float
        The filtered measured position now and one period before. [m]
    period : float
        Control period T. [s]
    position_gain : float
        kp. [1/s]
    velocity_gain : float
        kv. [V/(m/s)]
    limit : float
        Saturation of the command (inf = none). [V]
    """
    velocity = (filtered - filtered_previous) / period
    command = position_gain * velocity_gain * (reference - position) - velocity_gain * velocity
    return min(max(command, -limit), limit)

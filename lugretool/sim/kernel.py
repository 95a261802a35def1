"""Numba kernel of the simulated bench: the whole closed loop, one control period at a time.

Within a control period the command is held (zero-order hold) and the plant is advanced by
``substeps`` steps of :func:`lugretool.sim.plant.plant_step`.
"""

from __future__ import annotations

import numpy as np

from lugretool._jit import jit
from lugretool.control import (
    SIGMA0_HAT,
    SIGMA1_HAT,
    SIGMA2_HAT,
    Z_HAT,
    PlantVector,
    controller_step,
    pressure_demand,
    scheduled_mode,
    valve_command,
)
from lugretool.filters import differentiate_step
from lugretool.model.valve import spool_propagator
from lugretool.sim.plant import P1, P2, PLANT_STATE_SIZE, V, Y, Z, friction_force, plant_step
from lugretool.sim.pressure_loop import pressure_loop_command

#: controller kinds of the loop kernel
CASCADE, VELOCITY_PI, OPEN_LOOP = 0, 1, 2
#: differential-pressure loop, piston free (presliding test, :mod:`lugretool.sim.pressure_loop`)
PRESSURE_LOOP = 3

#: recorded columns of the loop kernel, in order
COLUMNS = (
    "position",
    "velocity",
    "acceleration",
    "pressure_1",
    "pressure_2",
    "valve_command",
    "sigma0_hat",
    "sigma1_hat",
    "sigma2_hat",
    "z_hat",
    "friction_hat",
    "true_position",
    "true_velocity",
    "true_pressure_1",
    "true_pressure_2",
    "true_z",
    "true_friction",
    "mode",
)
N_COLUMNS = len(COLUMNS)
#: row of each recorded signal in the kernel's output
COL_POSITION = COLUMNS.index("position")
COL_VELOCITY = COLUMNS.index("velocity")
COL_ACCELERATION = COLUMNS.index("acceleration")
COL_PRESSURE_1 = COLUMNS.index("pressure_1")
COL_PRESSURE_2 = COLUMNS.index("pressure_2")
COL_VALVE_COMMAND = COLUMNS.index("valve_command")
COL_SIGMA0_HAT = COLUMNS.index("sigma0_hat")
COL_SIGMA1_HAT = COLUMNS.index("sigma1_hat")
COL_SIGMA2_HAT = COLUMNS.index("sigma2_hat")
COL_Z_HAT = COLUMNS.index("z_hat")
COL_FRICTION_HAT = COLUMNS.index("friction_hat")
COL_TRUE_POSITION = COLUMNS.index("true_position")
COL_TRUE_VELOCITY = COLUMNS.index("true_velocity")
COL_TRUE_PRESSURE_1 = COLUMNS.index("true_pressure_1")
COL_TRUE_PRESSURE_2 = COLUMNS.index("true_pressure_2")
COL_TRUE_Z = COLUMNS.index("true_z")
COL_TRUE_FRICTION = COLUMNS.index("true_friction")
COL_MODE = COLUMNS.index("mode")

#: kernel status codes
OK, DIVERGED = 0, 1

#: the spool's propagator, (decay, cosine, sine), of a substep and of half of one; both None
#: with the instant valve
SpoolFactors = tuple[tuple[float, float, float], tuple[float, float, float]] | tuple[None, None]


def spool_factors(plant: PlantVector, control_period: float, substeps: int) -> SpoolFactors:
    """The closed loop's ``spool_full`` and ``spool_half`` for the plant vector ``plant``,
    ``substeps`` RK4 steps per ``control_period`` [s]: (None, None) with the instant valve, else
    the spool's propagators of a substep and of half of one
    (:func:`lugretool.model.valve.spool_propagator`)."""
    if not plant.spool_omega > 0.0:
        return None, None
    h = control_period / substeps
    return (
        spool_propagator(h, plant.spool_omega, plant.spool_damping),
        spool_propagator(0.5 * h, plant.spool_omega, plant.spool_damping),
    )


@jit
def _quantize(value, step):
    if step > 0.0:  # np.rint: np.round's rounding (half to even), without its decimals to compile
        return step * np.rint(value / step)
    return value


@jit
def _finite_state(state, plant):
    for i in range(PLANT_STATE_SIZE):
        if not np.isfinite(state[i]):
            return False
    upper = 2.0 * plant.supply_pressure
    return 0.0 <= state[P1] <= upper and 0.0 <= state[P2] <= upper


@jit  # not inlined: compiled beside the plant's step, before the closed loop's own compile
def _true_friction(plant, velocity, z):
    """The bench's true friction force at ``velocity`` [m/s] and bristle deflection ``z`` [m]
    (:func:`lugretool.sim.plant.friction_force`). [N]"""
    force, _ = friction_force(plant, velocity, z)
    return force


@jit
def velocity_loop_command(
    plant,
    velocity_ctrl,
    max_flow,
    pressure_cubics,
    command_cubics,
    pi_gains,
    position,
    velocity,
    acceleration,
    pressure_1,
    pressure_2,
    velocity_ref,
    integral,
):
    """Velocity PI loop of the static-map experiment, through the paper's pressure law (22).

    The force demand is ``-kp (v - v_ref) - ki int(v - v_ref)``: the mechanical law (21) with
    lambda = 0, KD = kp and the integral in place of the friction estimate. ``velocity_ctrl``
    is the controller vector with those gains.
    """
    error_rate = velocity - velocity_ref
    force = -pi_gains[1] * integral
    force_rate = -pi_gains[1] * error_rate
    demand, _ = pressure_demand(
        plant,
        velocity_ctrl,
        position,
        velocity,
        pressure_1,
        pressure_2,
        error_rate,
        acceleration,
        error_rate,
        acceleration,
        0.0,
        0.0,
        force,
        force_rate,
    )
    return valve_command(plant, max_flow, pressure_cubics, command_cubics, position, pressure_1, pressure_2, demand)


@jit
def closed_loop(
    plant,
    ctrl,
    velocity_ctrl,
    max_flow,
    pressure_cubics,
    command_cubics,
    filter_coefficients,
    kind,
    pi_gains,
    substeps,
    spool_full,
    spool_half,
    position_noise,
    position_resolution,
    pressure_noise,
    pressure_resolution,
    delay,
    times,
    references,
    modes,
    noise,
    plant_state,
    observer_state,
    filter_state,
    loop_state,
    delay_buffer,
    out,
    offset,
):
    """Run the bench loop over ``times`` (n,) and write the records into columns
    ``offset .. offset + n`` of ``out`` (N_COLUMNS, total), one contiguous row per signal of
    ``COLUMNS`` (a C-contiguous array: the writes need no generic strides).

    Parameters
    ----------
    kind : int
        ``CASCADE`` (the paper's controller), ``VELOCITY_PI`` (the static-map experiment, see
        :func:`velocity_loop_command`, gains ``pi_gains`` = (kp [N s/m], ki [N/m])) or
        ``OPEN_LOOP`` (command = references[:, 0], piston blocked) or ``PRESSURE_LOOP``
        (p1 - p2 follows references[:, 0] [Pa] with rate references[:, 1] [Pa/s], piston free;
        ``velocity_ctrl`` gives the pressure gain).
    references : array (n, 4)
        position_ref, velocity_ref, acceleration_ref, jerk_ref at each sample.
        [m], [m/s], [m/s^2], [m/s^3]
    modes : int array (n,)
        Compensation mode per sample; a negative entry means "use the schedule".
    noise : array (n, 3)
        Standard normal draws for position, pressure 1 and pressure 2 noise. [1]
    spool_full, spool_half : None or tuple
        Both ``None`` with the instant valve (``plant.spool_omega == 0``): the kernel then
        compiles without the spool's path (numba drops the branches on a None argument: about
        1.5 s less to compile). Else :func:`lugretool.model.valve.spool_propagator` of a substep
        and of half of one (:func:`spool_factors`), handed to the plant's step as they are (two
        arguments, not one pair unpacked here: a branch on a pair that may be None would make
        them optional, and the plant's step would compile for that type too).
    pressure_resolution : float
        ADC quantization step of both pressure channels (0 = none). [Pa]
    delay : int
        Computation delay in control periods: the command applied over period k is the one
        computed at sample k - delay (the valve gets 0 before the first one arrives). The
        ``valve_command`` column records the computed command.
    plant_state, observer_state, filter_state, loop_state : arrays (7,), (4,), (4,), (1,)
        Initial states of plant (``PLANT_STATE``: [m], [m/s], [Pa], [Pa], [m], [-], [1/s]),
        observer (``control.OBSERVER_STATE``), differentiator and velocity-loop integrator [m],
        advanced in place (so that a long run can be done in chunks).
    delay_buffer : array (max(delay, 1),)
        Commands in flight, indexed by ``sample % delay`` with ``offset + k`` the sample
        (advanced in place like the states; zeros at the start). [-]

    Returns
    -------
    (status, index) : tuple of int
        ``OK`` and n, or ``DIVERGED`` and the sample at which the plant state left its bounds.
    """
    n = times.shape[0]
    period = ctrl.control_period
    h = period / substeps
    integral = loop_state[0]
    blocked = kind == OPEN_LOOP
    for k in range(n):
        if not _finite_state(plant_state, plant):
            return DIVERGED, k
        # sensors, sampled once per period
        position = _quantize(plant_state[Y] + position_noise * noise[k, 0], position_resolution)
        pressure_1 = _quantize(plant_state[P1] + pressure_noise * noise[k, 1], pressure_resolution)
        pressure_2 = _quantize(plant_state[P2] + pressure_noise * noise[k, 2], pressure_resolution)
        velocity, acceleration = differentiate_step(filter_state, filter_coefficients, position)
        mode = modes[k]
        if mode < 0:
            mode = scheduled_mode(times[k], ctrl.compensation_start, ctrl.adaptation_start)
        out[COL_SIGMA0_HAT, offset + k] = observer_state[SIGMA0_HAT]
        out[COL_SIGMA1_HAT, offset + k] = observer_state[SIGMA1_HAT]
        out[COL_SIGMA2_HAT, offset + k] = observer_state[SIGMA2_HAT]
        out[COL_Z_HAT, offset + k] = observer_state[Z_HAT]
        if kind == CASCADE:
            command, friction_hat, _ = controller_step(
                observer_state,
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
                references[k, 0],
                references[k, 1],
                references[k, 2],
                references[k, 3],
            )
        elif kind == VELOCITY_PI:
            command = velocity_loop_command(
                plant,
                velocity_ctrl,
                max_flow,
                pressure_cubics,
                command_cubics,
                pi_gains,
                position,
                velocity,
                acceleration,
                pressure_1,
                pressure_2,
                references[k, 1],
                integral,
            )
            integral += (velocity - references[k, 1]) * period
            friction_hat = 0.0
        elif kind == PRESSURE_LOOP:
            command = pressure_loop_command(
                plant,
                velocity_ctrl,
                max_flow,
                pressure_cubics,
                command_cubics,
                position,
                velocity,
                pressure_1,
                pressure_2,
                references[k, 0],
                references[k, 1],
            )
            friction_hat = 0.0
        else:
            command = min(max(references[k, 0], -1.0), 1.0)
            friction_hat = 0.0
        true_friction = _true_friction(plant, plant_state[V], plant_state[Z])
        out[COL_POSITION, offset + k] = position
        out[COL_VELOCITY, offset + k] = velocity
        out[COL_ACCELERATION, offset + k] = acceleration
        out[COL_PRESSURE_1, offset + k] = pressure_1
        out[COL_PRESSURE_2, offset + k] = pressure_2
        out[COL_VALVE_COMMAND, offset + k] = command
        out[COL_FRICTION_HAT, offset + k] = friction_hat
        out[COL_TRUE_POSITION, offset + k] = plant_state[Y]
        out[COL_TRUE_VELOCITY, offset + k] = plant_state[V]
        out[COL_TRUE_PRESSURE_1, offset + k] = plant_state[P1]
        out[COL_TRUE_PRESSURE_2, offset + k] = plant_state[P2]
        out[COL_TRUE_Z, offset + k] = plant_state[Z]
        out[COL_TRUE_FRICTION, offset + k] = 0.0 if blocked else true_friction
        out[COL_MODE, offset + k] = mode
        applied = command
        if delay > 0:
            slot = (offset + k) % delay
            applied = delay_buffer[slot]
            delay_buffer[slot] = command
        for _ in range(substeps):
            plant_step(
                plant_state,
                plant,
                max_flow,
                pressure_cubics,
                command_cubics,
                applied,
                blocked,
                h,
                spool_full,
                spool_half,
            )
    loop_state[0] = integral
    if not _finite_state(plant_state, plant):
        return DIVERGED, n
    return OK, n

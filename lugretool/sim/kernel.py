"""Numba kernels of the simulated bench: the plant's right-hand side, RK4, and the whole loop.

The plant state is ``(y, v, p1, p2, z, spool, spool_rate)``: position [m], velocity [m/s],
absolute chamber pressures [Pa], bristle deflection [m], and the servovalve's normalized spool
position [-] and rate [1/s] (constant when the valve is instant, ``spool_omega = 0``). Within a
control period the command is held (zero-order hold) and the plant is advanced by ``substeps``
fixed RK4 steps. End stops at 0 and L are inelastic: a step that crosses one puts the piston on
it with zero velocity.
"""

from __future__ import annotations

import numpy as np

from lugretool._jit import jit
from lugretool.control import (
    SIGMA0_HAT,
    SIGMA1_HAT,
    SIGMA2_HAT,
    Z_HAT,
    controller_step,
    pressure_demand,
    scheduled_mode,
    valve_command,
)
from lugretool.filters import differentiate_step
from lugretool.model.lugre import lugre_force, z_rate
from lugretool.model.pneumatics import chamber_pressure_rates, piston_acceleration
from lugretool.model.valve import chamber_flows, spool_motion, spool_rates, spool_regime
from lugretool.sim.pressure_loop import pressure_loop_command

#: plant state layout, in the order of the state array
PLANT_STATE = ("y", "v", "p1", "p2", "z", "spool", "spool_rate")
Y = PLANT_STATE.index("y")
V = PLANT_STATE.index("v")
P1 = PLANT_STATE.index("p1")
P2 = PLANT_STATE.index("p2")
Z = PLANT_STATE.index("z")
SPOOL = PLANT_STATE.index("spool")
SPOOL_RATE = PLANT_STATE.index("spool_rate")
PLANT_STATE_SIZE = len(PLANT_STATE)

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


@jit(inline=True)
def friction_force(plant, velocity, z):
    """True friction force and bristle rate of the bench's model. [N], [m/s]"""
    rate = z_rate(
        int(plant.friction_model),
        velocity,
        z,
        plant.sigma0,
        plant.coulomb,
        plant.static,
        plant.stribeck_velocity,
        plant.kv,
    )
    return lugre_force(z, rate, velocity, plant.sigma0, plant.sigma1, plant.sigma2), rate


@jit  # not inlined: rk4_step calls it four times, and inlining each copy doubled the cold compile
def plant_rates(plant, max_flow, pressure_cubics, command_cubics, command, blocked, y, v, p1, p2, z, xs, xs_rate):
    """Right-hand side of the plant, eqs. (1)-(3) and (7)-(10), and of the spool
    (:func:`lugretool.model.valve.spool_rates`) when ``plant.spool_omega > 0``. Returns the
    seven rates; with an instant valve the flows follow the command and the spool rates are 0."""
    if plant.spool_omega > 0.0:
        opening = xs
        spool_rate, spool_accel = spool_rates(
            command, xs, xs_rate, plant.spool_omega, plant.spool_damping, plant.spool_rate_limit
        )
    else:
        opening = command
        spool_rate, spool_accel = 0.0, 0.0
    flow_1, flow_2 = chamber_flows(
        opening, p1, p2, max_flow, pressure_cubics, command_cubics, plant.supply_pressure, plant.atmospheric_pressure
    )
    p1_rate, p2_rate = chamber_pressure_rates(
        y,
        v,
        p1,
        p2,
        flow_1,
        flow_2,
        plant.area,
        plant.stroke,
        plant.dead_volume_1,
        plant.dead_volume_2,
        plant.heat_ratio,
        plant.gas_constant,
        plant.temperature,
    )
    if blocked:
        return 0.0, 0.0, p1_rate, p2_rate, 0.0, spool_rate, spool_accel
    friction, bristle_rate = friction_force(plant, v, z)
    accel = piston_acceleration(p1, p2, friction, plant.area, plant.mass)
    # resting on an end stop with the net force pushing into it: the stop holds the piston
    if (y <= 0.0 and v <= 0.0 and accel < 0.0) or (y >= plant.stroke and v >= 0.0 and accel > 0.0):
        accel = 0.0 if v == 0.0 else accel
    return v, accel, p1_rate, p2_rate, bristle_rate, spool_rate, spool_accel


@jit
def rk4_step(state, plant, max_flow, pressure_cubics, command_cubics, command, blocked, h, xs_mid, xs_end, xr_end):
    """Advance the plant ``state`` (7,) in place by one RK4 step of length ``h`` [s].

    With spool dynamics the spool is not integrated here: its exact motion
    (:func:`lugretool.model.valve.spool_motion`) gives the opening at the stages, ``xs_mid``
    at h/2 and ``xs_end`` at h, and the spool state at the end (``xs_end``, ``xr_end``); so the
    flows are a known function of time, which RK4 integrates to its full order."""
    y, v, p1, p2, z = state[Y], state[V], state[P1], state[P2], state[Z]
    xs, xr = state[SPOOL], state[SPOOL_RATE]
    # stages unpacked by hand: indexing tuples in a loop is slow in numba
    a1, b1, c1, d1, e1, f1, g1 = plant_rates(
        plant, max_flow, pressure_cubics, command_cubics, command, blocked, y, v, p1, p2, z, xs, xr
    )
    hh = 0.5 * h
    a2, b2, c2, d2, e2, f2, g2 = plant_rates(
        plant,
        max_flow,
        pressure_cubics,
        command_cubics,
        command,
        blocked,
        y + hh * a1,
        v + hh * b1,
        p1 + hh * c1,
        p2 + hh * d1,
        z + hh * e1,
        xs_mid,
        xr,
    )
    a3, b3, c3, d3, e3, f3, g3 = plant_rates(
        plant,
        max_flow,
        pressure_cubics,
        command_cubics,
        command,
        blocked,
        y + hh * a2,
        v + hh * b2,
        p1 + hh * c2,
        p2 + hh * d2,
        z + hh * e2,
        xs_mid,
        xr,
    )
    a4, b4, c4, d4, e4, f4, g4 = plant_rates(
        plant,
        max_flow,
        pressure_cubics,
        command_cubics,
        command,
        blocked,
        y + h * a3,
        v + h * b3,
        p1 + h * c3,
        p2 + h * d3,
        z + h * e3,
        xs_end,
        xr,
    )
    sixth = h / 6.0
    y += sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    v += sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    state[P1] = p1 + sixth * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
    state[P2] = p2 + sixth * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
    state[Z] = z + sixth * (e1 + 2.0 * e2 + 2.0 * e3 + e4)
    if plant.spool_omega > 0.0:
        state[SPOOL] = xs_end
        state[SPOOL_RATE] = xr_end
    # inelastic end stops
    if y < 0.0:
        y = 0.0
        v = max(v, 0.0)
    elif y > plant.stroke:
        y = plant.stroke
        v = min(v, 0.0)
    state[Y] = y
    state[V] = v


#: crossings of the spool's kinks located within one substep, at most (more are stepped over)
MAX_SPOOL_EVENTS = 4
#: bisections that locate a crossing: to 2**-30 of the substep (about 5e-13 s at 0.5 ms)
SPOOL_BISECTIONS = 30


@jit
def plant_step(state, plant, max_flow, pressure_cubics, command_cubics, command, blocked, h):
    """Advance the plant ``state`` (7,) by ``h`` [s]: one RK4 step, or, with spool dynamics,
    RK4 steps that end where the spool crosses a kink of the flows or of its rate limit
    (:func:`lugretool.model.valve.spool_regime`), with the spool's exact motion in the stages.
    Fixed-step RK4 across such a kink is only second order (tens of um off the reference at 2
    substeps); stepping to it keeps the order. The crossing is found by bisection on the
    spool's motion alone, which needs no flows."""
    if plant.spool_omega <= 0.0:
        rk4_step(state, plant, max_flow, pressure_cubics, command_cubics, command, blocked, h, 0.0, 0.0, 0.0)
        return
    wn, zeta, limit = plant.spool_omega, plant.spool_damping, plant.spool_rate_limit
    remaining = h
    for event in range(MAX_SPOOL_EVENTS + 1):
        xs, xr = state[SPOOL], state[SPOOL_RATE]
        start = spool_regime(command, xs, xr, wn, zeta, limit, command_cubics)
        step = remaining
        xs_end, xr_end = spool_motion(command, xs, xr, step, wn, zeta, limit)
        if event < MAX_SPOOL_EVENTS and spool_regime(command, xs_end, xr_end, wn, zeta, limit, command_cubics) != start:
            lo = 0.0
            for _ in range(SPOOL_BISECTIONS):
                mid = 0.5 * (lo + step)
                xs_mid, xr_mid = spool_motion(command, xs, xr, mid, wn, zeta, limit)
                if spool_regime(command, xs_mid, xr_mid, wn, zeta, limit, command_cubics) == start:
                    lo = mid
                else:
                    step = mid
            # to just past the crossing: the flows are continuous there, so the ps beyond cost nothing
            xs_end, xr_end = spool_motion(command, xs, xr, step, wn, zeta, limit)
        xs_mid, _ = spool_motion(command, xs, xr, 0.5 * step, wn, zeta, limit)
        rk4_step(
            state, plant, max_flow, pressure_cubics, command_cubics, command, blocked, step, xs_mid, xs_end, xr_end
        )
        remaining -= step
        if remaining <= 0.0:
            return


@jit
def _quantize(value, step):
    if step > 0.0:
        return step * np.round(value / step)
    return value


@jit
def _finite_state(state, plant):
    for i in range(PLANT_STATE_SIZE):
        if not np.isfinite(state[i]):
            return False
    upper = 2.0 * plant.supply_pressure
    return 0.0 <= state[P1] <= upper and 0.0 <= state[P2] <= upper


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
        true_friction, _ = friction_force(plant, plant_state[V], plant_state[Z])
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
            plant_step(plant_state, plant, max_flow, pressure_cubics, command_cubics, applied, blocked, h)
    loop_state[0] = integral
    if not _finite_state(plant_state, plant):
        return DIVERGED, n
    return OK, n

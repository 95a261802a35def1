"""The simulated plant: its right-hand side and its step over part of a control period.

The plant state is ``(y, v, p1, p2, z, spool, spool_rate)``: position [m], velocity [m/s],
absolute chamber pressures [Pa], bristle deflection [m], and the servovalve's normalized spool
position [-] and rate [1/s] (constant when the valve is instant, ``spool_omega = 0``). A step is
fixed-step RK4, cut where the spool crosses a kink or the piston reverses (:func:`plant_step`).
End stops at 0 and L are inelastic: a step that crosses one puts the piston on it with zero
velocity.
"""

from __future__ import annotations

from lugretool._jit import jit
from lugretool.model.lugre import lugre_force, z_rate
from lugretool.model.pneumatics import chamber_pressure_rates, piston_acceleration
from lugretool.model.valve import (
    chamber_flows,
    spool_advance,
    spool_motion,
    spool_propagator,
    spool_rates,
    spool_regime,
)
from lugretool.sim.rk4 import rk4_sum_update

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


@jit(inline=True)
def pressure_rates(plant, max_flow, pressure_cubics, command_cubics, opening, position, velocity, p1, p2):
    """Chamber pressure rates for a valve opening: the flows (A.1)-(A.3) into the chambers'
    energy balance (2)-(3). [Pa/s]"""
    flow_1, flow_2 = chamber_flows(
        opening, p1, p2, max_flow, pressure_cubics, command_cubics, plant.supply_pressure, plant.atmospheric_pressure
    )
    return chamber_pressure_rates(
        position,
        velocity,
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


@jit  # not inlined: inlined into rk4_step (even at its one call site) its compile took 3x longer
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
    p1_rate, p2_rate = pressure_rates(plant, max_flow, pressure_cubics, command_cubics, opening, y, v, p1, p2)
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
    # one call site of plant_rates, not four: the stages are a loop (each call site compiles
    # its own copy of the call). The first stage is at the state itself; stage k > 1 is at the
    # state plus c_k times the rates of stage k - 1 (c = h/2, h/2, h), at the opening ``xo``,
    # and adds its rates, weighted 2, 2, 1, to the sums, which are then the rk4_update's
    # k1 + 2 k2 + 2 k3 + k4, summed in the same order
    a, b, c, d, e, _, _ = plant_rates(
        plant, max_flow, pressure_cubics, command_cubics, command, blocked, y, v, p1, p2, z, xs, xr
    )
    sa, sb, sc, sd, se = a, b, c, d, e
    hh = 0.5 * h
    for stage in range(3):
        step, xo, weight = (hh, xs_mid, 2.0) if stage < 2 else (h, xs_end, 1.0)
        a, b, c, d, e, _, _ = plant_rates(
            plant,
            max_flow,
            pressure_cubics,
            command_cubics,
            command,
            blocked,
            y + step * a,
            v + step * b,
            p1 + step * c,
            p2 + step * d,
            z + step * e,
            xo,
            xr,
        )
        sa += weight * a
        sb += weight * b
        sc += weight * c
        sd += weight * d
        se += weight * e
    y = rk4_sum_update(y, h, sa)
    v = rk4_sum_update(v, h, sb)
    state[P1] = rk4_sum_update(p1, h, sc)
    state[P2] = rk4_sum_update(p2, h, sd)
    state[Z] = rk4_sum_update(z, h, se)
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


#: kinks crossed within one substep that the step is cut at, at most (more are stepped over)
MAX_STEP_EVENTS = 4
#: bisections that locate a crossing: to 2**-30 of the substep (about 5e-13 s at 0.5 ms)
SPOOL_BISECTIONS = 30
#: a velocity swing across a step smaller than this crosses the friction's kink at v = 0 at no
#: cost worth a search: the kink's effect on the step scales with the swing. [m/s]
REVERSAL_SWING = 1e-9
#: Illinois iterations that locate a reversal, at most, and the bracket, relative to the piece,
#: at which they stop
REVERSAL_ITERATIONS = 24
REVERSAL_WIDTH = 1e-9


@jit
def _spool_kink(command, xs, xr, h, propagator, wn, zeta, limit, command_cubics):
    """The part of ``h`` [s] before the spool, from position ``xs`` [-] and rate ``xr`` [1/s],
    crosses a kink of :func:`lugretool.model.valve.spool_regime` (all of ``h`` if it crosses
    none), found by bisection on the spool's motion alone, which needs no flows, to just past
    the crossing; and the spool's position [-] and rate [1/s] at its end. ``propagator`` is
    :func:`lugretool.model.valve.spool_propagator` of ``h``. Scalars, not the plant record: it
    is called every substep, and passing the record costs more than the search."""
    start = spool_regime(command, xs, xr, wn, zeta, limit, command_cubics)
    xs_end, xr_end = spool_advance(command, xs, xr, h, propagator, wn, zeta, limit)
    if spool_regime(command, xs_end, xr_end, wn, zeta, limit, command_cubics) == start:
        return h, xs_end, xr_end
    lo, hi = 0.0, h
    for _ in range(SPOOL_BISECTIONS):
        mid = 0.5 * (lo + hi)
        xs_mid, xr_mid = spool_motion(command, xs, xr, mid, wn, zeta, limit)
        if spool_regime(command, xs_mid, xr_mid, wn, zeta, limit, command_cubics) == start:
            lo = mid
        else:  # the flows are continuous at the crossing: the ps beyond cost nothing
            hi, xs_end, xr_end = mid, xs_mid, xr_mid
    return hi, xs_end, xr_end


@jit(inline=True)
def _illinois(trial, v_trial, lo, v_lo, hi, v_hi, kept):
    """One update of the Illinois method's bracket ``[lo, hi]`` of a reversal (``v_lo`` and
    ``v_hi`` of opposite signs) by the velocity ``v_trial`` at ``trial``: regula falsi that halves
    the value of an end kept twice in a row (``kept``: 1 when ``lo`` moved last, -1 ``hi``)."""
    if v_trial * v_lo > 0.0:
        return trial, v_trial, hi, 0.5 * v_hi if kept == 1 else v_hi, 1
    return lo, 0.5 * v_lo if kept == -1 else v_lo, trial, v_trial, -1


@jit
def plant_step(state, plant, max_flow, pressure_cubics, command_cubics, command, blocked, h, full, half):
    """Advance the plant ``state`` (7,) by ``h`` [s]: RK4 steps that end at each kink the step
    would cross, up to :data:`MAX_STEP_EVENTS` of them.

    Fixed-step RK4 across a kink of the right-hand side is only second order (0.5 mm off the
    reference over 1 s at 2 substeps with a rate-limited spool; with the instant valve, 3x instead
    of 16x less error per halved step); stepping to it keeps the order. Two kinds are located:

    - the spool crossing a kink of the flows or of its rate limit
      (:func:`lugretool.model.valve.spool_regime`), by bisection on the spool's exact motion;
    - the piston reversing: the bristle rate (8) of the original LuGre model has ``|v|``, so it
      kinks at v = 0. A step whose velocity changes sign is redone to the reversal, found by the
      Illinois method (:func:`_illinois`).

    ``full`` and ``half`` are :func:`lugretool.model.valve.spool_propagator` of ``h`` and
    ``h / 2``: the simulator's step is fixed, so it computes them once (any values with the
    instant valve). ``None`` for both says the valve is instant: numba then drops the spool's
    branches when it compiles the step (``full is not None`` is known from the type), a third
    less to compile, the same arithmetic.
    """
    remaining = h
    wn, zeta, limit = plant.spool_omega, plant.spool_damping, plant.spool_rate_limit
    for event in range(MAX_STEP_EVENTS + 1):
        step = remaining
        y, v, p1, p2, z = state[Y], state[V], state[P1], state[P2], state[Z]
        xs, xr = state[SPOOL], state[SPOOL_RATE]
        xs_mid = xs_end = xr_end = 0.0
        if full is not None and wn > 0.0:
            whole = event == 0  # the whole substep, whose spool factors are given
            if event < MAX_STEP_EVENTS:
                step, xs_end, xr_end = _spool_kink(
                    command,
                    xs,
                    xr,
                    step,
                    full if whole else spool_propagator(step, wn, zeta),
                    wn,
                    zeta,
                    limit,
                    command_cubics,
                )
            else:
                xs_end, xr_end = spool_motion(command, xs, xr, step, wn, zeta, limit)
            if whole and step == h:
                xs_mid, _ = spool_advance(command, xs, xr, 0.5 * step, half, wn, zeta, limit)
            else:
                xs_mid, _ = spool_motion(command, xs, xr, 0.5 * step, wn, zeta, limit)
        # one call site of rk4_step (a second one made the instant valve's step 4 % slower): the
        # first pass takes the whole piece; if the velocity changed sign, the next passes redo it
        # shorter, by the Illinois method on the velocity at the end of the piece as a function
        # of its length, until the bracket is 1e-9 of the piece; the last ends beyond the reversal
        trial, lo, v_lo, hi, v_hi, kept, searching, last = step, 0.0, v, step, v, 0, False, False
        for attempt in range(REVERSAL_ITERATIONS + 2):
            if attempt > 0:
                state[Y], state[V], state[P1], state[P2], state[Z] = y, v, p1, p2, z
                state[SPOOL], state[SPOOL_RATE] = xs, xr
                if full is not None and wn > 0.0:
                    xs_mid, _ = spool_motion(command, xs, xr, 0.5 * trial, wn, zeta, limit)
                    xs_end, xr_end = spool_motion(command, xs, xr, trial, wn, zeta, limit)
            rk4_step(
                state, plant, max_flow, pressure_cubics, command_cubics, command, blocked, trial, xs_mid, xs_end, xr_end
            )
            if last:
                break
            v_trial = state[V]
            if not searching:
                if event == MAX_STEP_EVENTS or v * v_trial >= 0.0 or abs(v_trial - v) <= REVERSAL_SWING:
                    break
                searching, v_hi = True, v_trial
            else:
                lo, v_lo, hi, v_hi, kept = _illinois(trial, v_trial, lo, v_lo, hi, v_hi, kept)
            if hi - lo <= REVERSAL_WIDTH * step or v_hi == 0.0 or attempt == REVERSAL_ITERATIONS:
                if trial == hi:  # the state is there, beyond the reversal
                    break
                trial, last = hi, True
            else:
                trial = (lo * v_hi - hi * v_lo) / (v_hi - v_lo)
        step = trial
        remaining -= step
        if remaining <= 0.0:
            return

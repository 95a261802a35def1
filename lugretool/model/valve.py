"""Servovalve mass flows (docs/model.md section 2, the paper's Appendix A) and their inversion.

A proportional 5/3 servovalve with normalized command ``ub`` in [-1, 1]: ``ub > 0`` fills
chamber 1 and exhausts chamber 2, ``ub < 0`` the reverse. Each of the four processes has

    qm = qmax * fp(pb) * max(fu(|ub|), 0)            (A.1)-(A.3)

with ``pb = (p - P0) / (Ps - P0)`` clipped to [0, 1] and fp, fu cubics. ``fu`` is negative near
zero (spool overlap), which is the dead zone. A fill stops once the chamber reaches supply
pressure and an exhaust once it reaches atmosphere: the cubics do not vanish there on their own.

Coefficient arrays have shape (4, 4): one row per process in the order of ``PROCESSES``, the
coefficients of x^3, x^2, x, 1 in each row. ``max_flow`` has shape (4,). [kg/s]
"""

from __future__ import annotations

import numpy as np

from lugretool._jit import jit

#: process order of every coefficient array
PROCESSES = ("fill_1", "exhaust_1", "fill_2", "exhaust_2")
FILL_1, EXHAUST_1, FILL_2, EXHAUST_2 = 0, 1, 2, 3


@jit(inline=True)
def cubic(coefficients, x):
    """Evaluate c[0] x^3 + c[1] x^2 + c[2] x + c[3] (Horner)."""
    return ((coefficients[0] * x + coefficients[1]) * x + coefficients[2]) * x + coefficients[3]


def cubic_values(coefficients, x) -> np.ndarray:
    """:func:`cubic` (coefficients of x^3, x^2, x, 1) over an array ``x``.

    The plain Python version of :func:`cubic` evaluated on the whole array by numpy: the same
    operations in the same order as the compiled one, so the same bits, without loading (or,
    on a first run, compiling) a kernel for what numpy does in microseconds.
    """
    c = np.ascontiguousarray(coefficients, dtype=np.float64)
    values = np.ascontiguousarray(np.atleast_1d(x), dtype=np.float64).ravel()
    out = np.asarray(getattr(cubic, "py_func", cubic)(c, values), dtype=np.float64)  # no py_func without the JIT
    return out.reshape(np.shape(x))


@jit(inline=True)
def cubic_row(coefficients, row, x):
    """:func:`cubic` of row ``row`` of a (4, 4) coefficient array (no row view is made)."""
    return ((coefficients[row, 0] * x + coefficients[row, 1]) * x + coefficients[row, 2]) * x + coefficients[row, 3]


@jit(inline=True)
def cubic_row_slope(coefficients, row, x):
    """Derivative of :func:`cubic_row` with respect to x: 3 c0 x^2 + 2 c1 x + c2 of row ``row``."""
    return (3.0 * coefficients[row, 0] * x + 2.0 * coefficients[row, 1]) * x + coefficients[row, 2]


@jit(inline=True)
def normalized_pressure(pressure, supply_pressure, atmospheric_pressure):
    """pb = (p - P0) / (Ps - P0), clipped to [0, 1]. [-]"""
    pb = (pressure - atmospheric_pressure) / (supply_pressure - atmospheric_pressure)
    return min(max(pb, 0.0), 1.0)


@jit  # not inlined: the flow inversion calls it twice, and each inlined copy cost 0.1 s of compile
def pressure_factor(process, pressure, pressure_coefficients, supply_pressure, atmospheric_pressure):
    """fp(pb) of one process, zero once its source is exhausted. [-]

    Fill processes (0, 2) stop at ``p >= Ps``, exhaust processes (1, 3) at ``p <= P0``.
    A negative polynomial value is clipped to zero (flow never reverses inside a process).
    """
    is_fill = process == FILL_1 or process == FILL_2
    if is_fill and pressure >= supply_pressure:
        return 0.0
    if (not is_fill) and pressure <= atmospheric_pressure:
        return 0.0
    pb = normalized_pressure(pressure, supply_pressure, atmospheric_pressure)
    return max(cubic_row(pressure_coefficients, process, pb), 0.0)


@jit(inline=True)
def command_factor(process, command_magnitude, command_coefficients):
    """max(fu(|ub|), 0) of one process: the dead zone of the spool overlap. [-]"""
    return max(cubic_row(command_coefficients, process, command_magnitude), 0.0)


@jit  # not inlined: chamber_flows calls it twice, and each inlined copy cost 0.2 s of compile
def process_flow(
    process,
    pressure,
    command_magnitude,
    max_flow,
    pressure_coefficients,
    command_coefficients,
    supply_pressure,
    atmospheric_pressure,
):
    """Flow magnitude of one process, qm = qmax fp(pb) max(fu(|ub|), 0), eq. (A.1). [kg/s]

    Parameters
    ----------
    process : int
        Index into :data:`PROCESSES`.
    pressure : float
        Absolute pressure of the chamber the process fills or exhausts. [Pa]
    command_magnitude : float
        |ub|. [-]
    max_flow : array (4,)
        Largest mass flow of each process. [kg/s]
    pressure_coefficients, command_coefficients : array (4, 4)
        Cubics fp and fu of each process (normalized pressure and command). [1]
    supply_pressure, atmospheric_pressure : float
        Ps and P0, absolute. [Pa]
    """
    return (
        max_flow[process]
        * pressure_factor(process, pressure, pressure_coefficients, supply_pressure, atmospheric_pressure)
        * command_factor(process, command_magnitude, command_coefficients)
    )


@jit(inline=True)
def chamber_flows(
    command,
    pressure_1,
    pressure_2,
    max_flow,
    pressure_coefficients,
    command_coefficients,
    supply_pressure,
    atmospheric_pressure,
):
    """Mass flows into chambers 1 and 2 for a normalized command, eqs. (A.1)-(A.3). [kg/s]

    Parameters
    ----------
    command : float
        Normalized valve command ub, clipped to [-1, 1]. [-]
    pressure_1, pressure_2 : float
        Absolute chamber pressures. [Pa]
    max_flow : array (4,)
        Largest mass flow of each process. [kg/s]
    pressure_coefficients, command_coefficients : array (4, 4)
        Cubics fp and fu of each process (normalized pressure and command). [1]
    supply_pressure, atmospheric_pressure : float
        Ps and P0, absolute. [Pa]

    Returns
    -------
    (qm1, qm2) : tuple of float
        Signed mass flows, positive into the chamber. [kg/s]
    """
    ub = min(max(command, -1.0), 1.0)
    if ub == 0.0:
        return 0.0, 0.0
    # ub > 0 fills chamber 1 and exhausts chamber 2, ub < 0 the reverse; two process_flow call
    # sites, not four: each is inlined, and the compile time grows with every copy
    if ub > 0.0:
        process_1, process_2, sign = FILL_1, EXHAUST_2, 1.0
    else:
        process_1, process_2, sign = EXHAUST_1, FILL_2, -1.0
    magnitude = abs(ub)
    q1 = process_flow(
        process_1,
        pressure_1,
        magnitude,
        max_flow,
        pressure_coefficients,
        command_coefficients,
        supply_pressure,
        atmospheric_pressure,
    )
    q2 = process_flow(
        process_2,
        pressure_2,
        magnitude,
        max_flow,
        pressure_coefficients,
        command_coefficients,
        supply_pressure,
        atmospheric_pressure,
    )
    return sign * q1, -sign * q2


@jit  # not inlined: command_for_demand calls it at three places, each inlined copy cost 0.3 s of compile
def _paired_flow_sum(x, weight_a, process_a, weight_b, process_b, command_coefficients):
    """a max(fuA(x), 0) + b max(fuB(x), 0) and its slope in x."""
    fa = cubic_row(command_coefficients, process_a, x)
    fb = cubic_row(command_coefficients, process_b, x)
    value = 0.0
    slope = 0.0
    if fa > 0.0:
        value += weight_a * fa
        slope += weight_a * cubic_row_slope(command_coefficients, process_a, x)
    if fb > 0.0:
        value += weight_b * fb
        slope += weight_b * cubic_row_slope(command_coefficients, process_b, x)
    return value, slope


@jit  # called once per control period: a plain call costs nothing, inlining cost a second of compile
def command_for_demand(
    demand,
    pressure_1,
    pressure_2,
    volume_1,
    volume_2,
    max_flow,
    pressure_coefficients,
    command_coefficients,
    supply_pressure,
    atmospheric_pressure,
):
    """Invert the flow model: the command ub in [-1, 1] that delivers a pressure-loop demand.

    The demand is ``uh* / (r R T)`` [kg/(s m^3)], i.e. the wanted ``qm1/V1 - qm2/V2``. Its sign
    picks the process pair; then ``a fuA(ub) + b fuB(ub) = |demand|`` with
    ``a = qmaxA fpA / V1`` and ``b = qmaxB fpB / V2`` is solved for ub in [0, 1] by a
    safeguarded Newton iteration on the bracket (the dead-zone clipped sum is continuous and,
    for identified cubics with one real root in [0, 1], increasing). A demand beyond what
    ``ub = 1`` delivers saturates at 1; a demand inside the dead zone gives 0; a non-finite
    demand other than +-inf gives 0.

    Returns
    -------
    float
        Normalized command in [-1, 1]. [-]
    """
    if not (demand == demand) or demand == 0.0:
        return 0.0
    if demand > 0.0:
        direction = 1.0
        process_a, process_b = FILL_1, EXHAUST_2
    else:
        direction = -1.0
        process_a, process_b = EXHAUST_1, FILL_2
    target = abs(demand)
    weight_a = (
        max_flow[process_a]
        * pressure_factor(process_a, pressure_1, pressure_coefficients, supply_pressure, atmospheric_pressure)
        / volume_1
    )
    weight_b = (
        max_flow[process_b]
        * pressure_factor(process_b, pressure_2, pressure_coefficients, supply_pressure, atmospheric_pressure)
        / volume_2
    )
    full, _ = _paired_flow_sum(1.0, weight_a, process_a, weight_b, process_b, command_coefficients)
    if not (target < full):
        return direction
    low, high = 0.0, 1.0
    zero, _ = _paired_flow_sum(0.0, weight_a, process_a, weight_b, process_b, command_coefficients)
    if zero >= target:
        return 0.0
    x = 0.5
    for _ in range(200):
        value, slope = _paired_flow_sum(x, weight_a, process_a, weight_b, process_b, command_coefficients)
        residual = value - target
        if residual > 0.0:
            high = x
        else:
            low = x
        if abs(residual) <= 1e-14 * target or high - low <= 1e-16:
            break
        # Newton step if it stays inside the bracket, else bisect
        step_ok = slope > 0.0
        candidate = x - residual / slope if step_ok else 0.5 * (low + high)
        if not (low < candidate < high):
            candidate = 0.5 * (low + high)
        elif abs(candidate - x) <= 1e-15:
            # converged to rounding: further Newton steps only shuffle the last bits
            x = candidate
            break
        x = candidate
    return direction * x


@jit(inline=True)
def spool_rates(command, spool_position, spool_velocity, natural_frequency, damping_ratio, rate_limit):
    """Second-order spool driven by the command: the flows follow the spool position.

    xs'' = wn^2 (ub - xs) - 2 zeta wn xs', with ub clipped to [-1, 1] and the spool speed held
    to ``|xs'| <= rate_limit``: at the limit, an acceleration that would exceed it is zero.

    Parameters
    ----------
    command : float
        Normalized valve command ub. [-]
    spool_position, spool_velocity : float
        Normalized spool position xs [-] (the value the flows of eqs. (A.1)-(A.3) take in place
        of ub) and its rate. [1/s]
    natural_frequency : float
        wn. [rad/s]
    damping_ratio : float
        zeta. [1]
    rate_limit : float
        Largest spool speed (inf = none). [1/s]

    Returns
    -------
    (xs', xs'') : tuple of float
        [1/s], [1/s^2]
    """
    accel, held = spool_acceleration(
        command, spool_position, spool_velocity, natural_frequency, damping_ratio, rate_limit
    )
    return min(max(spool_velocity, -rate_limit), rate_limit), 0.0 if held else accel


@jit(inline=True)
def spool_acceleration(command, spool_position, spool_velocity, natural_frequency, damping_ratio, rate_limit):
    """The spool's equation off the rate limit, and whether the limit holds it.

    xs'' = wn^2 (ub - xs) - 2 zeta wn xs' with ub clipped to [-1, 1]; the limit holds the spool
    while ``|xs'|`` is at ``rate_limit`` and that acceleration pushes beyond it.

    Parameters
    ----------
    command : float
        Normalized valve command ub. [-]
    spool_position, spool_velocity : float
        xs [-] and its rate. [1/s]
    natural_frequency, damping_ratio, rate_limit : float
        wn [rad/s], zeta [1] and the largest spool speed [1/s] (inf = none).

    Returns
    -------
    (xs'', held) : tuple of float and bool
        [1/s^2]; True when the rate limit holds the spool (its acceleration is then zero).
    """
    ub = min(max(command, -1.0), 1.0)
    accel = natural_frequency * (natural_frequency * (ub - spool_position) - 2.0 * damping_ratio * spool_velocity)
    held = (spool_velocity >= rate_limit and accel > 0.0) or (spool_velocity <= -rate_limit and accel < 0.0)
    return accel, held


@jit  # not inlined: the simulator's step calls it at three places
def spool_regime(
    command, spool_position, spool_velocity, natural_frequency, damping_ratio, rate_limit, command_coefficients
):
    """Which smooth piece of the flows and of the spool's own equation a spool state is on.

    The flows of eqs. (A.1)-(A.3) with the opening ``xs`` in place of ub have kinks in xs: the
    sign of xs (which processes run), the dead-zone edge of each running process (where
    ``fu(|xs|)`` turns positive), and ``|xs| = 1`` (the opening is clipped); the spool's rate
    limit (:func:`spool_rates`) switches its acceleration off and on. A fixed step that
    crosses one of them loses its order, so the simulator finds the crossing and steps to it.

    Parameters
    ----------
    command : float
        Normalized valve command ub. [-]
    spool_position, spool_velocity : float
        xs [-] and its rate. [1/s]
    natural_frequency, damping_ratio, rate_limit : float
        wn [rad/s], zeta [1] and the largest spool speed [1/s] (inf = none).
    command_coefficients : array (4, 4)
        Cubics fu of each process. [1]

    Returns
    -------
    int
        A code that differs between any two pieces.
    """
    magnitude = min(abs(spool_position), 1.0)
    if spool_position > 0.0:
        code = 1
        first = cubic_row(command_coefficients, FILL_1, magnitude) > 0.0
        second = cubic_row(command_coefficients, EXHAUST_2, magnitude) > 0.0
    elif spool_position < 0.0:
        code = 2
        first = cubic_row(command_coefficients, EXHAUST_1, magnitude) > 0.0
        second = cubic_row(command_coefficients, FILL_2, magnitude) > 0.0
    else:
        code = 0
        first = second = False
    if first:
        code += 3
    if second:
        code += 6
    if abs(spool_position) >= 1.0:
        code += 12
    _, held = spool_acceleration(command, spool_position, spool_velocity, natural_frequency, damping_ratio, rate_limit)
    if held:
        code += 24
    return code


@jit  # not inlined: compiled once for its four callers in the simulator (LLVM inlines it)
def spool_propagator(duration, natural_frequency, damping_ratio):
    """The factors of the spool's free motion over ``duration`` [s] (:func:`spool_advance`):
    exp(-zeta wn t), and the cosine and the sine over wd of the damped frequency wd t (zeta < 1),
    1 and t (zeta = 1), or their hyperbolic forms (zeta > 1). They depend on the duration alone,
    so a simulator with a fixed step computes them once.

    Parameters
    ----------
    duration : float
        t. [s]
    natural_frequency, damping_ratio : float
        wn [rad/s] and zeta [1].

    Returns
    -------
    (decay, cosine, sine) : tuple of float
        [1], [1], [s]
    """
    wn, zeta, t = natural_frequency, damping_ratio, duration
    a = zeta * wn
    decay = np.exp(-a * t)
    if zeta < 1.0:
        wd = wn * np.sqrt(1.0 - zeta * zeta)
        return decay, np.cos(wd * t), np.sin(wd * t) / wd
    if zeta > 1.0:
        wd = wn * np.sqrt(zeta * zeta - 1.0)
        return decay, np.cosh(wd * t), np.sinh(wd * t) / wd
    return decay, 1.0, t


@jit
def spool_advance(
    command, spool_position, spool_velocity, duration, propagator, natural_frequency, damping_ratio, rate_limit
):
    """:func:`spool_motion` with the free motion's factors given: ``propagator`` is
    :func:`spool_propagator` of ``duration``.

    Parameters
    ----------
    command : float
        Normalized valve command ub, held. [-]
    spool_position, spool_velocity : float
        xs [-] and its rate at the start. [1/s]
    duration : float
        [s]
    propagator : tuple of float
        (decay [1], cosine [1], sine [s]) of ``duration``.
    natural_frequency, damping_ratio, rate_limit : float
        wn [rad/s], zeta [1] and the largest spool speed [1/s] (inf = none).

    Returns
    -------
    (xs, xs') : tuple of float
        [-], [1/s]; the rate kept within the limit.
    """
    ub = min(max(command, -1.0), 1.0)
    wn = natural_frequency
    _, held = spool_acceleration(command, spool_position, spool_velocity, wn, damping_ratio, rate_limit)
    if held:
        speed = rate_limit if spool_velocity > 0.0 else -rate_limit
        return spool_position + speed * duration, speed
    decay, c, s = propagator
    e0, v0 = spool_position - ub, spool_velocity
    a = damping_ratio * wn
    e = decay * (e0 * c + (a * e0 + v0) * s)
    v = decay * (v0 * c - (wn * wn * e0 + a * v0) * s)
    return ub + e, min(max(v, -rate_limit), rate_limit)


@jit  # not inlined: the simulator's step calls it at several places
def spool_motion(command, spool_position, spool_velocity, duration, natural_frequency, damping_ratio, rate_limit):
    """The spool of :func:`spool_rates` after ``duration`` with the command held: the exact
    solution, on one piece of :func:`spool_regime` (the simulator steps to each kink).

    Off the rate limit, e = xs - ub obeys e'' + 2 zeta wn e' + wn^2 e = 0, whose solution is
    exp(-zeta wn t) times cosine and sine (zeta < 1), 1 and t (zeta = 1) or cosh and sinh
    (zeta > 1) of the damped frequency (:func:`spool_propagator`); held at the limit, the spool
    moves at the limit speed.

    Parameters
    ----------
    command : float
        Normalized valve command ub, held. [-]
    spool_position, spool_velocity : float
        xs [-] and its rate at the start. [1/s]
    duration : float
        [s]
    natural_frequency, damping_ratio, rate_limit : float
        wn [rad/s], zeta [1] and the largest spool speed [1/s] (inf = none).

    Returns
    -------
    (xs, xs') : tuple of float
        [-], [1/s]; the rate kept within the limit.
    """
    propagator = spool_propagator(duration, natural_frequency, damping_ratio)
    return spool_advance(
        command, spool_position, spool_velocity, duration, propagator, natural_frequency, damping_ratio, rate_limit
    )

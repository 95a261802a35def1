"""The cascade controller of lugretool.control, term by term: errors (19)-(20), observer (24)
with the estimated friction (23) and its rate, the adaptation laws (25) and their alternatives,
the projection, the schedule, the pressure law (21)-(22) and the valve inversion.

Equation numbers are those of docs/model.md (Sobczyk et al. 2016, Sec. 3). Every expected value
is written out here from the printed equation, independently of lugretool.model, or is a
central difference along a smooth trajectory (the style of tests/model/test_lugre.py).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lugretool import control
from lugretool.control import (
    OBSERVER_STATE,
    SIGMA0_HAT,
    SIGMA1_HAT,
    SIGMA2_HAT,
    Z_HAT,
    Law,
    Mode,
    adaptation_rates,
    controller_step,
    controller_vector,
    initial_observer_state,
    observer_step,
    plant_vector,
    pressure_demand,
    scheduled_mode,
    tracking_errors,
    valve_arrays,
    valve_command,
)
from lugretool.model.valve import chamber_flows
from lugretool.params import ADAPTATION_LAWS, preset

SETUP = preset("sobczyk2016")
PLANT = plant_vector(SETUP.plant)
CTRL = controller_vector(SETUP.controller)
# the paper's nominal friction (docs/model.md section 3) and the assumed adaptation gains
NOMINAL = SETUP.controller.friction  # sigma0 4500 N/m, sigma1 93.1, sigma2 89.9 N s/m


def _ctrl(**changes):
    return CTRL._replace(**changes)


def _five_point(q, h):
    return (q(-2.0 * h) - 8.0 * q(-h) + 8.0 * q(h) - q(2.0 * h)) / (12.0 * h)


def _observer_rate_by_hand(v, z, s, ctrl=CTRL):
    """zhd = S1 v - (S2 / g) zh - mu0 s, eq. (24), with g from the nominal sigma0 (eq. (8))."""
    s0 = 2.0 / math.pi * math.atan(ctrl.kv * v)
    g = (ctrl.coulomb + (ctrl.static - ctrl.coulomb) * math.exp(-((v / ctrl.stribeck_velocity) ** 2))) / (
        ctrl.nominal_sigma0
    )
    return s0 * s0 * v - v * s0 / g * z - ctrl.observer_gain * s


# -------------------------------------------------------------------------------- tables


def test_law_and_mode_codes_follow_their_tables():
    assert [law.name.lower() for law in Law] == list(ADAPTATION_LAWS)
    assert [int(law) for law in Law] == list(range(len(ADAPTATION_LAWS)))
    assert [int(m) for m in Mode] == [0, 1, 2]  # the documented values of the mode signal
    assert OBSERVER_STATE[Z_HAT] == "z_hat" and OBSERVER_STATE[SIGMA2_HAT] == "sigma2_hat"
    state = initial_observer_state(SETUP.controller)
    assert state[Z_HAT] == 0.0
    assert (state[SIGMA0_HAT], state[SIGMA1_HAT], state[SIGMA2_HAT]) == (4500.0, 93.1, 89.9)
    assert CTRL.law == Law.PAPER


def test_schedule_of_the_paper():
    """0 before compensation starts (15 s), 1 with fixed estimates, 2 from 30 s (docs/model.md 4)."""
    assert [scheduled_mode(t, 15.0, 30.0) for t in (0.0, 14.999, 15.0, 29.999, 30.0, 300.0)] == [0, 0, 1, 1, 2, 2]


def test_tracking_errors_by_hand():
    """(19)-(20): e = y - y_ref, ed, edd, s = ed + lambda e, sd = edd + lambda ed."""
    ctrl = _ctrl(sliding_gain=50.0)
    e, ed, edd, s, sd = tracking_errors(ctrl, 0.51, 0.2, -3.0, 0.5, 0.25, -2.0)
    assert (e, ed, edd) == pytest.approx((0.01, -0.05, -1.0), abs=1e-15)
    assert s == pytest.approx(-0.05 + 50.0 * 0.01, abs=1e-14)
    assert sd == pytest.approx(-1.0 + 50.0 * -0.05, abs=1e-13)


# ------------------------------------------------------------------------------ observer (24)

# a sliding and a presliding point: (v [m/s], a [m/s^2], zh [m], s [m/s], sd [m/s^2])
POINTS = ((0.3, -1.2, 0.011, 0.02, -0.4), (0.004, 0.8, 0.0009, -0.003, 0.05), (-0.05, 2.0, -0.01, 0.01, 0.3))


@pytest.mark.parametrize("v, a, zh, s, sd", POINTS)
def test_observer_rate_friction_and_euler_update_by_hand(v, a, zh, s, sd):
    """zhd from (24) with the nominal sigma0 inside g, even when sigma0_hat has moved; fh from
    (23); the state advances by forward Euler over one control period (fixed estimates)."""
    state = np.array([zh, 6000.0, 120.0, 70.0])  # sigma0_hat != nominal 4500 N/m
    start = state.copy()
    friction, _, rate = observer_step(state, CTRL, Mode.FIXED, v, a, s, sd)
    expected_rate = _observer_rate_by_hand(v, zh, s)
    assert rate == pytest.approx(expected_rate, rel=1e-13, abs=1e-16)
    assert friction == pytest.approx(6000.0 * zh + 120.0 * expected_rate + 70.0 * v, rel=1e-13)
    assert state[Z_HAT] == pytest.approx(zh + CTRL.control_period * expected_rate, rel=1e-14)
    np.testing.assert_array_equal(state[1:], start[1:])  # mode 1: estimates fixed


@pytest.mark.parametrize("v, a, zh, s, sd", POINTS)
@pytest.mark.parametrize("rate_terms", [0.0, 1.0])
def test_friction_rate_is_the_derivative_of_the_estimated_friction(v, a, zh, s, sd, rate_terms):
    """fhd against the 5-point central difference of fh(t) (23) along v(t) = v + a t + ...,
    s(t) = s + sd t + ..., zh(t) following its own rate zhd, and, in the adaptive mode with the
    adaptation-rate terms switched on, the estimates following their rates (25).

    Rounding in fh is ~eps M with M the size of its terms, i.e. ~1.5 eps M / h in the difference
    (3e-8 M at h = 1e-6 s); the truncation error h^4/30 |fh^(5)| is far below. The test asks
    1e-6 M. The gains of the adaptive case are raised so that the rate terms (each >= 1e-2 M)
    are far above that.
    """
    ctrl = _ctrl(rate_terms=rate_terms, gamma=1e7, beta=1e5, chi=1e4)
    mode = Mode.ADAPTIVE if rate_terms else Mode.FIXED
    estimates = np.array([6000.0, 120.0, 70.0])
    state0 = np.array([zh, *estimates])
    zh_rate = _observer_rate_by_hand(v, zh, s, ctrl)
    rates = np.array(adaptation_rates(ctrl, zh, zh_rate, v, s, *estimates)) if rate_terms else np.zeros(3)
    w = 7.0  # [1/s] curvature of the trajectories: higher derivatives exist and are O(1)

    def friction_at(t):
        velocity = v + a * math.sin(w * t) / w
        acceleration = a * math.cos(w * t)
        sliding = s + sd * math.sin(w * t) / w
        sliding_rate = sd * math.cos(w * t)
        state = np.array([zh + zh_rate * t + 0.3 * t * t, *(estimates + rates * t)])
        return observer_step(state, ctrl, mode, velocity, acceleration, sliding, sliding_rate)[0]

    _, friction_rate, _ = observer_step(state0.copy(), ctrl, mode, v, a, s, sd)
    magnitude = abs(estimates[0] * zh) + abs(estimates[1] * zh_rate) + abs(estimates[2] * v)
    rate_terms_size = abs(rates[0] * zh) + abs(rates[1] * zh_rate) + abs(rates[2] * v)
    assert rate_terms == 0.0 or rate_terms_size > 1e-2 * magnitude
    approx = _five_point(friction_at, 1e-6)
    assert abs(friction_rate - approx) <= 1e-6 * magnitude, (friction_rate, approx)


def test_rate_terms_matter_only_when_adapting():
    v, a, zh, s, sd = POINTS[0]
    with_terms = _ctrl(rate_terms=1.0)
    state = np.array([zh, 6000.0, 120.0, 70.0])
    fixed = observer_step(state.copy(), with_terms, Mode.FIXED, v, a, s, sd)
    assert fixed == observer_step(state.copy(), CTRL, Mode.FIXED, v, a, s, sd)
    adaptive_on = observer_step(state.copy(), with_terms, Mode.ADAPTIVE, v, a, s, sd)
    adaptive_off = observer_step(state.copy(), CTRL, Mode.ADAPTIVE, v, a, s, sd)
    zh_rate = adaptive_off[2]
    r0, r1, r2 = adaptation_rates(CTRL, zh, zh_rate, v, s, 6000.0, 120.0, 70.0)
    assert adaptive_on[1] - adaptive_off[1] == pytest.approx(r0 * zh + r1 * zh_rate + r2 * v, rel=1e-9)


# ----------------------------------------------------------------------- adaptation laws (25)


def test_paper_law_by_hand():
    """(25): s0h_d = -gamma zh s, s1h_d = -beta zhd s, s2h_d = -chi v s (gamma 1000, beta 20, chi 1)."""
    zh, zhd, v, s = 0.002, 0.05, 0.3, -0.01
    assert (CTRL.gamma, CTRL.beta, CTRL.chi) == (1000.0, 20.0, 1.0)
    rates = adaptation_rates(CTRL, zh, zhd, v, s, 1.0, 2.0, 3.0)
    assert rates == pytest.approx((-1000.0 * zh * s, -20.0 * zhd * s, -1.0 * v * s), rel=1e-15)
    assert adaptation_rates(_ctrl(law=Law.PROJECTION), zh, zhd, v, s, 1.0, 2.0, 3.0) == rates


def test_leakage_law_pulls_toward_the_nominal_values():
    """sigma-modification: each rate gains -leakage_rate (estimate - nominal)."""
    zh, zhd, v, s = 0.002, 0.05, 0.3, -0.01
    ctrl = _ctrl(law=Law.LEAKAGE, leakage_rate=0.5)
    got = adaptation_rates(ctrl, zh, zhd, v, s, 5000.0, 100.0, 80.0)
    paper = adaptation_rates(CTRL, zh, zhd, v, s, 5000.0, 100.0, 80.0)
    shifts = (-0.5 * (5000.0 - 4500.0), -0.5 * (100.0 - 93.1), -0.5 * (80.0 - 89.9))
    assert np.subtract(got, paper) == pytest.approx(shifts, rel=1e-12)
    # with no error left, the estimates relax exponentially to the nominal values
    assert adaptation_rates(ctrl, zh, zhd, v, 0.0, 5000.0, 100.0, 80.0) == pytest.approx(shifts, rel=1e-12)


def test_deadzone_law_stops_adaptation_inside_its_width():
    ctrl = _ctrl(law=Law.DEADZONE, deadzone_width=0.01)
    assert adaptation_rates(ctrl, 0.002, 0.05, 0.3, 0.009, 1.0, 2.0, 3.0) == (0.0, 0.0, 0.0)
    outside = adaptation_rates(ctrl, 0.002, 0.05, 0.3, 0.011, 1.0, 2.0, 3.0)
    assert outside == adaptation_rates(CTRL, 0.002, 0.05, 0.3, 0.011, 1.0, 2.0, 3.0)
    assert outside[0] == pytest.approx(-1000.0 * 0.002 * 0.011, rel=1e-15)


@pytest.mark.parametrize("law", list(Law))
def test_projection_onto_the_bounds(law):
    """The paper's law projects onto the lower bounds only; every other law onto both."""
    ctrl = _ctrl(
        law=law, gamma=1e9, chi=1e6, upper_0=4600.0, upper_1=1e9, upper_2=1e9, leakage_rate=0.0, deadzone_width=0.0
    )
    assert (ctrl.lower_0, ctrl.lower_2) == (0.0, 0.0)  # the paper's bounds: estimates >= 0
    # s0h_d = -gamma zh s = 2e5 N/(m s): one 1 ms period moves sigma0_hat by +200 N/m, past 4600
    state = np.array([0.01, 4500.0, 93.1, 0.0])
    v, s = 0.3, -0.02
    observer_step(state, ctrl, Mode.ADAPTIVE, v, 0.0, s, 0.0)
    assert state[SIGMA0_HAT] == pytest.approx(4700.0 if law == Law.PAPER else 4600.0, rel=1e-12)
    assert state[SIGMA2_HAT] == pytest.approx(6.0, rel=1e-12)  # s2h_d = -chi v s = 6000 N s/m per s
    # with s of the other sign sigma2_hat would fall to -6: it is held at its lower bound 0
    state = np.array([0.01, 4500.0, 93.1, 0.0])
    observer_step(state, ctrl, Mode.ADAPTIVE, v, 0.0, -s, 0.0)
    assert state[SIGMA2_HAT] == 0.0 and state[SIGMA0_HAT] == pytest.approx(4300.0, rel=1e-12)


def test_estimates_move_only_in_the_adaptive_mode():
    v, a, zh, s, sd = POINTS[0]
    start = np.array([zh, 4500.0, 93.1, 89.9])
    for mode in (Mode.NONE, Mode.FIXED):
        state = start.copy()
        observer_step(state, CTRL, mode, v, a, s, sd)
        np.testing.assert_array_equal(state[1:], start[1:])
    state = start.copy()
    _, _, zh_rate = observer_step(state, CTRL, Mode.ADAPTIVE, v, a, s, sd)
    dt = CTRL.control_period
    expected = start[1:] + dt * np.array(adaptation_rates(CTRL, zh, zh_rate, v, s, *start[1:]))
    np.testing.assert_allclose(state[1:], expected, rtol=1e-15)


# --------------------------------------------------------------------------- pressure law (22)


def _motion_term_by_hand(y, v, p1, p2, plant=PLANT):
    """h = -r A v (p1/V1 + p2/V2), V1 = V10 + A y, V2 = V20 + A (L - y), eq. (5)."""
    v1 = plant.dead_volume_1 + plant.area * y
    v2 = plant.dead_volume_2 + plant.area * (plant.stroke - y)
    return -plant.heat_ratio * plant.area * v * (p1 / v1 + p2 / v2)


def test_pressure_law_by_hand():
    """(21): A pDd_ref = -KD s + M (a_ref - lambda ed) + fh; (22): uh* = -h - A s
    - KP (pD - pDd_ref) + d/dt pDd_ref, with d/dt pDd_ref = (-KD sd + M (j_ref - lambda edd) + fhd)/A."""
    y, v, p1, p2 = 0.4, 0.2, 4.1e5, 3.3e5
    ed, edd, s, sd, a_ref, j_ref, fh, fhd = -0.01, 0.3, 0.004, -0.2, -1.5, 6.0, 70.0, -900.0
    ctrl = _ctrl(sliding_gain=90.0, damping_gain=30.0)
    demand, reference = pressure_demand(PLANT, ctrl, y, v, p1, p2, ed, edd, s, sd, a_ref, j_ref, fh, fhd)
    area, mass = 4.19e-4, 3.66  # docs/model.md section 2
    assert (PLANT.area, PLANT.mass) == (area, mass)
    ref = (-30.0 * s + mass * (a_ref - 90.0 * ed) + fh) / area
    ref_rate = (-30.0 * sd + mass * (j_ref - 90.0 * edd) + fhd) / area
    expected = -_motion_term_by_hand(y, v, p1, p2) - area * s - 150.0 * (p1 - p2 - ref) + ref_rate
    assert reference == pytest.approx(ref, rel=1e-13)
    assert demand == pytest.approx(expected, rel=1e-12)


def test_pressure_reference_rate_is_the_derivative_of_the_reference():
    """With KP = 0 and h, A s removed, the demand is d/dt pDd_ref: compare it with the central
    difference of the returned pDd_ref along consistent trajectories of s, ed, a_ref and fh."""
    ctrl = _ctrl(pressure_gain=0.0)
    y, v, p1, p2 = 0.4, 0.0, 4.1e5, 3.3e5  # v = 0: h = 0

    def signals(t):
        ed, edd = 0.02 * math.sin(3.0 * t + 0.4), 0.06 * math.cos(3.0 * t + 0.4)
        s, sd = 0.01 * math.cos(5.0 * t) + 0.003, -0.05 * math.sin(5.0 * t)
        a_ref, j_ref = -1.6 * math.sin(2.0 * t + 1.0), -3.2 * math.cos(2.0 * t + 1.0)
        fh, fhd = 65.0 + 10.0 * math.sin(8.0 * t), 80.0 * math.cos(8.0 * t)
        return ed, edd, s, sd, a_ref, j_ref, fh, fhd

    def reference(t):
        ed, edd, s, sd, a_ref, j_ref, fh, fhd = signals(t)
        return pressure_demand(PLANT, ctrl, y, v, p1, p2, ed, edd, s, sd, a_ref, j_ref, fh, fhd)[1]

    t0 = 0.37
    ed, edd, s, sd, a_ref, j_ref, fh, fhd = signals(t0)
    demand, _ = pressure_demand(PLANT, ctrl, y, v, p1, p2, ed, edd, s, sd, a_ref, j_ref, fh, fhd)
    rate = demand + PLANT.area * s
    approx = _five_point(lambda d: reference(t0 + d), 1e-4)
    assert rate == pytest.approx(approx, rel=1e-7)


def test_valve_command_delivers_the_demand():
    """Round trip through the valve model: the flows (A.1)-(A.3) at the returned command give
    r R T (qm1/V1 - qm2/V2) = uh* (eq. (6)) for a demand the valve can deliver."""
    max_flow, fp, fu = valve_arrays(SETUP.plant.valve)
    y, p1, p2 = 0.45, 4.0e5, 3.0e5
    v1 = PLANT.dead_volume_1 + PLANT.area * y
    v2 = PLANT.dead_volume_2 + PLANT.area * (PLANT.stroke - y)
    rrt = PLANT.heat_ratio * PLANT.gas_constant * PLANT.temperature
    for demand in (-2.0e6, -3.0e5, 4.0e5, 1.5e6):
        command = valve_command(PLANT, max_flow, fp, fu, y, p1, p2, demand)
        assert 0.0 < abs(command) < 1.0
        q1, q2 = chamber_flows(command, p1, p2, max_flow, fp, fu, PLANT.supply_pressure, PLANT.atmospheric_pressure)
        assert rrt * (q1 / v1 - q2 / v2) == pytest.approx(demand, rel=1e-6)
    assert valve_command(PLANT, max_flow, fp, fu, y, p1, p2, 1e12) == 1.0  # saturates


def test_no_compensation_in_mode_zero():
    """Mode 0 runs the observer but applies fh = fhd = 0: the command does not depend on the
    estimates; in mode 1 it does."""
    max_flow, fp, fu = valve_arrays(SETUP.plant.valve)
    # position, velocity, acceleration, p1, p2, and the references of position, velocity,
    # acceleration and jerk: slow, on the reference, with equal pressures (fh ~ 2 N)
    args = (0.4, 0.01, 0.0, 3.5e5, 3.5e5, 0.4, 0.01, 0.0, 0.0)

    def command(mode, estimates):
        state = np.array([0.0, *estimates])
        return controller_step(state, PLANT, CTRL, max_flow, fp, fu, mode, *args)[0]

    assert all(abs(command(m, (4500.0, 93.1, 89.9))) < 1.0 for m in Mode)  # not saturated
    assert command(Mode.NONE, (4500.0, 93.1, 89.9)) == command(Mode.NONE, (9000.0, 10.0, 1.0))
    assert command(Mode.FIXED, (4500.0, 93.1, 89.9)) != command(Mode.FIXED, (9000.0, 10.0, 1.0))


def test_controller_vector_carries_the_law_code():
    for name in ADAPTATION_LAWS:
        c = dataclasses.replace(SETUP.controller, law=name)
        assert controller_vector(c).law == Law[name.upper()] == control.LAW_CODES[name]

"""Chamber dynamics (2)-(6) and piston mechanics (1) of docs/model.md section 1, preset values:
A = 4.19e-4 m^2, L = 1 m, V10 = 1.96e-6 m^3, V20 = 4.91e-6 m^3, M = 3.66 kg, r = 1.4,
R = 286.9 J/(kg K), T = 293.15 K.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from jit_equivalence import assert_jit_matches_python, public_jitted

from lugretool.model import pneumatics
from lugretool.model.pneumatics import (
    chamber_flow_from_pressure,
    chamber_pressure_rates,
    chamber_volumes,
    measured_friction,
    motion_pressure_term,
    piston_acceleration,
    pneumatic_force,
)

A, L, V10, V20, M = 4.19e-4, 1.0, 1.96e-6, 4.91e-6, 3.66
R_HEAT, R_GAS, TEMP = 1.4, 286.9, 293.15
GEOMETRY = (A, L, V10, V20)
GAS = (R_HEAT, R_GAS, TEMP)


def flow_pressure_term(position, flow_1, flow_2, area, stroke, dead_volume_1, dead_volume_2, heat_ratio, gas, temp):
    """uh = r R T (qm1/V1 - qm2/V2), the flow part of the differential pressure rate (6) [Pa/s]:
    written here from the volumes of the model, as the tests' own value (the simulator takes the
    chamber rates (2)-(3) directly)."""
    v1, v2 = chamber_volumes(position, area, stroke, dead_volume_1, dead_volume_2)
    return heat_ratio * gas * temp * (flow_1 / v1 - flow_2 / v2)


def test_preset_is_the_papers(setup):
    cyl, air = setup.plant.cylinder, setup.plant.air
    assert (cyl.area, cyl.stroke, cyl.dead_volume_1, cyl.dead_volume_2) == GEOMETRY
    assert cyl.moving_mass == M
    assert (air.heat_ratio, air.gas_constant, air.temperature) == GAS


def test_chamber_volumes_by_hand():
    """V1 = V10 + A y, V2 = V20 + A (L - y) (docs/model.md section 1)."""
    assert chamber_volumes(0.0, *GEOMETRY) == (V10, V20 + A)
    assert chamber_volumes(1.0, *GEOMETRY) == (V10 + A, V20)
    v1, v2 = chamber_volumes(0.3, *GEOMETRY)
    assert v1 == pytest.approx(1.2766e-4, rel=1e-14)  # 1.96e-6 + 1.257e-4
    assert v2 == pytest.approx(2.9821e-4, rel=1e-14)  # 4.91e-6 + 2.933e-4


# one state, by hand: y = 0.3 m, yd = 0.2 m/s, p1 = 4e5 Pa, p2 = 3e5 Pa, qm1 = 1e-3 kg/s,
# qm2 = -5e-4 kg/s. V1 = 1.2766e-4 m^3, V2 = 2.9821e-4 m^3, r R T = 1.4 * 286.9 * 293.15 =
# 117746.629 J/kg, r A yd = 1.4 * 4.19e-4 * 0.2 = 1.1732e-4 m^3/s.
STATE = dict(y=0.3, yd=0.2, p1=4.0e5, p2=3.0e5, q1=1.0e-3, q2=-5.0e-4)
# (2): p1d = (-1.1732e-4 * 4e5 + 117746.629 * 1e-3) / 1.2766e-4 = 70.818629 / 1.2766e-4
P1_RATE = 554744.07801974
# (3): p2d = (1.1732e-4 * 3e5 + 117746.629 * (-5e-4)) / 2.9821e-4 = -23.6773145 / 2.9821e-4
P2_RATE = -79398.12380537206
# (5): h = -1.1732e-4 (4e5 / 1.2766e-4 + 3e5 / 2.9821e-4)
H = -485625.65245491633
# (6): uh = 117746.629 (1e-3 / 1.2766e-4 + 5e-4 / 2.9821e-4)
UH = 1119767.8542800283


def test_chamber_pressure_rates_by_hand():
    s = STATE
    p1d, p2d = chamber_pressure_rates(s["y"], s["yd"], s["p1"], s["p2"], s["q1"], s["q2"], *GEOMETRY, *GAS)
    assert p1d == pytest.approx(P1_RATE, rel=1e-12)
    assert p2d == pytest.approx(P2_RATE, rel=1e-12)


def test_h_and_uh_by_hand():
    s = STATE
    h = motion_pressure_term(s["y"], s["yd"], s["p1"], s["p2"], *GEOMETRY, R_HEAT)
    uh = flow_pressure_term(s["y"], s["q1"], s["q2"], *GEOMETRY, *GAS)
    assert h == pytest.approx(H, rel=1e-12)
    assert uh == pytest.approx(UH, rel=1e-12)
    assert H + UH == pytest.approx(P1_RATE - P2_RATE, rel=1e-12)  # (4) on the hand values


def test_piston_acceleration_by_hand():
    """(1): ydd = (A (p1 - p2) - f) / M = (4.19e-4 * 1e5 - 20) / 3.66 = 21.9 / 3.66."""
    assert piston_acceleration(4.0e5, 3.0e5, 20.0, A, M) == pytest.approx(5.9836065573770485, rel=1e-14)
    assert piston_acceleration(2.0e5, 2.0e5, -7.32, A, M) == pytest.approx(2.0, rel=1e-14)


states = st.fixed_dictionaries(
    dict(
        y=st.floats(0.0, L),
        yd=st.floats(-2.0, 2.0),
        p1=st.floats(5e4, 1e6),
        p2=st.floats(5e4, 1e6),
        q1=st.floats(-0.02, 0.02, allow_subnormal=False),  # a subnormal flow rounds to no relative precision
        q2=st.floats(-0.02, 0.02, allow_subnormal=False),
    )
)


@settings(max_examples=100, deadline=None)
@given(states)
def test_differential_pressure_rate_splits_into_h_and_uh(s):
    """(4)-(6): p1d - p2d = h + uh. Both sides are sums of the same four terms
    -r A yd p1/V1, -r A yd p2/V2, r R T qm1/V1, -r R T qm2/V2, so they agree to rounding of the
    largest term (tolerance 1e-13 of the sum of their magnitudes)."""
    p1d, p2d = chamber_pressure_rates(s["y"], s["yd"], s["p1"], s["p2"], s["q1"], s["q2"], *GEOMETRY, *GAS)
    h = motion_pressure_term(s["y"], s["yd"], s["p1"], s["p2"], *GEOMETRY, R_HEAT)
    uh = flow_pressure_term(s["y"], s["q1"], s["q2"], *GEOMETRY, *GAS)
    v1, v2 = chamber_volumes(s["y"], *GEOMETRY)
    rrt = R_HEAT * R_GAS * TEMP
    scale = abs(R_HEAT * A * s["yd"]) * (s["p1"] / v1 + s["p2"] / v2) + rrt * (abs(s["q1"]) / v1 + abs(s["q2"]) / v2)
    assert abs((p1d - p2d) - (h + uh)) <= 1e-13 * scale


@settings(max_examples=100, deadline=None)
@given(states)
def test_flow_from_pressure_inverts_pressure_rates(s):
    """chamber_flow_from_pressure solves (2)-(3) for qm: the round trip qm -> pd -> qm returns the
    flows, to rounding of the motion and flow terms (1e-12 of their magnitudes / (r R T))."""
    p1d, p2d = chamber_pressure_rates(s["y"], s["yd"], s["p1"], s["p2"], s["q1"], s["q2"], *GEOMETRY, *GAS)
    rrt = R_HEAT * R_GAS * TEMP
    for chamber, pressure, rate, flow in ((1, s["p1"], p1d, s["q1"]), (2, s["p2"], p2d, s["q2"])):
        back = chamber_flow_from_pressure(s["y"], s["yd"], pressure, rate, chamber, *GEOMETRY, *GAS)
        scale = abs(flow) + abs(R_HEAT * A * s["yd"] * pressure) / rrt
        assert abs(back - flow) <= 1e-12 * scale


def test_blocked_piston_flow_by_hand():
    """docs/model.md section 7: with the piston blocked, qm = V pd / (r R T). At y = 0.3:
    1.2766e-4 * 1e5 / 117746.629 and 2.9821e-4 * (-2e5) / 117746.629 kg/s."""
    q1 = chamber_flow_from_pressure(0.3, 0.0, 3e5, 1e5, 1, *GEOMETRY, *GAS)
    q2 = chamber_flow_from_pressure(0.3, 0.0, 3e5, -2e5, 2, *GEOMETRY, *GAS)
    assert q1 == pytest.approx(1.2766e-4 * 1e5 / 117746.629, rel=1e-12)
    assert q2 == pytest.approx(2.9821e-4 * -2e5 / 117746.629, rel=1e-12)


# ---------------------------------------------------------------------------------------------
# jitted and plain-Python execution agree

_YS = (0.0, 0.3, 0.77, 1.0)
JIT_TABLE = {
    "chamber_volumes": [(y, *GEOMETRY) for y in _YS],
    "chamber_pressure_rates": [
        (y, yd, 4e5, 2.5e5, 1e-3, -2e-3, *GEOMETRY, *GAS) for y in _YS for yd in (-0.4, 0.0, 0.9)
    ],
    "motion_pressure_term": [(y, yd, 4e5, 2.5e5, *GEOMETRY, R_HEAT) for y in _YS for yd in (-0.4, 0.0, 0.9)],
    "piston_acceleration": [(4e5, p2, f, A, M) for p2 in (1e5, 6e5) for f in (-30.0, 0.0, 75.0)],
    "chamber_flow_from_pressure": [
        (y, yd, 3.1e5, 2e6, c, *GEOMETRY, *GAS) for y in _YS for yd in (-0.4, 0.9) for c in (1, 2)
    ],
    "pneumatic_force": [(4e5, p2, A) for p2 in (1e5, 4e5, 6e5)],
    "measured_friction": [(f, a, M) for f in (-30.0, 0.0, 75.0) for a in (-2.0, 0.0, 3.5)],
}


def test_measured_friction_inverts_the_piston_equation():
    """Eq. (1) solved for f gives back the friction that piston_acceleration was given; by hand
    A (p1 - p2) = 4.19e-4 * 3e5 = 125.7 N."""
    assert pneumatic_force(4e5, 1e5, 4.19e-4) == pytest.approx(125.7, rel=1e-12)
    for f in (-30.0, 0.0, 75.0):
        acc = piston_acceleration(4e5, 1e5, f, A, M)
        assert measured_friction(pneumatic_force(4e5, 1e5, A), acc, M) == pytest.approx(f, abs=1e-9)
    drive, acc = np.array([10.0, -4.0]), np.array([1.0, 2.0])
    np.testing.assert_array_equal(measured_friction(drive, acc, 2.0), [8.0, -8.0])


def test_jit_table_covers_every_public_function():
    assert sorted(JIT_TABLE) == public_jitted(pneumatics)


@pytest.mark.parametrize("name", sorted(JIT_TABLE))
def test_jitted_equals_python(name):
    assert_jit_matches_python(pneumatics, name, JIT_TABLE[name])

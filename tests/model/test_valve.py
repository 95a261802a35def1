"""Servovalve flows (A.1)-(A.11) and their inversion (docs/model.md section 2, the paper's Appendix A).

Coefficients and qmax = 7e-3 kg/s are those of the sobczyk2016 preset (= the tables of
docs/model.md section 2); Ps = 7e5 Pa, P0 = 1.013e5 Pa.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from jit_equivalence import assert_jit_matches_python, public_jitted

from lugretool.model import valve
from lugretool.model.pneumatics import chamber_volumes
from lugretool.model.valve import (
    EXHAUST_1,
    EXHAUST_2,
    FILL_1,
    FILL_2,
    PROCESSES,
    chamber_flows,
    command_factor,
    command_for_demand,
    cubic,
    normalized_pressure,
    pressure_factor,
    process_flow,
)

PS, P0 = 7.0e5, 1.013e5
SPAN = PS - P0  # 598700 Pa


@pytest.fixture(scope="module")
def flows(valve_arrays):
    """chamber_flows(ub, p1, p2) with the preset's valve."""
    max_flow, pc, cc = valve_arrays
    return lambda ub, p1, p2: chamber_flows(ub, p1, p2, max_flow, pc, cc, PS, P0)


def test_preset_valve_is_the_papers(setup, valve_arrays):
    """Process order and coefficients of docs/model.md section 2 (A.4)-(A.11), qmax assumed 7e-3."""
    assert PROCESSES == ("fill_1", "exhaust_1", "fill_2", "exhaust_2")
    max_flow, pc, cc = valve_arrays
    assert setup.plant.air.supply_pressure == PS and setup.plant.air.atmospheric_pressure == P0
    np.testing.assert_array_equal(max_flow, [7.0e-3] * 4)
    np.testing.assert_array_equal(
        pc,
        [
            [-1.888, 1.157, -0.191, 1.007],
            [0.346, -1.747, 2.312, 0.09],
            [-2.395, 1.851, -0.362, 1.014],
            [-0.029, -0.857, 1.88, 0.109],
        ],
    )
    np.testing.assert_array_equal(
        cc,
        [
            [1.2, -3.5, 3.58, -0.3],
            [1.265, -3.282, 3.148, -0.112],
            [1.198, -3.446, 3.42, -0.161],
            [1.2, -3.5, 3.6, -0.3],
        ],
    )


def test_cubic_by_hand():
    """c = (1, -2, 3, -4): p(2) = 8 - 8 + 6 - 4 = 2 and p'(2) = 12 - 8 + 3 = 7."""
    c = np.array([1.0, -2.0, 3.0, -4.0])
    assert cubic(c, 2.0) == 2.0
    assert valve.cubic_row_slope(c.reshape(1, 4), 0, 2.0) == 7.0


def test_normalized_pressure_clips():
    assert normalized_pressure(P0 + 0.25 * SPAN, PS, P0) == 0.25
    assert normalized_pressure(0.5 * P0, PS, P0) == 0.0
    assert normalized_pressure(2.0 * PS, PS, P0) == 1.0


def test_pressure_factor(valve_arrays):
    """fp of (A.4) at pb = 0.5 is 0.96475 (by hand, see test_flow_value_by_hand); zero once the
    source is exhausted; a negative polynomial value is clipped to zero."""
    _, pc, _ = valve_arrays
    assert pressure_factor(FILL_1, P0 + 0.5 * SPAN, pc, PS, P0) == pytest.approx(0.96475, rel=1e-14)
    assert pressure_factor(FILL_1, PS, pc, PS, P0) == 0.0
    assert pressure_factor(FILL_2, 2.0 * PS, pc, PS, P0) == 0.0
    assert pressure_factor(EXHAUST_1, P0, pc, PS, P0) == 0.0
    assert pressure_factor(EXHAUST_2, 0.0, pc, PS, P0) == 0.0
    assert pressure_factor(EXHAUST_2, P0 + 1e-9, pc, PS, P0) == pytest.approx(0.109, rel=1e-9)
    negative = pc.copy()
    negative[FILL_1] = (0.0, 0.0, -1.0, 0.2)  # 0.2 - pb: negative above pb = 0.2
    assert pressure_factor(FILL_1, P0 + 0.5 * SPAN, negative, PS, P0) == 0.0


@pytest.mark.parametrize("ub", (0.3, 0.6, 1.0))
def test_flow_signs(flows, ub):
    """ub > 0 fills chamber 1 and exhausts chamber 2, ub < 0 the reverse (docs/model.md section 2)."""
    p1, p2 = 3.0e5, 4.5e5
    q1, q2 = flows(ub, p1, p2)
    assert q1 > 0.0 and q2 < 0.0
    q1, q2 = flows(-ub, p1, p2)
    assert q1 < 0.0 and q2 > 0.0
    assert flows(0.0, p1, p2) == (0.0, 0.0)


# Dead zone: the fu cubics are negative near 0. Their one real root in [0, 1], by hand
# (bisection/Newton on the cubic of docs/model.md; each cubic is increasing on [0, 1] since its slope
# 3 c3 x^2 + 2 c2 x + c1 has a negative discriminant, e.g. 49 - 12*1.2*3.58 < 0 for (A.8)):
#   (A.8)  fill 1:    1.2 x^3 - 3.5 x^2 + 3.58 x - 0.3         root 0.0917740534  (f(0.0917) =
#                     -2.2e-4 < 0 < f(0.0918) = 7.7e-5, then bisection to 1e-11)
#   (A.9)  exhaust 1: 1.265 x^3 - 3.282 x^2 + 3.148 x - 0.112  root 0.0369838447
#   (A.10) fill 2:    1.198 x^3 - 3.446 x^2 + 3.42 x - 0.161   root 0.0495026749
#   (A.11) exhaust 2: 1.2 x^3 - 3.5 x^2 + 3.6 x - 0.3          root 0.0911601491
DEAD_ZONE_ROOTS = {FILL_1: 0.0917740534, EXHAUST_1: 0.0369838447, FILL_2: 0.0495026749, EXHAUST_2: 0.0911601491}


@pytest.mark.parametrize("process", sorted(DEAD_ZONE_ROOTS))
def test_dead_zone_root(valve_arrays, process):
    _, _, cc = valve_arrays
    root = DEAD_ZONE_ROOTS[process]
    assert cubic(cc[process], root - 1e-7) < 0.0 < cubic(cc[process], root + 1e-7)
    assert command_factor(process, root - 1e-7, cc) == 0.0
    assert command_factor(process, 0.0, cc) == 0.0
    assert command_factor(process, root + 1e-7, cc) > 0.0


def test_dead_zone_flows(flows):
    """No flow inside the dead zone; each process opens at its own root (table above)."""
    p1, p2 = 3.0e5, 4.5e5
    assert flows(0.03, p1, p2) == (0.0, 0.0)  # below every root
    assert flows(-0.03, p1, p2) == (0.0, 0.0)
    # ub = +0.0914: exhaust 2 (root 0.09116) open, fill 1 (root 0.09177) still closed
    q1, q2 = flows(0.0914, p1, p2)
    assert q1 == 0.0 and q2 < 0.0
    # ub = -0.045: exhaust 1 (root 0.03698) open, fill 2 (root 0.04950) still closed
    q1, q2 = flows(-0.045, p1, p2)
    assert q1 < 0.0 and q2 == 0.0


def test_source_exhausted_cutoffs(flows):
    """Fill stops at p >= Ps, exhaust at p <= P0, although fp does not vanish there: fp fill 1
    at pb = 1 is -1.888 + 1.157 - 0.191 + 1.007 = 0.085 (A.4), fp exhaust 1 at pb = 0 is 0.09
    (A.5); at ub = 1, fu fill 1 = 1.2 - 3.5 + 3.58 - 0.3 = 0.98 (A.8) and fu exhaust 1 =
    1.265 - 3.282 + 3.148 - 0.112 = 1.019 (A.9)."""
    q1, q2 = flows(1.0, PS, PS)
    assert q1 == 0.0 and q2 < 0.0  # chamber 1 full, chamber 2 still exhausts
    q1, q2 = flows(1.0, PS * (1 - 1e-12), P0)
    assert q1 == pytest.approx(7e-3 * 0.085 * 0.98, rel=1e-9) and q2 == 0.0
    q1, q2 = flows(1.0, 1.5 * PS, 0.5 * P0)  # beyond the sources
    assert (q1, q2) == (0.0, 0.0)
    q1, q2 = flows(-1.0, P0, PS)  # chamber 1 empty, chamber 2 full
    assert (q1, q2) == (0.0, 0.0)
    q1, q2 = flows(-1.0, P0 * (1 + 1e-12), 2.0e5)
    assert q1 == pytest.approx(-7e-3 * 0.09 * 1.019, rel=1e-9) and q2 > 0.0


def test_flow_value_by_hand(flows):
    """(A.1)-(A.3) at ub = 0.5, pb1 = 0.5 (p1 = P0 + 0.5 (Ps - P0) = 400650 Pa), pb2 = 0.25
    (p2 = 250975 Pa), computed by hand:

    fp fill 1 (0.5)   = -1.888/8 + 1.157/4 - 0.191/2 + 1.007 = 0.96475          (A.4)
    fu fill 1 (0.5)   = 1.2/8 - 3.5/4 + 3.58/2 - 0.3         = 0.765            (A.8)
    qm1 = 7e-3 * 0.96475 * 0.765                              = 5.16623625e-3 kg/s
    fp exhaust 2 (0.25) = -0.029/64 - 0.857/16 + 1.88/4 + 0.109 = 0.524984375   (A.7)
    fu exhaust 2 (0.5)  = 1.2/8 - 3.5/4 + 3.6/2 - 0.3           = 0.775         (A.11)
    qm2 = -7e-3 * 0.524984375 * 0.775                           = -2.848040234375e-3 kg/s
    """
    q1, q2 = flows(0.5, 400650.0, 250975.0)
    assert q1 == pytest.approx(5.16623625e-3, rel=1e-13)
    assert q2 == pytest.approx(-2.848040234375e-3, rel=1e-13)
    # the reverse direction at the same pressures: exhaust 1 at pb = 0.5, fill 2 at pb = 0.25
    # fp exhaust 1 (0.5) = 0.346/8 - 1.747/4 + 2.312/2 + 0.09 = 0.8525              (A.5)
    # fu exhaust 1 (0.5) = 1.265/8 - 3.282/4 + 3.148/2 - 0.112 = 0.799625           (A.9)
    # fp fill 2 (0.25) = -2.395/64 + 1.851/16 - 0.362/4 + 1.014 = 1.001765625        (A.6)
    # fu fill 2 (0.5) = 1.198/8 - 3.446/4 + 3.42/2 - 0.161 = 0.83725               (A.10)
    q1, q2 = flows(-0.5, 400650.0, 250975.0)
    assert q1 == pytest.approx(-7e-3 * 0.8525 * 0.799625, rel=1e-13)
    assert q2 == pytest.approx(7e-3 * 1.001765625 * 0.83725, rel=1e-13)


def test_process_flow_by_hand(valve_arrays):
    """One process of (A.1): the fill-1 and exhaust-2 values of test_flow_value_by_hand."""
    max_flow, pc, cc = valve_arrays
    assert process_flow(FILL_1, 400650.0, 0.5, max_flow, pc, cc, PS, P0) == pytest.approx(5.16623625e-3, rel=1e-13)
    q = process_flow(EXHAUST_2, 250975.0, 0.5, max_flow, pc, cc, PS, P0)
    assert q == pytest.approx(2.848040234375e-3, rel=1e-13)
    assert process_flow(FILL_1, PS, 0.5, max_flow, pc, cc, PS, P0) == 0.0  # source exhausted


def test_command_is_clipped(flows):
    assert flows(3.0, 3e5, 4e5) == flows(1.0, 3e5, 4e5)
    assert flows(-7.0, 3e5, 4e5) == flows(-1.0, 3e5, 4e5)


# ---------------------------------------------------------------------------------------------
# inversion: command_for_demand


class _Inverse:
    """Forward model (chamber_flows, then qm1/V1 - qm2/V2 from eq. (6)) and the inverse."""

    def __init__(self, setup, valve_arrays):
        cyl, air = setup.plant.cylinder, setup.plant.air
        self.geometry = (cyl.area, cyl.stroke, cyl.dead_volume_1, cyl.dead_volume_2)
        self.gas = (air.heat_ratio, air.gas_constant, air.temperature)
        self.rrt = air.heat_ratio * air.gas_constant * air.temperature
        self.arrays = valve_arrays

    def volumes(self, y):
        area, stroke, v10, v20 = self.geometry
        return chamber_volumes(y, area, stroke, v10, v20)

    def forward(self, ub, p1, p2, y):
        q1, q2 = chamber_flows(ub, p1, p2, *self.arrays, PS, P0)
        v1, v2 = self.volumes(y)
        return q1 / v1 - q2 / v2

    def inverse(self, demand, p1, p2, y, volumes=None):
        v1, v2 = self.volumes(y) if volumes is None else volumes
        return command_for_demand(demand, p1, p2, v1, v2, *self.arrays, PS, P0)


@pytest.fixture(scope="module")
def inv(setup, valve_arrays):
    return _Inverse(setup, valve_arrays)


open_pressures = st.floats(P0, PS, exclude_min=True, exclude_max=True)
positions = st.floats(0.0, 1.0)


@settings(max_examples=150, deadline=None)
@given(
    p1=open_pressures,
    p2=open_pressures,
    y=positions,
    fraction=st.one_of(st.floats(1e-9, 1.0), st.just(1.0)),
    direction=st.sampled_from([1, -1]),
)
@example(p1=P0 + 1.0, p2=PS - 1.0, y=0.0, fraction=1e-9, direction=1)
@example(p1=PS - 1.0, p2=P0 + 1.0, y=1.0, fraction=0.5, direction=-1)
def test_forward_of_inverse_returns_demand(inv, p1, p2, y, fraction, direction):
    """Requirement of docs/model.md section 2: forward(inverse(demand)) = demand to 1e-9 relative
    wherever reachable. With p in (P0, Ps) both processes of each pair have fp > 0 (each fp
    cubic is >= 0.085 on [0, 1]) and the clipped fu sum is continuous and increasing from 0, so
    every demand in (0, forward(+-1)] is reachable."""
    full = inv.forward(float(direction), p1, p2, y)
    assert full * direction > 0.0
    demand = fraction * full
    ub = inv.inverse(demand, p1, p2, y)
    assert -1.0 <= ub <= 1.0
    assert ub * direction > 0.0
    assert inv.forward(ub, p1, p2, y) == pytest.approx(demand, rel=1e-9)


@settings(max_examples=100, deadline=None)
@given(
    p1=open_pressures,
    p2=open_pressures,
    y=positions,
    log_demand=st.floats(-6.0, 6.0),
    direction=st.sampled_from([1.0, -1.0]),
)
def test_inverse_of_absolute_demands(inv, p1, p2, y, log_demand, direction):
    """Demands of any size [kg/(s m^3)]: reproduced if reachable, else exactly +-1."""
    demand = direction * 10.0**log_demand
    ub = inv.inverse(demand, p1, p2, y)
    full = inv.forward(direction, p1, p2, y)
    if abs(demand) < abs(full):
        assert inv.forward(ub, p1, p2, y) == pytest.approx(demand, rel=1e-9)
    else:
        assert ub == direction


def test_inverse_saturates_exactly(inv):
    """A demand above what ub = +-1 delivers gives exactly +-1 (docs/model.md section 2)."""
    p1, p2, y = 3.0e5, 4.0e5, 0.4
    for direction in (1.0, -1.0):
        full = inv.forward(direction, p1, p2, y)
        assert inv.inverse(full, p1, p2, y) == direction
        assert inv.inverse(full * (1.0 + 1e-12), p1, p2, y) == direction
        assert inv.inverse(10.0 * full, p1, p2, y) == direction
        assert inv.inverse(math.copysign(math.inf, direction), p1, p2, y) == direction
        below = inv.inverse(full * (1.0 - 1e-6), p1, p2, y)
        assert abs(below) < 1.0


def test_inverse_of_zero_and_nan_is_closed(inv):
    """A zero demand closes the valve; a NaN demand gives 0 (documented in the docstring)."""
    assert inv.inverse(0.0, 3e5, 4e5, 0.5) == 0.0
    assert inv.inverse(-0.0, 3e5, 4e5, 0.5) == 0.0
    assert inv.inverse(math.nan, 3e5, 4e5, 0.5) == 0.0


special_demands = st.sampled_from(
    [0.0, -0.0, 1e300, -1e300, 5e-324, -5e-324, 1e-300, -1e-300, math.inf, -math.inf, math.nan, 1.7976931348623157e308]
)


@settings(max_examples=200, deadline=None)
@given(
    demand=st.one_of(special_demands, st.floats(allow_nan=True, allow_infinity=True)),
    p1=st.one_of(st.sampled_from([P0, PS, 0.0]), st.floats(-1e7, 1e7)),
    p2=st.one_of(st.sampled_from([P0, PS, 0.0]), st.floats(-1e7, 1e7)),
    y=positions,
    volumes=st.one_of(st.none(), st.tuples(st.floats(1e-12, 1e3), st.floats(1e-12, 1e3))),
)
def test_inverse_never_leaves_unit_interval(inv, demand, p1, p2, y, volumes):
    """Any finite or infinite demand, any finite pressures (also at and beyond Ps and P0, where
    a process is cut off), any positive volumes: the command stays in [-1, 1]."""
    ub = inv.inverse(demand, p1, p2, y, volumes)
    assert -1.0 <= ub <= 1.0


def test_inverse_inside_dead_zone_and_cut_off(inv):
    """Tiny demand: the command lies just past the first dead-zone root (table above); with both
    processes of the pair cut off (p1 = Ps, p2 = P0 for a positive demand) nothing is reachable
    and the command saturates (still within [-1, 1])."""
    for demand, root in ((1e-12, DEAD_ZONE_ROOTS[EXHAUST_2]), (-1e-12, -DEAD_ZONE_ROOTS[EXHAUST_1])):
        ub = inv.inverse(demand, 3e5, 4e5, 0.5)
        assert abs(ub - root) < 1e-9  # the root is given to 1e-10
        assert inv.forward(ub, 3e5, 4e5, 0.5) == pytest.approx(demand, rel=1e-9)
    assert inv.inverse(1.0, PS, P0, 0.5) == 1.0
    assert inv.forward(1.0, PS, P0, 0.5) == 0.0


# ---------------------------------------------------------------------------------------------
# jitted and plain-Python execution agree


def _jit_table(arrays):
    max_flow, pc, cc = arrays
    c = np.array([0.7, -1.1, 0.3, 0.05])
    pressures = (0.5 * P0, P0, 2.2e5, 4.1e5, PS, 1.2 * PS)
    commands = (-1.5, -1.0, -0.4, -0.04, 0.0, 0.07, 0.35, 1.0, 2.0)
    return {
        "cubic": [(c, x) for x in (-0.5, 0.0, 0.3, 1.0)],
        "cubic_row": [(cc, k, x) for k in range(4) for x in (0.0, 0.3, 1.0)],
        "cubic_row_slope": [(cc, k, x) for k in range(4) for x in (0.0, 0.3, 1.0)],
        "normalized_pressure": [(p, PS, P0) for p in pressures],
        "pressure_factor": [(k, p, pc, PS, P0) for k in range(4) for p in pressures],
        "command_factor": [(k, u, cc) for k in range(4) for u in (0.0, 0.05, 0.1, 0.6, 1.0)],
        "chamber_flows": [(u, p, 3.3e5, max_flow, pc, cc, PS, P0) for u in commands for p in pressures],
        "process_flow": [(k, p, u, max_flow, pc, cc, PS, P0) for k in range(4) for p in pressures for u in (0.0, 0.6)],
        "command_for_demand": [
            (d, 2.5e5, p, 1.3e-4, 2.9e-4, max_flow, pc, cc, PS, P0)
            for d in (-1e9, -40.0, -0.3, 0.0, 1e-7, 5.0, 60.0, math.inf)
            for p in pressures
        ],
        "spool_rates": [
            (u, x, r, 2 * math.pi * 40.0, 0.6, limit)
            for u in (-2.0, -0.3, 0.0, 0.8)
            for x in (-0.5, 0.0, 0.9)
            for r in (-30.0, 0.0, 12.0, 25.0)
            for limit in (25.0, math.inf)
        ],
        "spool_acceleration": [
            (u, x, r, 2 * math.pi * 40.0, 0.6, limit)
            for u in (-2.0, -0.3, 0.8)
            for x in (-0.5, 0.9)
            for r in (-25.0, 0.0, 25.0)
            for limit in (25.0, math.inf)
        ],
        "spool_motion": [
            (u, x, r, t, 2 * math.pi * 40.0, zeta, limit)
            for u in (-2.0, 0.8)
            for x in (-0.5, 0.9)
            for r in (-30.0, 0.0, 25.0)
            for t in (0.0, 1e-4, 5e-4)
            for zeta in (0.4, 1.0, 2.5)
            for limit in (25.0, math.inf)
        ],
        "spool_propagator": [(t, 2 * math.pi * 40.0, zeta) for t in (0.0, 1e-4, 5e-4) for zeta in (0.4, 1.0, 2.5)],
        "spool_advance": [
            (u, x, r, t, valve.spool_propagator.py_func(t, 2 * math.pi * 40.0, zeta), 2 * math.pi * 40.0, zeta, limit)
            for u in (-2.0, 0.8)
            for x in (-0.5, 0.9)
            for r in (-30.0, 25.0)
            for t in (1e-4, 5e-4)
            for zeta in (0.4, 1.0, 2.5)
            for limit in (25.0, math.inf)
        ],
        "spool_regime": [
            (u, x, r, 2 * math.pi * 40.0, 0.6, limit, cc)
            for u in (-0.3, 0.8)
            for x in (-1.2, -0.5, -0.01, 0.0, 0.01, 0.9, 1.0)
            for r in (-30.0, 0.0, 25.0)
            for limit in (25.0, math.inf)
        ],
    }


def test_jit_table_covers_every_public_function(valve_arrays):
    assert sorted(_jit_table(valve_arrays)) == public_jitted(valve)


def test_jitted_equals_python(valve_arrays):
    """numba (fastmath off) and the interpreter give the same numbers (the inversion's Newton
    iteration takes the same path, so its result agrees too)."""
    for name, rows in _jit_table(valve_arrays).items():
        assert_jit_matches_python(valve, name, rows)


def test_cubic_row_equals_cubic_of_the_row(valve_arrays):
    """cubic_row(c, k, x) is cubic(c[k], x), written without a row view for the hot loops."""
    _, _, cc = valve_arrays
    for k in range(4):
        for x in (0.0, 0.25, 0.8, 1.0):
            assert valve.cubic_row(cc, k, x) == valve.cubic(cc[k], x)
            c = cc[k]
            assert valve.cubic_row_slope(cc, k, x) == (3.0 * c[0] * x + 2.0 * c[1]) * x + c[2]


def test_cubic_values_are_the_compiled_cubic_bit_for_bit():
    """``cubic_values`` evaluates the plain Python ``cubic`` on the whole array (numpy); every
    value is the compiled ``cubic``'s, bit for bit, over the preset's coefficients and wide
    random ones, and the shape of ``x`` is kept (a scalar gives a 0-d array)."""
    import numba

    @numba.njit
    def compiled(coefficients, x, out):
        for i in range(x.size):
            out[i] = cubic(coefficients, x[i])

    rng = np.random.default_rng(5)
    x = rng.uniform(-1.5, 1.5, 2000)
    for c in [
        np.array([0.0, -1.16, 1.95, 0.21]),
        *(rng.normal(size=4) * 10.0 ** rng.integers(-4, 4, 4) for _ in range(20)),
    ]:
        expected = np.empty_like(x)
        compiled(c, x, expected)
        assert valve.cubic_values(c, x).view(np.int64).tolist() == expected.view(np.int64).tolist()
    assert valve.cubic_values(c, 0.5).shape == () and float(valve.cubic_values(c, 0.5)) == cubic(c, 0.5)
    assert valve.cubic_values(c, x.reshape(40, 50)).shape == (40, 50)

"""The plant's RK4 step evaluates its stages in a loop over one call of the plant's rates (a
smaller compile than four call sites); it must stay the classical RK4 of those rates to the
last bit. The reference here is that RK4 written out in plain Python over the same compiled
rates: stage k > 1 at ``x + c_k h k_{k-1}`` (c = 1/2, 1/2, 1), then
``x + h/6 (k1 + 2 k2 + 2 k3 + k4)``, and the inelastic end stops."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lugretool.params import preset
from lugretool.sim.inputs import kernel_inputs
from lugretool.sim.plant import plant_rates, rk4_step


def _plain_rk4(state, plant, arrays, command, blocked, h, xs_mid, xs_end, xr_end):
    y, v, p1, p2, z, xs, xr = (float(x) for x in state)

    def rates(x, opening):
        return plant_rates(plant, *arrays, command, blocked, *x, opening, xr)[:5]

    x0 = (y, v, p1, p2, z)
    k1 = rates(x0, xs)
    k2 = rates(tuple(a + 0.5 * h * k for a, k in zip(x0, k1, strict=True)), xs_mid)
    k3 = rates(tuple(a + 0.5 * h * k for a, k in zip(x0, k2, strict=True)), xs_mid)
    k4 = rates(tuple(a + h * k for a, k in zip(x0, k3, strict=True)), xs_end)
    new = [a + h / 6.0 * (r1 + 2.0 * r2 + 2.0 * r3 + r4) for a, r1, r2, r3, r4 in zip(x0, k1, k2, k3, k4, strict=True)]
    if new[0] < 0.0:
        new[0], new[1] = 0.0, max(new[1], 0.0)
    elif new[0] > plant.stroke:
        new[0], new[1] = plant.stroke, min(new[1], 0.0)
    spool = (xs_end, xr_end) if plant.spool_omega > 0.0 else (xs, xr)
    return np.array([*new, *spool])


def _benches():
    setup = preset("sobczyk2016")
    valve = dataclasses.replace(setup.plant.valve, spool_frequency=50.0, spool_damping=0.7, spool_rate_limit=20.0)
    spool = dataclasses.replace(setup, plant=dataclasses.replace(setup.plant, valve=valve))
    return {"instant valve": setup, "spool dynamics": spool}


@pytest.mark.parametrize("bench", ["instant valve", "spool dynamics"])
def test_rk4_step_is_the_plain_rk4_of_the_rates_to_the_last_bit(bench):
    setup = _benches()[bench]
    plant, _, arrays, _, _ = kernel_inputs(setup, False)
    assert (plant.spool_omega > 0.0) == (bench == "spool dynamics")
    stroke, supply = plant.stroke, plant.supply_pressure
    # (state, command, blocked, h): moving mid-stroke both ways, at rest in the dead zone, a
    # blocked piston, and steps that end beyond either end stop (clipped)
    cases = [
        ((0.5 * stroke, 0.12, 0.55 * supply, 0.35 * supply, 2e-6, 0.3, 4.0), 0.4, False, 5e-4),
        ((0.3 * stroke, -0.2, 0.3 * supply, 0.6 * supply, -3e-6, -0.5, -2.0), -0.7, False, 2.5e-4),
        ((0.7 * stroke, 0.0, 0.52 * supply, 0.5 * supply, 0.0, 0.0, 0.0), 0.01, False, 5e-4),
        ((0.4 * stroke, 0.0, 0.8 * supply, 0.2 * supply, 0.0, 0.2, 0.0), 0.9, True, 5e-4),
        ((1e-7, -0.5, 0.2 * supply, 0.7 * supply, -1e-6, -0.9, -1.0), -1.0, False, 1e-3),
        ((stroke - 1e-7, 0.5, 0.7 * supply, 0.2 * supply, 1e-6, 0.9, 1.0), 1.0, False, 1e-3),
    ]
    for start, command, blocked, h in cases:
        xs_mid, xs_end, xr_end = start[5] + 0.001, start[5] + 0.002, start[6] * 0.9
        state = np.array(start)
        rk4_step(state, plant, *arrays, command, blocked, h, xs_mid, xs_end, xr_end)
        expected = _plain_rk4(start, plant, arrays, command, blocked, h, xs_mid, xs_end, xr_end)
        assert state.view(np.int64).tolist() == expected.view(np.int64).tolist(), (start, command)
        assert not np.array_equal(state, np.array(start))  # the step moved something
    # the clipped cases did reach the stops
    for start, command, blocked, h in cases[4:]:
        state = np.array(start)
        rk4_step(state, plant, *arrays, command, blocked, h, start[5], start[5], start[6])
        assert state[0] in (0.0, stroke)

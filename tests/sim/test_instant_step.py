"""With the instant valve the closed loop passes ``None`` for the spool's propagators, and numba
compiles the plant's step without the spool's path (a smaller cold compile). That step must be
the spool-capable one with an instant valve (``spool_omega`` 0, whose spool branches are not
taken at run time) to the last bit, on states that exercise each of its paths: a plain step, a
velocity reversal located by the Illinois search, an end stop and a blocked piston."""

from __future__ import annotations

import numpy as np

from lugretool.params import preset
from lugretool.sim.inputs import initial_plant_state, kernel_inputs
from lugretool.sim.kernel import spool_factors
from lugretool.sim.plant import V, Y, plant_step


def test_instant_valve_step_is_the_spool_capable_step_to_the_last_bit():
    setup = preset("sobczyk2016")
    plant, _, arrays, _, _ = kernel_inputs(setup, noise=False)
    assert plant.spool_omega == 0.0 and spool_factors(plant, 1e-3, 2) == (None, None)
    factors = (1.0, 1.0, 0.0)  # what the spool-capable step is given with the instant valve
    rng = np.random.default_rng(27)
    reversals = stops = 0
    for case in range(24):
        state = initial_plant_state(setup, float(rng.uniform(0.0, 0.5)))
        state[:5] = [
            0.0 if case % 8 == 0 else float(rng.uniform(0.0, 0.5)),
            float(rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-5.0, -1.0)),
            float(rng.uniform(2e5, 5e5)),
            float(rng.uniform(2e5, 5e5)),
            float(rng.uniform(-1e-5, 1e-5)),
        ]
        command, blocked = float(rng.uniform(-1.0, 1.0)), case % 6 == 5
        instant, general = state.copy(), state.copy()
        for _ in range(4):
            plant_step(instant, plant, *arrays, command, blocked, 5e-4, None, None)
            plant_step(general, plant, *arrays, command, blocked, 5e-4, factors, factors)
            assert instant.tolist() == general.tolist(), case
        reversals += int(state[V] * instant[V] < 0.0)
        stops += int(instant[Y] in (0.0, plant.stroke))
    assert reversals > 0 and stops > 0  # the reversal search and an end stop were exercised

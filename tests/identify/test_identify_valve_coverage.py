"""Coverage of the 95 % intervals of the valve flows' qmax over 20 noise seeds.

qmax is the largest flow of the fitted separable model fp(pb) fu(|ub|) over the samples; its
truth is the bench valve's own flow (the sobczyk2016 cubics, :func:`process_flow`) at the sample
where the fitted flow peaks. The interval is the delta method on the cubics' covariance with
s^2 scaled by the residuals' integrated autocorrelation time (:func:`max_flow_interval`).
Measured before this test: coverage 1.00 for all four processes, half-widths 0.23-0.26 %
against an error sd of 0.04-0.06 % (conservative).
"""

from __future__ import annotations

import numpy as np
import pytest

from lugretool.identify.valve import flow_samples
from lugretool.identify.valvefit import fit_valve_flows, process_flow
from lugretool.params import preset
from lugretool.sim import scenarios
from lugretool.sim.run import simulate


@pytest.mark.slow
def test_valve_interval_coverage():
    """At least 18 of 20 seeds (500-519) inside, per process (a true 95 % interval passes with
    probability 0.92)."""
    setup = preset("sobczyk2016")
    # the flow steps alone: the spool block after them changes neither their noise draws nor the
    # flow samples (the guard leaves its 20 ms holds out), only the simulation's length
    program = scenarios.valve_test(spool_steps=())
    hits: dict[str, int] = {}
    for seed in range(500, 520):
        run = simulate(setup, program, seed=seed)
        d = run.data
        samples = flow_samples(
            run.time,
            d["pressure_1"],
            d["pressure_2"],
            d["valve_command"],
            position=d["position"],
            cylinder=setup.plant.cylinder,
            air=setup.plant.air,
        )
        fit = fit_valve_flows(samples, base=setup.plant.valve)
        for name, process in fit.processes.items():
            top = int(np.argmax(process.fitted))
            at = slice(top, top + 1)
            true = float(
                process_flow(setup.plant.valve, name, process.pressure[at], process.command[at], setup.plant.air)[0]
            )
            low, high = process.max_flow_ci95
            hits[name] = hits.get(name, 0) + bool(low <= true <= high)
    assert len(hits) == 4 and all(h >= 18 for h in hits.values()), hits

"""identify valve: the spool's rate limit from the valve test's steps, and the 95 % intervals of
the spool's parameters over 20 noise seeds.

The truth is none of the defaults (the preset's valve is instant, without a limit): a 55 Hz spool,
damping 0.5, rate limit 30 /s (normalized stroke per second: the block's larger steps, 0.3 and
0.7, would drive it at about 57 and 130 /s, its 0.1 steps at 19 /s), a loop delay of 1 or 2
periods. The acceptance of issue 25 is the spool's parameters within 10 %. A fit without the
limit refused such a log (its frequency interval contained 0: frequency and delay bent to mimic
the ramp).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from lugretool.identify.greybox import with_values
from lugretool.identify.spoolfit import fit_spool, spool_runs
from lugretool.identify.valve import identify_valve
from lugretool.params import PLANT_GROUPS, load_setup, preset, save_setup
from lugretool.report.valvereport import write_valve_report
from lugretool.sim import scenarios
from lugretool.sim.protocol import run_scenario
from lugretool.sim.run import simulate

KEYS = ["valve.spool_frequency", "valve.spool_damping", "valve.spool_rate_limit", "sensors.loop_delay"]
TRUTH = [55.0, 0.5, 30.0]


def test_valve_rate_limit_from_the_valve_test(tmp_path):
    """``simulate --scenario valve-test`` (its default programme) determines the limit: within
    10 % with frequency and damping, the delay exact, all four written to the plant file."""
    truth = with_values(preset("sobczyk2016"), KEYS, [*TRUTH, 1])
    run_scenario(truth, scenarios.valve_test(), tmp_path / "run", seed=3)
    base = tmp_path / "base.toml"
    save_setup(preset("sobczyk2016"), base, groups=PLANT_GROUPS)
    out = tmp_path / "plant.toml"
    result = identify_valve([tmp_path / "run" / "log.mcap"], plant=base, out=out)
    assert result.spool.identified, result.spool.reason
    *fitted, delay = result.spool.parameters
    for p, true in zip(fitted, TRUTH, strict=True):
        assert p.identified, p.reason
        assert p.value == pytest.approx(true, rel=0.10), p.name
    assert delay.value == 1
    valve = load_setup(out).plant.valve
    assert (valve.spool_frequency, valve.spool_damping, valve.spool_rate_limit) == tuple(p.value for p in fitted)
    assert any(
        line.startswith("spool_rate_limit = ") and "(identified, valve" in line for line in out.read_text().splitlines()
    )
    assert not any("rate_limit is not determined" in w for w in result.warnings)
    write_valve_report(result, tmp_path / "report")
    page = (tmp_path / "report" / "report.md").read_text()
    row = next(line for line in page.splitlines() if "valve.spool_rate_limit" in line)
    assert f"{fitted[2].value:.5g}" in row and "identified" in row and "not determined" not in row
    spool = json.loads((tmp_path / "report" / "valve.json").read_text())["spool"]
    assert spool["identified"] and [p["name"] for p in spool["parameters"]] == KEYS


@pytest.mark.slow
def test_spool_interval_coverage():
    """At least 18 of 20 seeds (600-619) inside the 95 % intervals of frequency, damping and rate
    limit, the delay (an integer, profiled) exact in all 20 (a true 95 % interval passes 18/20 with
    probability 0.92).

    Short logs: one round of the block's level pairs (25 fast changes in 0.9 s) simulated alone from
    mid pressures; the fit uses the bench's own flows (the flow fit has its own coverage test,
    test_identify_valve_coverage.py). Measured when written: 19, 20 and 20 of 20 inside, the delay
    exact 20 times. The intervals are the block jackknife's on t quantiles of each parameter's
    effective degrees of freedom (:func:`lugretool.identify.spoolfit.effective_intervals`): on
    G - 1 = 24 degrees of freedom the frequency's covered only 17 of these 20 (a few small steps
    carry it).
    """
    truth = with_values(preset("sobczyk2016"), KEYS, [*TRUTH, 2])
    base = with_values(preset("sobczyk2016"), KEYS, [float("inf"), 0.7, float("inf"), 0])
    block = scenarios.spool_block(1e-3, repeats=1)
    references = np.zeros((block.size, 4))
    references[:, 0] = block
    program = dataclasses.replace(scenarios.valve_test(), times=np.arange(block.size) * 1e-3, references=references)
    hits, exact = np.zeros(3, int), 0
    for seed in range(600, 620):
        d = simulate(truth, program, seed=seed).data
        runs = spool_runs("block", base, d["valve_command"], d["pressure_1"], d["pressure_2"])
        fit = fit_spool(runs, base)
        assert fit.identified, (seed, fit.reason)
        *fitted, delay = fit.parameters
        hits += [p.identified and p.ci95[0] <= true <= p.ci95[1] for p, true in zip(fitted, TRUTH, strict=True)]
        exact += delay.value == 2
    assert np.all(hits >= 18) and exact == 20, (hits, exact)

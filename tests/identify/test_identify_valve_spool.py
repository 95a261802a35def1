"""identify valve: the spool's dynamics and the loop delay from the valve test's spool block.

A truth unlike the preset's (an instant valve, no delay): 25 Hz, damping 0.5, 2 periods, and a
rate limit of 150 /s that the block's steps do not reach (they drive a 25 Hz spool at about
104 /s): the limit is not determined and the plant file keeps the base's; the acceptance of
issue 25 is the bandwidth within 10 % (the research runs of the method saw 0.1 % at 25 Hz and at
40 Hz). A programme without fast command changes and the shipped instant-valve log keep the base
with a note. The rate limit the steps do reach: test_identify_valve_rate_limit.py.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from lugretool.identify.greybox import with_values
from lugretool.identify.spoolfit import MIN_CHANGES, fast_changes
from lugretool.identify.valve import identify_valve
from lugretool.params import PLANT_GROUPS, load_setup, preset, save_setup
from lugretool.report.valvereport import spool_rows
from lugretool.sim import scenarios
from lugretool.sim.protocol import run_scenario

DATASETS = Path(__file__).resolve().parents[2] / "datasets"
KEYS = ["valve.spool_frequency", "valve.spool_damping", "sensors.loop_delay", "valve.spool_rate_limit"]


@pytest.fixture(scope="module")
def instant_plant(tmp_path_factory):
    """The preset's plant (an instant valve, no delay) as the base of every fit."""
    path = tmp_path_factory.mktemp("base") / "plant.toml"
    save_setup(preset("sobczyk2016"), path, groups=PLANT_GROUPS)
    return path


def test_valve_test_appends_the_spool_block_after_the_steps():
    plain = scenarios.valve_test(spool_steps=())
    full = scenarios.valve_test()
    n = plain.times.size
    np.testing.assert_array_equal(full.references[:n, 0], plain.references[:, 0])
    block = full.references[n:, 0]
    # 3 level pairs x 8 repeats x 2 signs x 4 levels, 20 samples each, 0.2 s closed either side
    assert block.size == 3 * 8 * 2 * 4 * 20 + 400
    levels = np.abs(block[200:-200])
    assert set(np.round(levels, 6)) == {0.2, 0.25, 0.3, 0.4, 0.55, 0.9}
    mid = np.full(block.size, 0.5)
    assert fast_changes(block, [mid, mid], 1e-3).size == 3 * 8 * 2 * 4 + 1  # and the close


def test_valve_spool_from_the_block_programme(tmp_path, instant_plant):
    frequency, damping, delay = 25.0, 0.5, 2
    truth = with_values(preset("sobczyk2016"), KEYS, [frequency, damping, delay, 150.0])
    run_scenario(truth, scenarios.valve_test(), tmp_path / "run", seed=1)
    out = tmp_path / "plant.toml"
    result = identify_valve([tmp_path / "run" / "log.mcap"], plant=instant_plant, out=out)
    assert result.spool.identified, result.spool.reason
    f, z, limit, d = result.spool.parameters
    assert f.value == pytest.approx(frequency, rel=0.10)
    assert z.value == pytest.approx(damping, rel=0.10)
    assert d.value == delay
    assert not limit.identified and "no step reaches a rate limit" in limit.reason
    assert limit.value == float("inf")  # the base's (none)
    written = load_setup(out)
    assert written.plant.valve.spool_frequency == f.value
    assert written.plant.sensors.loop_delay == delay
    assert written.plant.valve.spool_rate_limit == float("inf")
    assert not any("spool dynamics not determined" in w for w in result.warnings)
    assert any(w.startswith("valve.spool_rate_limit is not determined") for w in result.warnings)
    rows = {row[0]: row for row in spool_rows(result.spool)}  # the valve report's table
    assert rows["valve.spool_rate_limit"][1:4] == ["inf", "1/s", "-"]
    assert rows["valve.spool_rate_limit"][4].startswith("not determined (no step reaches a rate limit")
    assert rows["valve.spool_frequency"][4] == "identified"


def test_valve_spool_not_determined_on_slow_steps(tmp_path, instant_plant):
    """Every step of the programme low-passed at 2 Hz: no fast change, the base is kept."""
    truth = with_values(preset("sobczyk2016"), KEYS, [25.0, 0.5, 2, 150.0])
    program = scenarios.valve_test(spool_steps=())
    b, a = signal.butter(2, 2.0 * 2 * 1e-3)
    references = program.references.copy()
    references[:, 0] = signal.lfilter(b, a, references[:, 0])
    run_scenario(truth, dataclasses.replace(program, references=references), tmp_path / "run", seed=1)
    out = tmp_path / "plant.toml"
    result = identify_valve([tmp_path / "run" / "log.mcap"], plant=instant_plant, out=out)
    assert not result.spool.identified
    assert f"0 fast command changes, at least {MIN_CHANGES} needed" in result.spool.reason
    assert any("spool dynamics not determined" in w for w in result.warnings)
    assert load_setup(out).plant.valve.spool_frequency == float("inf")


def test_shipped_instant_valve_test_keeps_the_base_with_a_note(tmp_path):
    result = identify_valve([DATASETS / "valve-test" / "log.mcap"], out=tmp_path / "plant.toml")
    assert not result.spool.identified
    assert result.spool.changes < MIN_CHANGES  # its 14 steps
    assert any("spool dynamics not determined" in w and "an instant valve" in w for w in result.warnings)
    assert load_setup(tmp_path / "plant.toml").plant.valve.spool_frequency == float("inf")

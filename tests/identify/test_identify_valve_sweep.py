"""identify valve: the spool's dynamics and the loop delay from a command sweep (issue 25).

A blocked-piston log whose spool programme is a linear chirp of the command (0.3 from 15 to
60 Hz in 2 s, from mid pressures) before the valve test's flow steps, on a truth unlike the
preset's (an instant valve, no delay): a spool of 45 Hz, damping 0.6, 1 period of delay. The
sweep's 30 ms windows are compared (:func:`~lugretool.identify.spoolsteps.sweep_windows`), and
the acceptance of issue 25 is the bandwidth within 10 %. The same chirp from 0.5 to 3 Hz, well
below the spool's bandwidth, has no such window: the base is kept with a note.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal

from lugretool.identify.greybox import with_values
from lugretool.identify.spoolfit import fit_spool, spool_runs
from lugretool.identify.spoolsteps import WINDOW, sweep_windows
from lugretool.identify.valve import identify_valve
from lugretool.params import PLANT_GROUPS, load_setup, preset, save_setup
from lugretool.sim import scenarios
from lugretool.sim.protocol import run_scenario
from lugretool.sim.run import simulate

KEYS = ["valve.spool_frequency", "valve.spool_damping", "sensors.loop_delay", "valve.spool_rate_limit"]
PERIOD = 1e-3


def chirp_test(low: float, high: float, duration: float = 2.0, amplitude: float = 0.3) -> scenarios.Scenario:
    """0.2 s closed, a linear chirp of the command from ``low`` to ``high`` [Hz] over
    ``duration`` [s], 0.2 s closed, then the valve test's flow steps (held 0.4 s)."""
    plain = scenarios.valve_test(spool_steps=(), step_time=0.4)
    t = np.arange(0.0, duration, PERIOD)
    sweep = amplitude * np.sin(2.0 * np.pi * (low * t + (high - low) * t**2 / (2.0 * duration)))
    closed = np.zeros(int(round(0.2 / PERIOD)))
    command = np.concatenate([closed, sweep, closed, plain.references[:, 0]])
    references = np.zeros((command.size, 4))
    references[:, 0] = command
    return dataclasses.replace(plain, times=np.arange(command.size) * PERIOD, references=references)


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    """identify valve on the fast and the slow chirp, from the preset's instant valve."""
    root = tmp_path_factory.mktemp("sweep")
    base = root / "base.toml"
    save_setup(preset("sobczyk2016"), base, groups=PLANT_GROUPS)
    truth = with_values(preset("sobczyk2016"), KEYS, [45.0, 0.6, 1, float("inf")])
    out = {}
    for name, (low, high) in {"fast": (15.0, 60.0), "slow": (0.5, 3.0)}.items():
        run_scenario(truth, chirp_test(low, high), root / name, seed=3)
        plant = root / f"{name}.toml"
        out[name] = (identify_valve([root / name / "log.mcap"], plant=base, out=plant), plant)
    return out


def test_sweep_windows_of_a_chirp_and_none_of_steps():
    mid = np.full(chirp_test(15.0, 60.0).times.size, 0.5)
    width = int(round(WINDOW / PERIOD))
    found = sweep_windows(chirp_test(15.0, 60.0).references[:, 0], [mid, mid], PERIOD)
    # the whole chirp (samples 200..2200) in 30-sample windows, the first starting at sample 1
    assert found.tolist() == list(range(1 + 7 * width, 2200 - width, width))
    assert sweep_windows(chirp_test(0.5, 3.0).references[:, 0], [mid, mid], PERIOD).size == 0
    # steps, sharp (the valve test's spool block) or low-passed at 2 Hz, have none: the step path is unchanged
    steps = scenarios.valve_test().references[:, 0]
    b, a = signal.butter(2, 2.0 * 2 * PERIOD)
    for command in (steps, signal.lfilter(b, a, steps)):
        flat = np.full(command.size, 0.5)
        assert sweep_windows(command, [flat, flat], PERIOD).size == 0


def test_valve_spool_from_a_fast_chirp(fits):
    result, plant = fits["fast"]
    assert result.spool.identified, result.spool.reason
    f, z, limit, d = result.spool.parameters
    assert f.value == pytest.approx(45.0, rel=0.10)
    assert z.value == pytest.approx(0.6, rel=0.10)
    assert f.ci95[0] <= 45.0 <= f.ci95[1]
    assert z.ci95[0] <= 0.6 <= z.ci95[1]
    assert d.value == 1
    assert not limit.identified
    written = load_setup(plant)
    assert written.plant.valve.spool_frequency == f.value
    assert written.plant.valve.spool_damping == z.value
    assert written.plant.sensors.loop_delay == 1


def test_valve_spool_not_determined_on_a_slow_chirp(fits):
    result, plant = fits["slow"]
    assert not result.spool.identified
    assert "fast command changes, at least 20 needed" in result.spool.reason
    assert any("spool dynamics not determined" in w for w in result.warnings)
    written = load_setup(plant)
    assert written.plant.valve.spool_frequency == float("inf")
    assert written.plant.sensors.loop_delay == 0


@pytest.mark.slow
def test_sweep_interval_coverage():
    """At least 18 of 20 seeds (700-719) inside the 95 % intervals of frequency and damping, the
    delay (an integer, profiled) exact in all 20 (a true 95 % interval passes 18/20 with
    probability 0.92).

    Short logs: the chirp alone, 0.3 from 15 to 60 Hz in 0.7 s (23 windows of 30 ms), simulated
    from the valve test's mid pressures on the truth above, fitted from the preset's instant valve
    without delay. Measured when written: 19 and 20 of 20 inside, the delay exact 20 times.
    """
    truth = with_values(preset("sobczyk2016"), KEYS, [45.0, 0.6, 1, float("inf")])
    base = with_values(preset("sobczyk2016"), KEYS, [float("inf"), 0.7, 0, float("inf")])
    duration = 0.7
    t = np.arange(0.0, duration, PERIOD)
    references = np.zeros((t.size, 4))
    references[:, 0] = 0.3 * np.sin(2.0 * np.pi * (15.0 * t + (60.0 - 15.0) * t**2 / (2.0 * duration)))
    program = dataclasses.replace(scenarios.valve_test(), times=t.copy(), references=references)
    hits, exact = np.zeros(2, int), 0
    for seed in range(700, 720):
        d = simulate(truth, program, seed=seed).data
        runs = spool_runs("sweep", base, d["valve_command"], d["pressure_1"], d["pressure_2"])
        fit = fit_spool(runs, base)
        assert fit.identified, (seed, fit.reason)
        frequency, damping, _, delay = fit.parameters
        hits += [p.identified and p.ci95[0] <= true <= p.ci95[1] for p, true in ((frequency, 45.0), (damping, 0.6))]
        exact += delay.value == 1
    assert np.all(hits >= 18) and exact == 20, (hits, exact)

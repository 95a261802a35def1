"""identify greybox: the command-driven prediction error, the loop delay's profile, the block
jackknife intervals and their coverage.

The bench's truth differs from the preset's in every parameter fitted here (spool 40 Hz, damping
0.5, rate limit 25 /s, loop delay 2, sigma1 120; the preset has an instant valve, no delay and
sigma1 150), and every fit starts far from it on either side. Tolerances are those of the
research runs of the method (errors seen: spool frequency -0.16 %, damping -0.06 %, sigma1
+0.43 %, on a 20 s log of the same bench) with room for a shorter log.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool.cli import app
from lugretool.errors import LogError
from lugretool.identify.greybox import identify_greybox, prepare_run, with_values
from lugretool.identify.lsqfit import block_covariance
from lugretool.identify.prediction import noise_level
from lugretool.logs import read_log, write_log
from lugretool.params import PLANT_GROUPS, preset, save_setup
from lugretool.params.presets import with_gain_set
from lugretool.sim import scenarios
from lugretool.sim.protocol import run_scenario

DATASETS = Path(__file__).resolve().parents[2] / "datasets"
TRUTH_KEYS = [
    "valve.spool_frequency",
    "valve.spool_damping",
    "valve.spool_rate_limit",
    "sensors.loop_delay",
    "friction.sigma1",
]
TRUTH_VALUES = [40.0, 0.5, 25.0, 2, 120.0]


def truth_bench():
    return with_gain_set(with_values(preset("sobczyk2016"), TRUTH_KEYS, TRUTH_VALUES), 3)


@pytest.fixture(scope="module")
def bench_log(tmp_path_factory):
    """A 10 s gain-set-3 tracking run of the bench above, seed 1."""
    out = tmp_path_factory.mktemp("greybox")
    run_scenario(truth_bench(), scenarios.tracking(duration=10.0), out / "run", seed=1)
    return out / "run" / "log.mcap"


def start_plant(path: Path, keys, values) -> Path:
    save_setup(with_values(truth_bench(), keys, values), path, groups=PLANT_GROUPS)
    return path


@pytest.mark.parametrize("start", [80.0, 25.0])
def test_greybox_spool_frequency_from_both_sides(bench_log, tmp_path, start):
    plant = start_plant(tmp_path / "start.toml", ["valve.spool_frequency"], [start])
    (p,) = identify_greybox([bench_log], ["spool_frequency"], plant=plant).parameters
    assert p.identified
    assert p.value == pytest.approx(40.0, rel=0.01)
    assert p.ci95[0] <= 40.0 <= p.ci95[1]


@pytest.mark.parametrize("start", [60.0, 250.0])
def test_greybox_sigma1_from_both_sides(bench_log, tmp_path, start):
    plant = start_plant(tmp_path / "start.toml", ["friction.sigma1"], [start])
    (p,) = identify_greybox([bench_log], ["sigma1"], plant=plant).parameters
    assert p.value == pytest.approx(120.0, rel=0.03)


def test_greybox_damping_and_rate_limit_jointly(bench_log, tmp_path):
    plant = start_plant(tmp_path / "start.toml", ["valve.spool_damping", "valve.spool_rate_limit"], [0.9, 10.0])
    damping, limit = identify_greybox([bench_log], ["spool_damping", "spool_rate_limit"], plant=plant).parameters
    assert damping.value == pytest.approx(0.5, rel=0.02)
    assert limit.value == pytest.approx(25.0, rel=0.005)


def test_greybox_loop_delay_profile(bench_log, tmp_path):
    """Profiled from a start of 0 with the spool frequency fitted at each delay from 60 Hz."""
    plant = start_plant(tmp_path / "start.toml", ["sensors.loop_delay", "valve.spool_frequency"], [0, 60.0])
    out = tmp_path / "plant.toml"
    result = identify_greybox([bench_log], ["loop_delay", "spool_frequency"], plant=plant, out=out)
    delay, frequency = result.parameters
    assert delay.identified and delay.value == 2 and delay.ci95 == (2.0, 2.0)
    assert result.delay == 2
    profile = result.delay_profile
    # the neighbours lose by far more than a chi-square quantile (1e5 in the research runs)
    assert min(profile[1], profile[3]) - profile[2] > 100.0
    assert frequency.value == pytest.approx(40.0, rel=0.01)
    assert "loop_delay = 2" in out.read_text()


def test_greybox_not_determined_when_the_prediction_does_not_respond(tmp_path):
    """The shipped tracking log's valve is instant: its damping changes nothing."""
    res = CliRunner().invoke(
        app,
        ["identify", "greybox", str(DATASETS / "tracking" / "log.mcap"), "--fit", "spool_damping", "--out", "p.toml"],
    )
    assert res.exit_code == 1, res.output
    assert "does not depend on it" in res.output
    assert not (tmp_path / "p.toml").exists()


def test_greybox_finds_sigma1_of_the_shipped_tracking_log(tmp_path):
    """The failure of issue 25: from sigma1 = 100 the old re-simulation returned 100.004 with
    a 0.003 % interval. The log's truth is 150 (datasets/tracking/README.md)."""
    log = read_log(DATASETS / "tracking" / "log.mcap")
    from lugretool.params import setup_from_dict

    base = setup_from_dict({k: v for k, v in log.parameters.items() if k in PLANT_GROUPS}, preset("sobczyk2016"), "log")
    save_setup(with_values(base, ["friction.sigma1"], [100.0]), tmp_path / "start.toml", groups=PLANT_GROUPS)
    (p,) = identify_greybox([DATASETS / "tracking" / "log.mcap"], ["sigma1"], plant=tmp_path / "start.toml").parameters
    assert p.value == pytest.approx(150.0, rel=0.05)
    assert p.ci95[0] <= 150.0 <= p.ci95[1]


def test_greybox_refuses_a_log_without_a_valve_command(bench_log, tmp_path):
    log = read_log(bench_log)
    bare = dataclasses.replace(
        log, columns={k: v for k, v in log.columns.items() if k != "valve_command"}, source="bare.mcap"
    )
    with pytest.raises(LogError, match="'valve_command' is required for a grey-box fit"):
        prepare_run(bare, truth_bench())
    path = tmp_path / "bare.csv"
    write_log(bare, path, log.parameters)
    res = CliRunner().invoke(
        app, ["identify", "greybox", str(path), "--fit", "sigma1", "--out", str(tmp_path / "p.toml")]
    )
    assert res.exit_code == 1, res.output
    assert "valve_command" in res.output


def test_noise_level_of_white_noise_on_a_slow_signal():
    """1.4826 MAD(second differences) / sqrt(6) is the standard deviation of white noise."""
    rng = np.random.default_rng(5)
    t = np.arange(20000) * 1e-3
    values = 0.4 * np.sin(2 * t) + 300.0e-6 * rng.standard_normal(t.size)
    assert noise_level(values) == pytest.approx(300.0e-6, rel=0.03)


def test_block_covariance_is_the_leave_one_block_out_jackknife_of_a_linear_fit():
    """For linear least squares the one-step leave-one-block-out estimate is exact: the
    covariance equals (G - 1) / G times the scatter of the G refits without one block."""
    rng = np.random.default_rng(2)
    n, k, size = 240, 3, 12
    x = np.column_stack([np.ones(n), rng.standard_normal(n), np.linspace(0, 1, n)])
    blocks = np.arange(n) // size
    noise = rng.standard_normal(n) + np.repeat(rng.standard_normal(n // size), size)  # correlated in a block
    y = x @ np.array([1.0, -2.0, 0.5]) + noise
    theta = np.linalg.lstsq(x, y, rcond=None)[0]
    residuals = x @ theta - y  # the optimizer's sign: r = f(theta), J = dr/dtheta = x
    cov, dof = block_covariance(x, residuals, blocks)
    refits = np.array([np.linalg.lstsq(x[blocks != g], y[blocks != g], rcond=None)[0] for g in range(n // size)])
    centred = refits - refits.mean(axis=0)
    expected = (n // size - 1) / (n // size) * centred.T @ centred
    assert dof == n // size - 1
    np.testing.assert_allclose(cov, expected, rtol=1e-10, atol=1e-14)
    assert cov.shape == (k, k)


@pytest.mark.slow
def test_greybox_interval_coverage(tmp_path):
    """Issue 25 item 5: the 95 % intervals of the spool frequency and sigma1 contain the truth in
    at least 90 % of 20 seeded repetitions (10 s gain-set-3 runs of the bench above, seeds 1-20,
    each fitted from 60 Hz and 90 N s/m; 20 blocks of 0.5 s each, the fewest that give an
    interval)."""
    truth = truth_bench()
    keys, values = ["valve.spool_frequency", "friction.sigma1"], np.array([40.0, 120.0])
    plant = start_plant(tmp_path / "start.toml", keys, [60.0, 90.0])
    inside = np.zeros(2, int)
    seeds = range(1, 21)
    for seed in seeds:
        run_scenario(truth, scenarios.tracking(duration=10.0), tmp_path / f"s{seed}", seed=seed)
        result = identify_greybox([tmp_path / f"s{seed}" / "log.mcap"], keys, plant=plant, keep_undetermined=True)
        lows = np.array([p.ci95[0] for p in result.parameters])
        highs = np.array([p.ci95[1] for p in result.parameters])
        assert all(math.isfinite(v) for v in (*lows, *highs))
        inside += (lows <= values) & (values <= highs)
    assert np.all(inside >= 0.9 * len(seeds)), inside

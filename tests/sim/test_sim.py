"""The simulated bench: kernel against the scipy reference, convergence, divergence, scenarios."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest

from lugretool.commands.simulate import simulate_command
from lugretool.errors import SimulationError, UsageError
from lugretool.params import preset
from lugretool.report.simreport import write_simulation_report
from lugretool.sim import scenarios
from lugretool.sim.findings import format_finding
from lugretool.sim.inputs import initial_plant_state
from lugretool.sim.protocol import run_protocol
from lugretool.sim.reference import reference_trajectory
from lugretool.sim.run import replace_substeps, simulate


@pytest.fixture(scope="module")
def setup():
    return preset("sobczyk2016")


def _with_friction_model(setup, model):
    friction = dataclasses.replace(setup.plant.friction, model=model)
    return dataclasses.replace(setup, plant=dataclasses.replace(setup.plant, friction=friction))


def test_kernel_matches_solve_ivp_reference_over_10_s(setup):
    """Issue 3: position within 1e-6 m and pressures within 1 Pa over 10 s at default substeps.

    The reference is solve_ivp (DOP853, rtol 1e-11) integrating the same plant under the
    kernel's recorded command sequence, zero-order hold over each 1 ms period.
    """
    scenario = scenarios.tracking(duration=10.0)
    result = simulate(setup, scenario, seed=3)
    states = reference_trajectory(setup, result["valve_command"], initial_plant_state(setup, scenario.initial_position))
    assert np.max(np.abs(states[:-1, 0] - result["true_position"])) < 1e-6
    assert np.max(np.abs(states[:-1, 2] - result["true_pressure_1"])) < 1.0
    assert np.max(np.abs(states[:-1, 3] - result["true_pressure_2"])) < 1.0
    # the run is not trivial: uncompensated (t < 15 s), the piston still travels over 0.4 m
    assert np.ptp(result["true_position"]) > 0.4


def _pressure_errors_at_substeps(setup, scenario, substeps=(1, 2, 4)):
    """Largest |p1 - reference| of ideal-sensor runs at each substep count [Pa] (the command
    sequences are then comparable), and the reference states of the last run."""
    errors = []
    for count in substeps:
        result = simulate(replace_substeps(setup, count), scenario, noise=False)
        states = reference_trajectory(
            setup, result["valve_command"], initial_plant_state(setup, scenario.initial_position)
        )
        errors.append(np.max(np.abs(states[:-1, 2] - result["true_pressure_1"])))
    return errors, states


def test_rk4_converges_at_fourth_order(setup):
    """Halving the RK4 step divides the global error by about 2^4 = 16 (smooth plant: the
    continuous friction model, ideal sensors so that the command sequences are comparable)."""
    errors, _ = _pressure_errors_at_substeps(
        _with_friction_model(setup, "continuous"), scenarios.tracking(duration=2.0)
    )
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(10.0 < ratio < 24.0 for ratio in ratios), ratios


def test_rk4_keeps_fourth_order_across_reversals(setup):
    """The original LuGre model's bristle rate (8) has |v|: it kinks where the piston reverses.
    The kernel steps to each reversal, so halving the step still divides the global error by
    about 16 (15.9 and 16.0 measured); stepping across, it was 3.0 and 5.0 on this run."""
    assert setup.plant.friction.model == "lugre"
    errors, states = _pressure_errors_at_substeps(setup, scenarios.tracking(duration=2.0))
    assert np.any(np.diff(np.sign(states[:, 1])) != 0)  # the piston reverses
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(10.0 < ratio < 24.0 for ratio in ratios), ratios


def test_illinois_update_by_hand():
    """The reversal search's bracket update on v(s) = s^2 - 0.25 over [0, 1] (root 0.5), by hand:
    regula falsi gives s = 0.25 (v = -0.1875), then s = 0.375 / 0.9375 = 0.4 (v = -0.09); lo
    moved twice, so the value kept at hi is halved, 0.75 -> 0.375."""
    from lugretool.sim.plant import _illinois

    update = _illinois.py_func
    first = update(0.25, -0.1875, 0.0, -0.25, 1.0, 0.75, 0)
    assert first == (0.25, -0.1875, 1.0, 0.75, 1)
    trial = (first[0] * first[3] - first[2] * first[1]) / (first[3] - first[1])
    assert trial == pytest.approx(0.4, abs=1e-15)
    second = update(trial, trial**2 - 0.25, *first[:4], first[4])
    assert second[2:] == (1.0, 0.375, 1) and second[0] == trial
    # the far end moves: the kept value at lo is halved if lo was kept the time before
    assert update(0.6, 0.11, 0.4, -0.09, 1.0, 0.375, -1) == (0.4, -0.045, 0.6, 0.11, -1)


def test_divergence_stops_with_time_and_state(setup):
    """Bristles of 1e9 N/m on 3.66 kg oscillate at sqrt(1e9/3.66) = 1.65e4 rad/s; one RK4 step
    of 1 ms (omega h = 16.5, beyond RK4's stability limit of about 2.8) blows up. The run must
    stop with an error that gives the simulated time and the state, not write NaN."""
    stiff = dataclasses.replace(setup.plant.friction, sigma0=1e9, sigma1=0.0)
    bad = replace_substeps(dataclasses.replace(setup, plant=dataclasses.replace(setup.plant, friction=stiff)), 1)
    with pytest.raises(SimulationError, match=r"diverged at t = \d+\.\d+ s: position .* pressure_1"):
        simulate(bad, scenarios.tracking(duration=5.0), noise=False)


def test_runs_are_deterministic_for_a_seed(setup):
    scenario = scenarios.tracking(duration=1.0)
    a = simulate(setup, scenario, seed=7)
    b = simulate(setup, scenario, seed=7)
    c = simulate(setup, scenario, seed=8)
    for name in a.data:
        np.testing.assert_array_equal(a[name], b[name])
    assert not np.array_equal(a["position"], c["position"])
    frame = a.to_pandas()
    assert frame.index.name == "time" and "sigma1_hat" in frame.columns


def test_sensor_model(setup):
    """Quantization 1/65536 m and 2e-5 m rms noise on position, 300 Pa rms on pressures
    (docs/model.md section 5): the measured-minus-true residuals have those statistics."""
    result = simulate(setup, scenarios.tracking(duration=4.0), seed=1)
    position_residual = result["position"] - result["true_position"]
    pressure_residual = result["pressure_1"] - result["true_pressure_1"]
    # noise 2e-5 plus uniform quantization error of variance step^2/12
    expected = np.hypot(2e-5, (1 / 65536) / np.sqrt(12))
    assert np.std(position_residual) == pytest.approx(expected, rel=0.05)
    assert np.std(pressure_residual) == pytest.approx(300.0, rel=0.05)
    steps = result["position"] * 65536
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    ideal = simulate(setup, scenarios.tracking(duration=1.0), noise=False)
    np.testing.assert_array_equal(ideal["position"], ideal["true_position"])


def test_schedule_modes_and_frozen_estimates(setup):
    """Paper's schedule: mode 0 before 15 s, 1 until 30 s, 2 after; estimates move only in 2."""
    result = simulate(setup, scenarios.tracking(duration=32.0), seed=0)
    t, mode = result.time, result["mode"]
    assert np.all(mode[t < 15.0] == 0) and np.all(mode[(t >= 15.0) & (t < 30.0)] == 1)
    assert np.all(mode[t >= 30.0] == 2)
    before = t <= 30.0
    for name, initial in zip(("sigma0_hat", "sigma1_hat", "sigma2_hat"), (4500.0, 93.1, 89.9), strict=True):
        assert np.all(result[name][before] == initial)
        assert result[name][-1] != initial


def test_friction_sweep_holds_the_fast_plateaus(setup):
    scenario = scenarios.friction_sweep(speeds=(0.05, 0.2))
    result = simulate(setup, scenario, seed=0)
    for start, stop in scenario.segments:
        settled = slice(start + (stop - start) // 3, stop)
        target = scenario.references[start, 1]
        assert np.mean(result["true_velocity"][settled]) == pytest.approx(target, rel=0.02)


def test_valve_test_keeps_the_piston_blocked(setup):
    scenario = scenarios.valve_test(commands=(0.3, 1.0))
    result = simulate(setup, scenario, seed=0)
    assert np.all(result["true_velocity"] == 0.0)
    assert np.all(result["true_position"] == 0.5)
    air, cyl = setup.plant.air, setup.plant.cylinder
    # The cut-offs (fill stops at Ps, exhaust at P0) switch the flow off discontinuously, so a
    # fixed step can overshoot by at most one substep of the largest flow there:
    # h r R T qmax fp(pb) / V with fp <= 1.1 for the paper's cubics at pb = 0 or 1.
    h = setup.controller.control_period / setup.simulation.substeps
    volume = cyl.dead_volume_1 + cyl.area * 0.5
    overshoot = h * air.heat_ratio * air.gas_constant * air.temperature * 7e-3 * 1.1 / volume
    for name in ("true_pressure_1", "true_pressure_2"):
        p = result[name]
        assert air.atmospheric_pressure - overshoot < p.min()
        assert p.max() < air.supply_pressure + overshoot
        # full opening drives each chamber close to both supply and atmosphere
        assert p.max() > 0.95 * air.supply_pressure
        assert p.min() < 1.1 * air.atmospheric_pressure


def test_smoothed_step_derivatives_are_consistent():
    """Each reference column is the time derivative of the previous one, and the jerk stays
    bounded. The filter w^4/(s+w)^4 makes the k-th derivative of a step h at most of order
    w^k h; a central difference errs by at most dt times the next derivative's bound."""
    dt, w, h = 1e-3, 8.0, 0.6
    times = np.arange(0.0, 6.0, dt)
    ref = scenarios.smoothed_steps(times, [0.2, 0.8], hold_time=3.0, bandwidth=w)
    for i in range(3):
        np.testing.assert_allclose(np.gradient(ref[:, i], times)[5:-5], ref[5:-5, i + 1], atol=dt * w ** (i + 2) * h)
    assert np.abs(ref[:, 3]).max() < w**3 * h
    assert ref[-1, 0] == pytest.approx(0.8, abs=1e-6)


def test_protocol_writes_logs_metrics_and_report(setup, tmp_path):
    outcome = run_protocol(setup, tmp_path, gain_sets=[1, 5], duration=32.0, log_format="csv")
    assert outcome.report is None and not (tmp_path / "report.html").exists()  # the library writes no report
    write_simulation_report(outcome, figures="png")
    assert outcome.report == tmp_path / "report.html"
    summary = json.loads((tmp_path / "metrics.json").read_text())
    assert set(summary["runs"]) == {"1", "5"}
    result = outcome.results[5]
    error = result["position"] - result["position_ref"]
    first = error[result.time < 15.0]
    window = summary["runs"]["5"]["windows"][0]
    assert window["peak_error"] == pytest.approx(np.abs(first).max(), rel=1e-12)
    assert window["rms_error"] == pytest.approx(np.sqrt(np.mean(first**2)), rel=1e-12)
    assert window["mean_sigma1_hat"] == pytest.approx(93.1, rel=1e-12)
    html = (tmp_path / "report.html").read_text()
    assert "Stability conditions (33)" in html and "data:image/" not in html  # static figures are linked
    assert html.index("The answer first") < html.index("Scenario: ")  # the report leads with the answer
    # the interactive figures: the windows, then the 8 linked panels of each gain set
    assert html.count("data-figure=") == 1 + 2 and html.count("<a href='figures/") == 1 + 2 + 2
    md = (tmp_path / "report.md").read_text()
    assert list((tmp_path / "figures").glob("tracking.*")) == [tmp_path / "figures" / "tracking.png"]
    assert "](figures/tracking.png)" in md and "](figures/command_pressures_5.png)" in md
    assert (tmp_path / "gain_set_5" / "log.csv").exists()
    holds = {f["finding"]: f["holds"] for f in outcome.findings}
    assert isinstance(holds["without compensation, stiction stops the piston short at reversals"], bool)
    # 32 s give no 15 s window in the adaptive phase (from 30 s; 15-32 s is one merged window) and
    # 2 s of adaptation: the findings about the adaptive phase are "not judged", not called false
    for name in holds:
        if "adaptation" in name or "monotonically" in name or "gain set 5" in name:
            assert holds[name] is None, name
    assert "<td>not judged</td>" in html and "| not judged |" in (tmp_path / "report.md").read_text()
    line = format_finding(next(f for f in outcome.findings if "monotonically" in f["finding"]))
    assert line == "sigma1_hat rises: not judged: fewer than two 15 s windows lie in the adaptive phase"
    assert all(len(format_finding(f)) <= 100 for f in outcome.findings)  # the report has the details
    leftovers = [p for p in tmp_path.rglob("*") if p.name.startswith(".")]
    assert not leftovers  # no temporary files left behind


def test_stability_condition_by_hand():
    """(33) at v = 0.1 m/s for the bench truth: S2/(2g) = v S0 sigma0 / (2 F(v))."""
    from lugretool.metrics import stability_conditions

    v, sigma0, sigma1, fc, fs, vs, kv, mu0 = 0.1, 5e4, 150.0, 64.3, 75.0, 0.02, 1000.0, 10.0
    s0 = 2 / np.pi * np.arctan(kv * v)
    stribeck = fc + (fs - fc) * np.exp(-((v / vs) ** 2))
    needed = sigma1 * (v * s0 * sigma0 / (2 * stribeck) - mu0)
    out = stability_conditions(np.array([v, -v, 0.0]), sigma0, sigma1, fc, fs, vs, kv, mu0, 10.0)
    assert out["damping_gain_needed"] == pytest.approx(needed, rel=1e-12)
    assert out["observer_gain_bound"] == pytest.approx(2 * sigma0 / sigma1)
    assert out["damping_condition_holds"] is False and out["observer_condition_holds"] is True


def test_simulate_command_rejects_bad_usage(tmp_path):
    with pytest.raises(UsageError, match="gain set 7"):
        simulate_command(tmp_path, gain_set="7", duration=1.0)
    with pytest.raises(UsageError, match="unknown scenario"):
        simulate_command(tmp_path, scenario="nope")
    assert not any(tmp_path.iterdir())


def test_cli_simulate_smoke(tmp_path):
    from typer.testing import CliRunner

    from lugretool.cli import app

    runner = CliRunner()
    ok = runner.invoke(
        app,
        ["simulate", "--gain-set", "2", "--duration", "2", "--log-format", "parquet", "--out", str(tmp_path / "run")],
    )
    assert ok.exit_code == 0, ok.output
    assert (tmp_path / "run" / "report.html").exists()
    bad = runner.invoke(app, ["simulate", "--gain-set", "9", "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "gain set 9" in bad.output
    missing = runner.invoke(app, ["simulate", "--plant", str(tmp_path / "none.toml"), "--out", str(tmp_path / "y")])
    assert missing.exit_code == 1 and "none.toml" in missing.output


def test_parallel_gain_sets_equal_serial_ones(setup, tmp_path, cluster_address):
    """Gain sets on a two-process cluster reached by address, and on the local scheduler's
    cluster of two threads (what --jobs 2 starts): for a seed the results are the same."""
    schedulers = {"serial": ("serial", None), "parallel": (cluster_address, None), "threaded": ("local", 2)}
    runs = {
        name: run_protocol(
            setup,
            tmp_path / name,
            gain_sets=[1, 2],
            duration=2.0,
            log_format="parquet",
            scheduler=scheduler,
            workers=workers,
        )
        for name, (scheduler, workers) in schedulers.items()
    }
    for number in (1, 2):
        for name in ("position", "valve_command", "sigma1_hat"):
            for other in ("parallel", "threaded"):
                np.testing.assert_array_equal(runs["serial"].results[number][name], runs[other].results[number][name])


def test_a_five_second_run_does_not_judge_the_reversals(setup, tmp_path):
    """5 s: 1.86 s after the first cycle's start-up (pi s) is not one reference cycle (pi s), so
    "largest errors at reversals" is not judged (it was judged no); one gain set's shortfall
    reads as one number, not "31.9 to 31.9 mm"."""
    outcome = run_protocol(setup, tmp_path, gain_sets=[1], duration=5.0, log_format="csv")
    by_name = {f["finding"]: f for f in outcome.findings}
    reversals = by_name["largest errors occur at reversals"]
    assert reversals["holds"] is None
    # judged in each phase apart: none of the 5 s run's phases holds a cycle after its start-up
    assert reversals["simulated"] == "not judged: no phase of the schedule lasts two reference cycles"
    short = by_name["without compensation, stiction stops the piston short at reversals"]["simulated"]
    assert re.fullmatch(r"turning points short by -?\d+\.\d mm \(no-compensation phase\)", short), short


def test_simulated_mcap_logs_start_on_a_fixed_date(setup, tmp_path):
    """An MCAP log of a run starts at 2016-01-01T00:00:00Z (1451606400 s since 1970), stored as
    the run's start_time; the CSV of the same run keeps its time from 0 s; both hold the same
    samples at the same times from their start."""
    import datetime

    from lugretool.logs import read_log
    from lugretool.sim.protocol import SIMULATED_START_NS

    run_protocol(setup, tmp_path / "m", gain_sets=[1], duration=1.0, log_format="mcap")
    run_protocol(setup, tmp_path / "c", gain_sets=[1], duration=1.0, log_format="csv")
    mcap, csv = (
        read_log(tmp_path / "m" / "gain_set_1" / "log.mcap"),
        read_log(tmp_path / "c" / "gain_set_1" / "log.csv"),
    )
    assert SIMULATED_START_NS == 1_451_606_400_000_000_000
    start = datetime.datetime.fromtimestamp(mcap.time_ns[0] // 10**9, datetime.UTC)
    assert (
        start.isoformat() == "2016-01-01T00:00:00+00:00" == mcap.parameters["run"]["start_time"].replace("Z", "+00:00")
    )
    assert csv.time_ns[0] == 0 and "start_time" not in csv.parameters["run"]
    np.testing.assert_array_equal(mcap.time_ns - mcap.time_ns[0], csv.time_ns)
    for name in csv.columns:
        np.testing.assert_array_equal(mcap[name], csv[name])


def test_a_span_whose_ends_round_alike_reads_as_one_number():
    """The stiction finding's brief read "32-32 mm short" when every gain set fell 32 mm short."""
    from lugretool.sim.findings import _whole_span

    assert _whole_span(31.6, 32.4) == "32"
    assert _whole_span(28.2, 31.9) == "28-32"

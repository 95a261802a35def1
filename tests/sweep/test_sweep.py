"""Sweeps: spec parsing, the runs it makes, the tidy table, sensitivities, and results that are
bit-identical on the serial scheduler, a local Dask cluster and a cluster reached by address."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from lugretool.cli import app
from lugretool.executor import executor
from lugretool.params.presets import GAIN_SETS
from lugretool.report.sweepreport import write_sweep_report
from lugretool.sim import scenarios
from lugretool.sim.run import simulate
from lugretool.sim.runmetrics import run_metrics
from lugretool.sweep.entries import base_setup
from lugretool.sweep.run import run_one, run_sweep, sweep_table, sweep_tasks
from lugretool.sweep.sensitivity import answer, bin_label, metric_columns, sensitivity_table, summary_lines
from lugretool.sweep.spec import SpecError, load_spec, run_points, setup_for

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sweeps" / "paper-realism.toml"

TINY = """
question = "tiny"
[run]
duration = 2.0
[grid]
gain_set = [1, 5]
sensors.cutoff_frequency = [24.0, 60.0]
[monte_carlo]
samples = 2
seed = 7
sensors.pressure_noise = { distribution = "uniform", low = 100.0, high = 1000.0 }
[[target]]
name = "small error"
metric = "peak_error"
max = 1.0
"""


def write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return load_spec(write(tmp_path_factory.mktemp("tiny"), TINY))


@pytest.fixture(scope="module")
def serial(tiny, tmp_path_factory):
    outcome = run_sweep(tiny, tmp_path_factory.mktemp("serial"), scheduler="serial")
    write_sweep_report(outcome)
    return outcome


# ---------------------------------------------------------------------------------------------
# the spec


def test_grid_times_samples_with_the_last_axis_fastest(tiny):
    points = run_points(tiny)
    assert len(points) == 2 * 2 * 2
    draws = np.random.default_rng(7).uniform(100.0, 1000.0, 2)  # the documented draw, by hand
    expected = [
        (g, c, float(d)) for g in (1, 5) for c in (24.0, 60.0) for d in draws
    ]  # grid in file order, samples innermost
    got = [
        (p.values["gain_set"], p.values["sensors.cutoff_frequency"], p.values["sensors.pressure_noise"]) for p in points
    ]
    assert got == expected
    assert [p.index for p in points] == list(range(8))


def test_ranges_and_distributions(tmp_path):
    spec = load_spec(
        write(
            tmp_path,
            """
[grid]
sensors.cutoff_frequency = { start = 10.0, stop = 40.0, num = 4 }
"sensors.position_noise" = { start = 1e-6, stop = 1e-4, num = 3, scale = "log" }
[monte_carlo]
samples = 3
seed = 11
friction.sigma1 = { distribution = "normal", mean = 150.0, std = 10.0 }
plant.sensors.pressure_noise = { distribution = "lognormal", median = 500.0, sigma = 0.5 }
""",
        )
    )
    assert spec.grid[0].values == (10.0, 20.0, 30.0, 40.0)
    assert spec.grid[1].name == "sensors.position_noise"  # a quoted dotted key reads as a nested one
    np.testing.assert_allclose(spec.grid[1].values, (1e-6, 1e-5, 1e-4), rtol=1e-12)
    assert [d.name for d in spec.distributions] == ["friction.sigma1", "sensors.pressure_noise"]  # plant. dropped
    rng = np.random.default_rng(11)  # draws in file order from one generator, as documented
    sigma1 = rng.normal(150.0, 10.0, 3)
    noise = rng.lognormal(np.log(500.0), 0.5, 3)
    points = run_points(spec)
    assert len(points) == 4 * 3 * 3
    assert [p.values["friction.sigma1"] for p in points[:3]] == list(sigma1)
    assert [p.values["sensors.pressure_noise"] for p in points[:3]] == list(noise)


def test_any_parameter_of_the_file_by_name(tmp_path):
    """Nested records and tuples need no code: every key of a parameter file can be swept."""
    spec = load_spec(
        write(
            tmp_path,
            """
[grid]
gain_set = [5]
valve.fill_1.max_flow = [0.005]
controller.lower_bounds = [[1.0, 2.0, 3.0]]
controller.damping_gain = [12.5]
simulation.substeps = [3]
""",
        )
    )
    (point,) = run_points(spec)
    setup = setup_for(spec, base_setup(spec), point)
    assert setup.plant.valve.fill_1.max_flow == 0.005
    assert setup.plant.valve.exhaust_1.max_flow == 7.0e-3  # the preset's, untouched
    assert setup.controller.lower_bounds == (1.0, 2.0, 3.0)
    assert setup.simulation.substeps == 3
    # the gain set is applied first (Table 1, set 5: lambda 90), then the swept KD over it
    assert setup.controller.sliding_gain == GAIN_SETS[4][0] == 90.0
    assert setup.controller.damping_gain == 12.5


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "[grid]\nsensors.cutoff = [1.0]",
            r"sensors.cutoff is not a parameter; expected one of .*sensors.cutoff_frequency",
        ),
        ("[grid]\nsensors.cutoff_frequency = [-5.0]", r"sensors.cutoff_frequency -5 Hz must be a finite number > 0"),
        ("[grid]\nsensors = [1.0]", r"sensors is a group"),
        ("[grid]\ngain_set = [6]", r"gain_set 6 must be one of 1..5"),
        ("[grid]\nx.y = { start = 1.0, stop = 2.0 }", r"a range needs 'num'"),
        ("[grid]\nfriction.sigma1 = { distribution = 'uniform', low = 1.0, high = 2.0 }", r"belong in \[monte_carlo\]"),
        ("[monte_carlo]\nsamples = 2\nfriction.sigma1 = [1.0]", r"must be a distribution"),
        ("[monte_carlo]\nsamples = 2\nfriction.sigma1 = { distribution = 'beta', a = 1 }", r"'beta' must be one of"),
        ("[monte_carlo]\nfriction.sigma1 = { distribution = 'normal', mean = 1.0, std = 1.0 }", r"needs samples >= 1"),
        (
            "[monte_carlo]\nsamples = 1\nfriction.sigma1 = { distribution = 'uniform', low = 2.0, high = 1.0 }",
            "low < high",
        ),
        ("[run]\nscenario = 'walk'", r"scenario 'walk' must be one of tracking"),
        ("[run]\nlength = 3", r"\[run\]: unknown key 'length'"),
        ("grids = 1", r"unknown key 'grids'"),
        ("[[target]]\nname = 'a'\nmetric = 'peak_error'", r"needs min, max or both"),
        (
            "[grid]\nfriction.sigma1 = [1.0]\n[monte_carlo]\nsamples = 1\n"
            "friction.sigma1 = { distribution = 'uniform', low = 1.0, high = 2.0 }",
            "swept twice",
        ),
        ("[grid\n", "is not valid TOML"),
    ],
)
def test_bad_specs_name_the_file_and_the_key(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(SpecError, match=message) as info:
        load_spec(path)
    assert str(path) in str(info.value)
    assert info.value.exit_code == 1


def test_the_example_spec_loads(tmp_path):
    spec = load_spec(EXAMPLE)
    points = run_points(spec)
    # gain sets x cutoffs x valve bandwidths x delays x noise samples
    assert len(points) == 2 * 4 * 4 * 3 * 3
    base = base_setup(spec)
    setups = [setup_for(spec, base, point) for point in points]
    assert {s.plant.valve.spool_frequency for s in setups} == {float("inf"), 100.0, 50.0, 25.0}
    assert {s.plant.sensors.loop_delay for s in setups} == {0, 1, 3}
    assert {t.metric for t in spec.targets} == {"last_window.peak_error", "estimates.sigma1_hat.final_over_initial"}


# ---------------------------------------------------------------------------------------------
# runs and the table


def test_a_row_holds_the_runs_own_metrics(tiny, serial):
    """Row 5 (gain set 5, 24 Hz, second noise draw) against the same run made by hand."""
    row = serial.table.iloc[5]
    point = run_points(tiny)[5]
    assert (row["gain_set"], row["sensors.cutoff_frequency"]) == (5, 24.0)
    setup = setup_for(tiny, base_setup(tiny), point)
    assert setup.plant.sensors.pressure_noise == row["sensors.pressure_noise"]
    result = simulate(setup, scenarios.tracking(duration=2.0, period=1e-3), seed=0, noise=True)
    metrics = run_metrics(result, gain_set=5)
    assert row["peak_error"] == metrics["peak_error"] == np.max(np.abs(result.tracking_error))
    assert row["estimates.sigma1_hat.final"] == result["sigma1_hat"][-1]
    assert row["last_window.rms_error"] == metrics["windows"][-1]["rms_error"]
    assert row["status"] == "ok"
    assert row["finding.stiction_stops_short"] in (True, False)
    assert str(serial.table["finding.stiction_stops_short"].dtype) == "boolean"


def test_tables_on_disk_read_back_exactly(serial, tmp_path):
    out = serial.files[0].parent
    table = serial.table
    pd.testing.assert_frame_equal(pd.read_parquet(out / "runs.parquet"), table, check_exact=True)
    csv = pd.read_csv(out / "runs.csv")
    for column in ("peak_error", "estimates.sigma1_hat.final", "sensors.pressure_noise"):
        assert csv[column].tolist() == table[column].tolist()  # %.17g round-trips every double
    assert {p.name for p in serial.files} >= {"runs.parquet", "runs.csv", "sensitivity.csv", "answer.json"}
    assert (out / "report.html").read_text().count("data-figure=") >= 3  # interactive figures


def test_bit_identical_on_serial_local_and_a_cluster_address(tiny, serial):
    """The local scheduler's cluster of two threads (the one a sweep runs on), its cluster of
    two processes, then that same cluster through its tcp:// address: every table equals the
    serial one bit for bit."""
    tasks, settings = sweep_tasks(tiny)
    names = [f"run {t.index}" for t in tasks]
    with executor("local", workers=2, threads=True) as threaded:
        assert threaded.workers == 2
        threaded_table = sweep_table(settings, threaded.map(run_one, tasks, names=names))
    pd.testing.assert_frame_equal(threaded_table, serial.table, check_exact=True)
    with executor("local", workers=2) as local:
        assert local.workers == 2
        local_table = sweep_table(settings, local.map(run_one, tasks, names=names))
        with executor(local.address) as remote:
            remote_table = sweep_table(settings, remote.map(run_one, tasks, names=names))
    pd.testing.assert_frame_equal(local_table, serial.table, check_exact=True)
    pd.testing.assert_frame_equal(remote_table, serial.table, check_exact=True)


def test_a_diverged_run_is_a_row_not_an_error(tmp_path):
    # 10 g moving mass with one RK4 step per 1 ms period: the plant blows up in 2 ms
    spec = load_spec(
        write(
            tmp_path,
            "[run]\nduration = 0.5\n[grid]\nsimulation.substeps = [1]\ncylinder.moving_mass = [3.66, 0.01]\n",
        )
    )
    outcome = run_sweep(spec, tmp_path / "out", scheduler="serial")
    assert outcome.table["status"].tolist() == ["ok", "diverged"]
    assert "simulation diverged at t = 0.0020 s" in outcome.table["message"][1]
    assert np.isnan(outcome.table["peak_error"][1])


def test_a_duration_the_scenario_cannot_take_fails_before_any_run(tmp_path):
    spec = write(tmp_path, "[run]\nduration = 0.001\n[grid]\nseed = [0, 1]\n")
    with pytest.raises(SpecError, match=r"spec.toml \[run\]: duration 0.001 s is shorter than two control periods"):
        load_spec(spec)  # the file's error, found when it is read


def test_identification_scenarios_cut_to_duration(tmp_path):
    spec = load_spec(write(tmp_path, "[run]\nscenario = 'valve-test'\nduration = 1.0\n[grid]\nseed = [0, 1]\n"))
    outcome = run_sweep(spec, tmp_path / "out", scheduler="serial")
    assert outcome.table["duration"].tolist() == [1.0, 1.0]  # 1000 periods of 1 ms
    assert outcome.table["seed"].tolist() == [0, 1]


# ---------------------------------------------------------------------------------------------
# sensitivity and the answer


def test_effect_and_verdicts_on_a_table_made_by_hand(tmp_path):
    """metric = 2 a with b irrelevant: a spans the metric (effect 1), b moves nothing (effect 0)."""
    spec = load_spec(
        write(
            tmp_path,
            "[grid]\nfriction.sigma1 = [1.0, 2.0, 3.0]\nfriction.sigma2 = [5.0, 6.0]\n"
            "[[target]]\nname = 'big'\nmetric = 'm'\nmin = 4.0\n",
        )
    )
    settings = [
        {"run": i, "gain_set": 1, "seed": 0, "friction.sigma1": a, "friction.sigma2": b}
        for i, (a, b) in enumerate((a, b) for a in (1.0, 2.0, 3.0) for b in (5.0, 6.0))
    ]
    rows = [
        {"status": "ok", "message": "", "m": 2.0 * s["friction.sigma1"], "f": s["friction.sigma1"] > 1.5}
        for s in settings
    ]
    table = sweep_table(settings, rows)
    sens = sensitivity_table(table, ["friction.sigma1", "friction.sigma2"], spec).set_index(["metric", "parameter"])
    assert sens.loc[("m", "friction.sigma1"), "effect"] == 1.0
    assert sens.loc[("m", "friction.sigma2"), "effect"] == 0.0
    assert sens.loc[("m", "friction.sigma1"), "rank_correlation"] == pytest.approx(1.0, abs=1e-12)
    # the finding f holds for a in {2, 3}: shares 0, 1, 1 over a's levels, spread 1
    assert sens.loc[("f", "friction.sigma1"), "effect"] == 1.0
    (entry,) = answer(table, ["friction.sigma1", "friction.sigma2"], spec)
    assert entry["share"] == pytest.approx(4 / 6)  # m >= 4 where a >= 2
    by_name = {p["parameter"]: p for p in entry["parameters"]}
    assert by_name["friction.sigma1"]["verdict"] == "decides"
    assert by_name["friction.sigma1"]["reached_at"] == ["2.0", "3.0"]
    assert by_name["friction.sigma2"]["verdict"] == "no clear effect"
    # the answer line gives the shares at the extreme levels, not a list of levels
    (line,) = summary_lines([entry])
    assert line == (
        "big (m >= 4): reached in 67 % of 6 runs; friction.sigma1 decides (0 % at 1.0, 100 % at 2.0); "
        "friction.sigma2 no clear effect"
    )


def test_echoed_inputs_tiny_differences_and_narrow_bins(tmp_path):
    """Issue 26: the gains a gain set stands for are inputs, not metrics; a 0.04 s difference on
    30 s (0.13 %) ranks below a 50 % one of equal effect; narrow Monte Carlo bins stay apart."""
    spec = load_spec(write(tmp_path, "[grid]\nfriction.sigma1 = [1.0, 2.0]\n"))
    settings = [{"run": i, "gain_set": 1, "seed": 0, "friction.sigma1": a} for i, a in enumerate((1.0, 2.0))]
    rows = [{"status": "ok", "message": "", "sliding_gain": 50.0 * a, "t": 30.0 + 0.04 * a, "m": a} for a in (1.0, 2.0)]
    table = sweep_table(settings, rows)
    assert metric_columns(table, ["friction.sigma1"]) == ["t", "m"]
    sens = sensitivity_table(table, ["friction.sigma1"], spec).set_index("metric")
    assert sens.loc["t", "effect"] == sens.loc["m", "effect"] == 1.0
    # relevance = effect * min(1, (relative difference) / 5 %): 0.04 / 30.08 / 0.05 for t
    assert sens.loc["t", "relevance"] == pytest.approx(0.04 / 30.08 / 0.05, rel=1e-12)
    assert sens.loc["m", "relevance"] == 1.0
    assert bin_label(0.00011262, 0.00011338) == "0.0001126..0.0001134"
    assert bin_label(1.0, 2.0) == "1..2"


# ---------------------------------------------------------------------------------------------
# the command


def test_cli_sweep_serial(tmp_path):
    spec = write(tmp_path, TINY.replace("samples = 2", "samples = 1"))
    result = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", "serial"])
    assert result.exit_code == 0, result.output
    assert "small error (peak_error <= 1): reached in 100 % of 4 runs" in result.output
    assert (tmp_path / "out" / "runs.csv").read_text().count("\n") == 5  # header and 4 runs
    assert "warning: 4 of 4 runs last 2 s or less and start adapting at 30 s or later" in result.output
    # the file names no preset, so sobczyk2016's controller and 15/30 s schedule, its gain sets swept
    assert (
        "controller: preset sobczyk2016, with Table 1's lambda and KD of each run's gain set (swept); "
        "schedule 15/30 s (compensation/adaptation start)"
    ) in result.output.splitlines()


def test_the_sweep_names_the_swept_controller_values(tmp_path):
    from lugretool.sweep.entries import controller_provenance

    text = TINY.replace("gain_set = [1, 5]", "controller.adaptation_start = [20.0, 25.0]")
    spec = load_spec(write(tmp_path, text.replace("[run]", "[run]\ngain_set = 3")))
    assert controller_provenance(spec)["line"] == (
        "controller: preset sobczyk2016, with the lambda and KD of Table 1's gain set 3; "
        "schedule 15/30 s (compensation/adaptation start); swept per run: controller.adaptation_start"
    )


def test_answer_json_and_report_say_the_controller_and_what_is_swept(serial):
    import html
    import json

    # TINY names no preset nor parameter file: sobczyk2016's controller (15/30 s schedule), its
    # gain sets swept (1 and 5), no controller value swept
    answer_file = next(f for f in serial.files if f.name == "answer.json")
    assert json.loads(answer_file.read_text())["controller"] == {
        "line": "controller: preset sobczyk2016, with Table 1's lambda and KD of each run's gain set (swept); "
        "schedule 15/30 s (compensation/adaptation start)",
        "origin": "preset sobczyk2016",
        "gain_set": "swept",
        "sliding_gain": None,
        "damping_gain": None,
        "compensation_start": 15.0,
        "adaptation_start": 30.0,
        "swept": ["gain_set"],
    }
    assert serial.to_dict()["controller"]["swept"] == ["gain_set"]
    said = "Controller: preset sobczyk2016, with Table 1's lambda and KD of each run's gain set (swept)"
    assert said in (serial.out / "report.md").read_text(encoding="utf-8")
    assert html.escape(said) in (serial.out / "report.html").read_text(encoding="utf-8")


def test_cli_bad_spec_is_one_line_and_exit_1(tmp_path):
    spec = write(tmp_path, "[grid]\nsensors.nope = [1.0]\n")
    result = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", "serial"])
    assert result.exit_code == 1
    assert result.output.strip().count("\n") == 0 and "sensors.nope is not a parameter" in result.output
    assert not (tmp_path / "out").exists()


def test_cli_bad_scheduler_is_exit_2(tmp_path):
    spec = write(tmp_path, TINY)
    result = CliRunner().invoke(app, ["sweep", str(spec), "--scheduler", "threads"])
    assert result.exit_code == 2
    assert "scheduler 'threads' must be serial, local" in result.output


def test_a_parameter_file_under_the_preset_relative_to_the_spec(tmp_path):
    import dataclasses

    from lugretool.params import preset, save_setup

    base = preset("sobczyk2016")
    sensors = dataclasses.replace(base.plant.sensors, damping_ratio=0.9)
    save_setup(
        base.replace(plant=dataclasses.replace(base.plant, sensors=sensors)), tmp_path / "bench.toml", ("sensors",)
    )
    spec = load_spec(write(tmp_path, "[run]\nparameters = 'bench.toml'\n[grid]\nsensors.cutoff_frequency = [30.0]\n"))
    setup = setup_for(spec, base_setup(spec), run_points(spec)[0])
    assert (setup.plant.sensors.damping_ratio, setup.plant.sensors.cutoff_frequency) == (0.9, 30.0)
    missing = write(tmp_path, "[run]\nparameters = 'nope.toml'\n[grid]\nseed = [0]\n", "missing.toml")
    with pytest.raises(SpecError, match=r"missing.toml \[run\]: .*nope.toml: cannot read parameter file"):
        load_spec(missing)


def test_runs_that_end_before_adaptation_are_named(tiny, serial, tmp_path):
    """TINY's runs last 2 s; the preset starts adapting at 30 s, so none of them adapts."""
    from lugretool.sweep.run import never_adapting

    runs = len(serial.table)
    assert serial.warnings == (
        f"{runs} of {runs} runs last 2 s or less and start adapting at 30 s or later "
        "(controller.adaptation_start): their estimates never adapt; give [run] duration past the adaptation start",
    )
    early = "[run]\nduration = 2.0\n[grid]\ncontroller.compensation_start = [0.5]\n"
    spec = load_spec(write(tmp_path, early + "controller.adaptation_start = [1.0, 2.0, 30.0]\n"))
    (line,) = never_adapting(spec, sweep_tasks(spec)[0])
    assert line.startswith("2 of 3 runs last 2 s or less and start adapting at 2 s or later")
    spec = load_spec(write(tmp_path, early + "controller.adaptation_start = [1.0, 1.5]\n"))
    assert never_adapting(spec, sweep_tasks(spec)[0]) == ()

"""Sweep files checked whole before the first run (issue 22, part 2, ``sweep SPEC.toml``): runs
counted before anything is made and refused above a limit, spec files that are not regular
TOML files, every error of the file before any work, an empty sweep, and every run's setup
built per parameter group (equal to the one built through the parameter file's dict)."""

from __future__ import annotations

import os
import tracemalloc
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hostile_peers import time_limit
from typer.testing import CliRunner

import lugretool.params.records as records
from lugretool.cli import app
from lugretool.params.presets import GAIN_SETS
from lugretool.sweep.entries import base_setup
from lugretool.sweep.run import REAL_TIME_FACTOR, estimate_line, sweep_tasks
from lugretool.sweep.runs import Runs
from lugretool.sweep.sensitivity import answer
from lugretool.sweep.spec import MAX_RUNS, RunLimitError, SpecError, load_spec, run_points, setup_for

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sweeps" / "paper-realism.toml"


def write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def sweep(*args) -> object:
    return CliRunner().invoke(app, ["sweep", *(str(a) for a in args)])


def one_line_error(result, exit_code: int = 1) -> str:
    assert result.exit_code == exit_code, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    return lines[0]


# ---------------------------------------------------------------------------------------------
# run counts


@pytest.mark.parametrize(
    "text, runs, counted",
    [
        (
            "[grid]\nsensors.cutoff_frequency = { start = 10.0, stop = 60.0, num = 1_000_000_000 }",
            10**9,
            "1000000000 grid points x 1 sample",
        ),
        (
            "[monte_carlo]\nsamples = 1_000_000_000\n"
            "friction.sigma1 = { distribution = 'uniform', low = 100.0, high = 200.0 }",
            10**9,
            "1 grid point x 1000000000 samples",
        ),
        (
            "[grid]\nsensors.cutoff_frequency = { start = 10.0, stop = 60.0, num = 100_000 }\n"
            "friction.sigma1 = { start = 100.0, stop = 200.0, num = 100_000 }",
            10**10,
            "10000000000 grid points x 1 sample",
        ),
    ],
)
def test_too_many_runs_are_refused_before_anything_is_made(tmp_path, text, runs, counted):
    """A billion runs (the grid's 7.45 GiB of values, or as many draws) and a 1e10-point grid
    product: counted, refused, with nothing allocated (tracemalloc sees numpy's arrays too)."""
    path = write(tmp_path, text)
    tracemalloc.start()
    try:
        with pytest.raises(RunLimitError) as info:
            load_spec(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert (info.value.runs, info.value.limit) == (runs, MAX_RUNS)
    assert f"asks for {runs} runs ({counted}), more than the limit of 1000000" in str(info.value)
    assert str(path) in str(info.value) and info.value.exit_code == 1
    assert peak < 20 << 20


def test_max_runs_sets_the_limit(tmp_path):
    path = write(tmp_path, "[run]\nduration = 0.5\n[grid]\nseed = [0, 1, 2]\ngain_set = [1, 5]\n")
    with pytest.raises(RunLimitError, match="asks for 6 runs"):
        load_spec(path, max_runs=5)
    assert load_spec(path, max_runs=6).runs == 6
    line = one_line_error(sweep(path, "--out", tmp_path / "out", "--scheduler", "serial", "--max-runs", "5"))
    assert line.endswith("more than the limit of 5; --max-runs 6 allows them")
    assert not (tmp_path / "out").exists()
    line = one_line_error(sweep(path, "--max-runs", "0"), exit_code=2)
    assert "--max-runs 0 must be an integer >= 1" in line


def test_the_command_line_default_is_the_library_limit():
    import inspect

    from lugretool.cli.sweep import sweep as sweep_cli

    assert inspect.signature(sweep_cli).parameters["max_runs"].default == MAX_RUNS == 1_000_000


def test_the_count_is_the_grid_times_the_samples():
    spec = load_spec(EXAMPLE)
    assert spec.runs == len(run_points(spec)) == 2 * 4 * 4 * 3 * 3


def test_the_estimate_says_what_it_is_based_on():
    # 288 runs of 120 s on 2 workers at 500x real time each: 288 * 120 / 1000 = 34.56 s
    line = estimate_line(288, 120.0, 2, "local")
    assert line.startswith("288 runs of 120 s simulated on 2 workers (local scheduler): about 35 s")
    assert f"{REAL_TIME_FACTOR:g}x real time per worker" in line and REAL_TIME_FACTOR == 500.0
    # a million runs of 300 s on one worker: 6e5 s = 6.9 days; 2000 runs of 300 s: 1200 s = 20 min
    assert "about 6.9 days" in estimate_line(10**6, 300.0, 1, "serial")
    assert "about 20 min" in estimate_line(2000, 300.0, 1, "serial")


def test_the_command_says_the_count_and_estimate_before_the_runs(tmp_path):
    path = write(tmp_path, "[run]\nduration = 0.5\n[grid]\nseed = [0, 1]\n")
    result = sweep(path, "--out", tmp_path / "out", "--scheduler", "serial")
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    estimate = "2 runs of 0.5 s simulated on 1 worker (serial scheduler): about 1 s"
    assert lines[0].startswith(estimate)  # before the progress bar's first line
    assert lines[1].startswith("runs")


# ---------------------------------------------------------------------------------------------
# every run's parameters, per group


def test_validation_builds_each_group_once_per_combination_of_its_values(tmp_path, monkeypatch):
    """200 cutoffs x 200 seeds x 2 friction values = 80000 runs: 200 sensors records and 2
    friction records are built and checked, not one setup per run."""
    calls = {"Sensors": 0, "Friction": 0}
    for name in calls:
        cls = getattr(records, name)
        original = cls.__post_init__

        def counted(self, original=original, name=name):
            calls[name] += 1
            original(self)

        monkeypatch.setattr(cls, "__post_init__", counted)
    path = write(
        tmp_path,
        "[grid]\nsensors.cutoff_frequency = { start = 10.0, stop = 60.0, num = 200 }\n"
        "seed = { start = 0, stop = 199, num = 200 }\nfriction.sigma1 = [150.0, 250.0]\n",
    )
    with pytest.raises(SpecError, match=r"run 0: seed must be an integer in 0..9223372036854775807, got 0.0"):
        load_spec(path)  # a range's points are floats: seeds are listed
    path = write(
        tmp_path,
        "[grid]\nsensors.cutoff_frequency = { start = 10.0, stop = 60.0, num = 200 }\n"
        f"seed = {list(range(200))}\nfriction.sigma1 = [150.0, 250.0]\n",
    )
    spec = load_spec(path)
    assert spec.runs == 80_000
    # one per cutoff and a few of the preset's own; one setup per run would be 80000 of each
    assert 200 <= calls["Sensors"] <= 210
    assert 2 <= calls["Friction"] <= 10


def _setups_equal_setup_for(spec) -> None:
    built = Runs(spec).setups()
    base = base_setup(spec)
    assert built == [setup_for(spec, base, point) for point in run_points(spec)]


def test_every_runs_setup_equals_the_one_built_through_the_parameter_dict(tmp_path):
    """The per-group setups against setup_for (the parameter file's own path, exact) on the
    shipped example and on a sweep that crosses the gain set with a swept controller gain,
    nested records (valve processes, the controller's friction) and draws in two groups."""
    _setups_equal_setup_for(load_spec(EXAMPLE))
    spec = load_spec(
        write(
            tmp_path,
            "[run]\ngain_set = 3\n[grid]\ngain_set = [1, 5]\ncontroller.damping_gain = [12.5, 40.0]\n"
            "valve.fill_1.max_flow = [0.005, 0.006]\nsimulation.substeps = [2, 3]\n"
            "controller.lower_bounds = [[0.0, 1.0, 0.0], [0.0, 2.0, 0.0]]\n"
            "[monte_carlo]\nsamples = 3\nseed = 4\n"
            "controller.friction.sigma1 = { distribution = 'uniform', low = 80.0, high = 120.0 }\n"
            "sensors.pressure_noise = { distribution = 'lognormal', median = 500.0, sigma = 0.5 }\n",
        )
    )
    assert spec.runs == 2 * 2 * 2 * 2 * 2 * 3
    _setups_equal_setup_for(spec)
    tasks, settings = sweep_tasks(spec)
    # run 22 = 0 * 48 + 0 * 24 + 1 * 12 + 1 * 6 + 1 * 3 + 1 (strides of the axes, samples last):
    # gain set 1, KD 12.5, fill_1 0.006, substeps 3, lower bounds [0, 2, 0], sample 1
    task, row = tasks[22], settings[22]
    assert (task.gain_set, row["controller.lower_bounds"], row["valve.fill_1.max_flow"]) == (
        1,
        "[0.0, 2.0, 0.0]",
        0.006,
    )
    assert task.setup.controller.damping_gain == 12.5 and task.setup.simulation.substeps == 3
    assert task.setup.controller.sliding_gain == GAIN_SETS[0][0]  # set 1's lambda, KD swept over it
    sigma1 = np.random.default_rng(4).uniform(80.0, 120.0, 3)[1]  # the documented draw, by hand
    assert task.setup.controller.friction.sigma1 == row["controller.friction.sigma1"] == sigma1


def test_a_record_built_for_a_run_is_the_record_its_class_builds(setup):
    """Runs builds records as their generated __init__ does, checks included: the same record
    for every record class of the preset, and the same error for an invalid value."""
    import dataclasses

    from lugretool.errors import ParameterError
    from lugretool.sweep.runs import _built, _fields

    plant = setup.plant
    for record in (plant.cylinder, plant.air, plant.valve, plant.valve.fill_1, plant.friction, plant.sensors):
        assert _built(type(record), _fields(record)) == record
    for record in (setup.controller, setup.controller.friction, setup.simulation):
        assert _built(type(record), _fields(record)) == record
    with pytest.raises(ParameterError, match="air.supply_pressure 1e\\+06 Pa must be > atmospheric_pressure"):
        _built(type(plant.air), {**_fields(plant.air), "supply_pressure": 1e6, "atmospheric_pressure": 2e6})
    with pytest.raises(ParameterError) as info:
        dataclasses.replace(plant.air, supply_pressure=1e6, atmospheric_pressure=2e6)
    assert "must be > atmospheric_pressure" in str(info.value)


# ---------------------------------------------------------------------------------------------
# errors of the file before the first run


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "[run]\nseed = 18446744073709551616\n[grid]\ngain_set = [1]",
            r"\[run\] seed must be an integer in 0..9223372036854775807",
        ),
        # past TOML's 64-bit integers: refused as the file is read, before the runs are made
        ("[grid]\nseed = [0, 18446744073709551616]", r"\[grid\] seed: 18446744073709551616 is outside the 64-bit"),
        (
            "[grid]\nsensors.cutoff_frequency = 18446744073709551616",
            r"\[grid\] sensors.cutoff_frequency: 18446744073709551616 is outside the 64-bit",
        ),
        (
            "[monte_carlo]\nseed = -1\nsamples = 1\n"
            "friction.sigma1 = { distribution = 'uniform', low = 1.0, high = 2.0 }",
            r"\[monte_carlo\] seed",
        ),
        (
            "[grid]\nseed = [0]\n[[target]]\nname = 'x'\nmetric = 'status'\nmax = 1.0",
            r"metric 'status' is a text column",
        ),
        (
            "[grid]\ncontroller.lower_bounds = [[0.0, 1.0, 0.0]]\n[[target]]\nname = 'x'\n"
            "metric = 'controller.lower_bounds'\nmax = 1.0",
            r"is swept over text or lists",
        ),
        (
            "[monte_carlo]\nsamples = 2\nfriction.sigma1 = { distribution = 'uniform', low = -1e308, high = 1e308 }",
            r"uniform from -1e\+308 to 1e\+308 is wider than a float can hold",
        ),
        ("[grid]\nfriction.sigma1 = { start = -1e308, stop = 1e308, num = 3 }", r"wider than a float can hold"),
        (
            "[grid]\nsensors.position_noise = { start = -1.0, stop = 1.0, num = 3, scale = 'log' }",
            r"a log range needs start and stop > 0",
        ),
        (
            "[monte_carlo]\nsamples = 2\nfriction.sigma1 = { distribution = 'normal', mean = 1.0, std = -1.0 }",
            r"normal needs std > 0",
        ),
        (
            "[monte_carlo]\nsamples = 2\nfriction.sigma1 = { distribution = 'lognormal', median = 0.0, sigma = 1.0 }",
            r"lognormal needs median > 0",
        ),
        ("[grid]\nsimulation.substeps = [2.0]", r"\[grid\] simulation.substeps must be an integer, got 2.0"),
        (
            "[grid]\nsensors.loop_delay = { start = 0, stop = 3, num = 4 }",
            r"sensors.loop_delay must be an integer, got 0.0",
        ),
        (
            "[monte_carlo]\nsamples = 2\nsensors.loop_delay = { distribution = 'uniform', low = 0.0, high = 3.0 }",
            r"\[monte_carlo\] sensors.loop_delay must be an integer",
        ),
        ("[grid]\nsensors.cutoff_frequency = ['fast']", r"sensors.cutoff_frequency must be a number, got 'fast'"),
        ("[grid]\nsensors.nope = [1.0]", r"sensors.nope is not a parameter"),
        (
            "[monte_carlo]\nsamples = 1\nnope.x = { distribution = 'normal', mean = 1.0, std = 1.0 }",
            r"nope.x is not a parameter",
        ),
        ("[grid]\ngain_set = [0, 1]", r"gain_set 0 must be one of 1..5"),
        ("[run]\ngain_set = 9\n[grid]\nseed = [0]", r"\[run\] gain_set must be an integer in 1..5, got 9"),
        # a combination only some runs have: Fc 70 N with Fs 65 N (runs 2, the third)
        (
            "[grid]\nfriction.coulomb_friction = [60.0, 70.0]\nfriction.static_friction = [65.0, 80.0]",
            r"run 2 \[friction\]: friction.static_friction 65 N must be >= coulomb_friction 70 N",
        ),
        # a draw far out of the sensible range: sigma1 of the nominal controller beyond its bounds
        (
            "[grid]\ncontroller.upper_bounds = [[1e9, 150.0, 1e9]]\n[monte_carlo]\nsamples = 50\nseed = 1\n"
            "controller.friction.sigma1 = { distribution = 'uniform', low = 100.0, high = 200.0 }",
            r"run \d+ \[controller\]: controller.friction.sigma1 1\d\d.* must lie within the bounds",
        ),
        ("[grid]\nplant.sensors.cutoff_frequency = [1.0]\nsensors.cutoff_frequency = [2.0]", r"swept twice"),
        ("[run]\nduration = 0.001\n[grid]\nseed = [0]", r"duration 0.001 s is shorter than two control periods"),
    ],
)
def test_every_error_of_the_file_comes_before_any_run(tmp_path, text, message, monkeypatch):
    import lugretool.sweep.run as run_module

    def never(task):  # pragma: no cover - reached only if the file's error came too late
        raise AssertionError("a run started")

    monkeypatch.setattr(run_module, "run_one", never)
    path = write(tmp_path, text)
    with pytest.raises(SpecError, match=message) as info:
        load_spec(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    line = one_line_error(sweep(path, "--out", tmp_path / "out", "--scheduler", "serial"))
    assert str(path) in line
    assert not (tmp_path / "out").exists()


def test_a_text_column_is_not_judged_as_a_number(tmp_path):
    """Left to the table (a column found to hold text only after the runs), a target is
    reported as not judgeable in the answer, not a crash that loses the runs."""
    spec = load_spec(write(tmp_path, "[grid]\nseed = [0, 1]\n[[target]]\nname = 'x'\nmetric = 'label'\nmax = 1.0\n"))
    table = pd.DataFrame({"run": [0, 1], "seed": [0, 1], "status": ["ok", "ok"], "label": ["a", "b"]})
    (entry,) = answer(table, ["seed"], spec)
    assert entry["error"] == "label holds text, not numbers or true/false"


@pytest.mark.parametrize("text", ["", "question = 'q'\n[run]\nduration = 300.0\n", "[grid]\n[monte_carlo]\n"])
def test_a_sweep_that_varies_nothing_is_an_error_saying_what_a_sweep_needs(tmp_path, text):
    path = write(tmp_path, text)
    line = one_line_error(sweep(path, "--out", tmp_path / "out", "--scheduler", "serial"))
    assert line == (
        f"error: {path} sweeps nothing: a sweep needs a [grid] of values (a parameter, gain_set or seed) "
        "and/or a [monte_carlo] of distributions"
    )
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------------------
# spec files


def _fifo(tmp_path: Path) -> Path:
    path = tmp_path / "fifo.toml"
    os.mkfifo(path)
    return path


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d: Path("/dev/zero"), r"/dev/zero: sweep file is a device; expected a regular file"),
        (_fifo, r"fifo.toml: sweep file is a FIFO \(named pipe\); expected a regular file"),
        (lambda d: d, r"sweep file is a directory"),
        (lambda d: write(d, "a = " + "[" * 5000 + "]" * 5000), r"not valid TOML: tables or arrays nested too deeply"),
        (lambda d: write(d, "[grid]\n" + ".".join(["a"] * 40) + " = [1.0]"), r"is nested deeper than any parameter"),
        (
            lambda d: write(d, '[grid]\n"sensors.cut\\u0000off" = [1.0]'),
            r"key 'sensors.cut\\x00off' holds a control character",
        ),
        (lambda d: write(d, '[grid]\n"sensors\\ncutoff" = [1.0]'), r"key 'sensors\\ncutoff' holds a control character"),
        (
            lambda d: write(d, '[run]\nparameters = "a\\u0000b.toml"\n[grid]\nseed = [0]'),
            r"\[run\] parameters holds a NUL byte",
        ),
        (
            lambda d: write(d, f'[run]\nparameters = "{"p" * 5000}.toml"\n[grid]\nseed = [0]'),
            r"\[run\] parameters 'p{40}'... is 5005 bytes long; a path has at most 4095 bytes and a file name 255",
        ),
        (lambda d: write(d, f'[run]\nparameters = "{"p" * 300}.toml"\n[grid]\nseed = [0]'), r"is 305 bytes long"),
        (lambda d: (d / "latin.toml").write_bytes(b"question = '\xe9'\n") and d / "latin.toml", r"is not UTF-8 text"),
        (
            lambda d: (d / "big.toml").write_bytes(b"#" * (5 << 20)) and d / "big.toml",
            r"larger than the 4194304-byte limit",
        ),
    ],
)
def test_spec_files_that_are_not_small_regular_toml_are_one_line_errors(tmp_path, make, message):
    path = make(tmp_path)
    with time_limit(20.0):
        with pytest.raises(SpecError, match=message) as info:
            load_spec(path)
        assert str(path) in str(info.value) and "\n" not in str(info.value) and len(str(info.value)) < 400
        one_line_error(sweep(path, "--out", tmp_path / "out", "--scheduler", "serial"))


def test_the_warm_up_compiles_both_valve_models_when_the_runs_have_both(tmp_path, monkeypatch):
    """A sweep over the spool's frequency with the instant valve among its values needs both
    signatures of the closed loop: both are compiled before the workers start (once each, with
    the first run of each); a sweep of spool valves only needs the spool's."""
    from lugretool.sweep import run as sweep_run

    compiled = []
    monkeypatch.setattr(
        "lugretool.sim.run.compile_simulator",
        lambda setup, progress=None: compiled.append(setup.plant.valve.spool_frequency),
    )
    mixed = load_spec(write(tmp_path, "[grid]\nvalve.spool_frequency = [inf, 100.0, 50.0]\nseed = [0, 1]\n"))
    sweep_run.warm_up(mixed)
    assert compiled == [np.inf, 100.0]
    compiled.clear()
    spool_only = load_spec(write(tmp_path, "[grid]\nvalve.spool_frequency = [100.0, 50.0]\n", name="spool.toml"))
    sweep_run.warm_up(spool_only)
    assert compiled == [100.0]  # not the base setup's instant valve: no run has it

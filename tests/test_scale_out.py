"""Batches of logs through the one executor (issue 15, part 3, scale-out on Dask): identify,
validate and replay give bit-identical outputs on the serial scheduler and on a real Dask
cluster (the session's LocalCluster of processes, by its tcp:// address, and the ``local``
scheduler itself, whose workers are threads here); a batch of one task starts no cluster;
``--jobs`` is a shorthand that cannot be combined with ``--scheduler``; a log that fails on a
worker is reported as in this process."""

from __future__ import annotations

import gc
import json
import os
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import lugretool.executor as executor_module
from lugretool._io import json_safe
from lugretool.cli import app
from lugretool.commands._scheduler import scheduler_options
from lugretool.commands.simulate import simulate_command
from lugretool.commands.validate import validate_command
from lugretool.errors import UsageError
from lugretool.executor import executor
from lugretool.params import preset
from lugretool.params.presets import with_gain_set
from lugretool.replay import replay_logs
from lugretool.report.replayreport import write_replay_report
from lugretool.sim import scenarios
from lugretool.sim.protocol import run_scenario

DATASETS = Path(__file__).resolve().parents[1] / "datasets"
TRACKING = DATASETS / "tracking" / "log.mcap"


def _run(*args: str):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory) -> list[Path]:
    """Two friction sweeps of the preset bench at different speeds (seeds 1 and 2): the static
    map's four parameters need the plateaus of both logs, so the joint fit sees both in order."""
    out = tmp_path_factory.mktemp("sweeps")
    paths = []
    for seed, speeds in ((1, "0.012,0.2"), (2, "0.025,0.35")):
        simulate_command(out / f"s{seed}", scenario="friction-sweep", speeds=speeds, seed=seed)
        paths.append(out / f"s{seed}" / "log.mcap")
    return paths


@pytest.fixture(scope="module")
def tracking_logs(tmp_path_factory) -> list[Path]:
    """The tracking dataset and a 6 s run of gain set 5 (seed 2, the schedule of
    datasets/tracking/controller.toml), both closed-loop runs with all three modes."""
    out = tmp_path_factory.mktemp("tracking")
    simulate_command(out, gain_set="5", duration=6.0, controller_file=DATASETS / "tracking" / "controller.toml", seed=2)
    return [TRACKING, out / "gain_set_5" / "log.mcap"]


def test_identify_friction_writes_the_same_plant_file_on_a_cluster(sweeps, cluster_address, tmp_path):
    outputs = {}
    for name, scheduler in (("serial", "serial"), ("cluster", cluster_address)):
        out = tmp_path / f"{name}.toml"
        result = _run("identify", "friction", *sweeps, "--out", out, "--scheduler", scheduler)
        assert result.exit_code == 0, result.output
        outputs[name] = out.read_bytes()
    assert outputs["cluster"] == outputs["serial"]
    # the plant file holds a fit of the plateaus of both logs (two speeds each, both directions)
    text = outputs["serial"].decode()
    assert "from log.mcap, log.mcap." in text and "identified" in text


def test_identify_friction_through_the_local_scheduler(sweeps, tmp_path):
    """The default scheduler of identify is local: a LocalCluster started for the call."""
    serial, local = tmp_path / "serial.toml", tmp_path / "local.toml"
    assert _run("identify", "friction", *sweeps, "--out", serial, "--scheduler", "serial").exit_code == 0
    result = _run("identify", "friction", *sweeps, "--out", local, "--workers", "2")
    assert result.exit_code == 0, result.output
    assert local.read_bytes() == serial.read_bytes()


def _valve_logs(out: Path) -> list[Path]:
    paths = []
    for seed, commands in ((1, "0.3,0.9"), (2, "0.5,1.0")):
        simulate_command(out / f"v{seed}", scenario="valve-test", commands=commands, seed=seed)
        paths.append(out / f"v{seed}" / "log.mcap")
    return paths


def _presliding_logs(out: Path) -> list[Path]:
    paths = []
    for seed in (1, 2):
        simulate_command(out / f"p{seed}", scenario="presliding", seed=seed)
        paths.append(out / f"p{seed}" / "log.mcap")
    return paths


def _tracking_runs(out: Path) -> list[Path]:
    setup = with_gain_set(preset("sobczyk2016"), 1)
    paths = []
    for seed in (0, 1):
        run_scenario(setup, scenarios.tracking(duration=3.0), out / f"t{seed}", seed=seed)
        paths.append(out / f"t{seed}" / "log.mcap")
    return paths


@pytest.mark.parametrize(
    "step, make_logs, options",
    [
        ("valve", _valve_logs, []),
        ("dynamic", _presliding_logs, ["--keep-undetermined"]),
        ("greybox", _tracking_runs, ["--fit", "valve.exhaust_2.max_flow", "--keep-undetermined"]),
    ],
)
def test_identify_valve_dynamic_greybox_write_the_same_plant_file_on_a_cluster(
    step, make_logs, options, cluster_address, tmp_path
):
    """Each log's preparation on the workers (flow samples; pre-sliding records and stick
    segments; a greybox run's setup, reference and recorded noise), the joint fit here."""
    logs = make_logs(tmp_path)
    outputs = {}
    for name, scheduler in (("serial", "serial"), ("cluster", cluster_address)):
        out = tmp_path / f"{name}.toml"
        result = _run("identify", step, *logs, "--out", out, *options, "--scheduler", scheduler)
        assert result.exit_code == 0, result.output
        outputs[name] = out.read_bytes()
    assert outputs["cluster"] == outputs["serial"]
    assert f"Plant identified by lugretool identify {step} from log.mcap, log.mcap." in outputs["serial"].decode()


def test_validate_gives_the_same_metrics_on_a_cluster(tracking_logs, cluster_address):
    """The metrics of validation.json (``ValidationResult.to_dict``) of each log, as JSON text."""
    reports = {}
    for name, scheduler in (("serial", "serial"), ("cluster", cluster_address)):
        outcome = validate_command(tracking_logs, scheduler=scheduler)
        assert list(outcome.results) == [str(tracking_logs[0]), str(tracking_logs[1])]
        reports[name] = [json.dumps(json_safe(r.to_dict()), indent=2) for r in outcome.results.values()]
    assert reports["cluster"] == reports["serial"]
    # two logs, two different runs: the scores differ from one log to the other
    first, second = (json.loads(text) for text in reports["serial"])
    assert first["channels"] != second["channels"]


def test_replay_gives_the_same_estimates_on_a_cluster(tracking_logs, cluster_address, tmp_path):
    laws = ["paper", "leakage"]
    serial = replay_logs(tracking_logs, preset("sobczyk2016"), laws=laws)
    clustered = replay_logs(tracking_logs, preset("sobczyk2016"), laws=laws, scheduler=cluster_address)
    write_replay_report(serial, tmp_path / "serial")
    write_replay_report(clustered, tmp_path / "cluster")
    assert list(clustered.results) == list(serial.results) == [str(p) for p in tracking_logs]
    for label, per_law in serial.results.items():
        assert list(clustered.results[label]) == list(per_law) == laws
        for law, result in per_law.items():
            for name, values in result.estimates.items():
                np.testing.assert_array_equal(clustered.results[label][law].estimates[name], values)
    assert clustered.overview == serial.overview
    for name in ("replay.json", "overview.json"):
        found = sorted(p.relative_to(tmp_path / "serial") for p in (tmp_path / "serial").rglob(name))
        assert found and found == sorted(
            p.relative_to(tmp_path / "cluster") for p in (tmp_path / "cluster").rglob(name)
        )
        for relative in found:
            assert (tmp_path / "cluster" / relative).read_text() == (tmp_path / "serial" / relative).read_text()


def _pid(_task) -> int:
    return os.getpid()


def _blas_threads(_task) -> list[int]:
    from threadpoolctl import threadpool_info

    return [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]


def test_every_task_runs_with_one_blas_thread(cluster_address):
    """In this process and on the workers alike: a long dot product that BLAS splits over
    threads sums in another order with another thread count (the validate test above)."""
    for scheduler in ("serial", cluster_address):
        with executor(scheduler) as ex:
            found = ex.map(_blas_threads, [0, 1, 2, 3])  # numpy's and scipy's BLAS, each on one thread
        assert all(threads and set(threads) == {1} for threads in found), found


def _where(_task) -> tuple[int, int]:
    return os.getpid(), threading.get_ident()


def test_a_local_cluster_of_threads_runs_in_this_process_with_one_blas_thread():
    """``threads=True`` (the sweep's and simulate's cluster): two worker threads of this process,
    BLAS on one thread while the cluster lives (set once: it is one setting per process), and
    this process's own BLAS setting back afterwards. The simulator releases the GIL, which is
    what makes the threads run side by side."""
    from lugretool.sim.kernel import closed_loop

    before = _blas_threads(None)
    with executor("local", workers=2, threads=True) as ex:
        assert ex.workers == 2
        where = ex.map(_where, range(8))
        found = ex.map(_blas_threads, range(4))
    assert {pid for pid, _ in where} == {os.getpid()}
    assert threading.get_ident() not in {thread for _, thread in where}
    assert all(threads and set(threads) == {1} for threads in found), found
    assert _blas_threads(None) == before
    assert closed_loop.targetoptions["nogil"]


_STARTED: list[int] = []


def _fail_first_else_sleep(i: int) -> int:
    """Task 0 fails at once; every other task records that it started and takes 50 ms."""
    if i == 0:
        raise ValueError("task 0 fails")
    _STARTED.append(i)
    time.sleep(0.05)
    return i


def test_a_failed_map_stops_the_batches_running_on_threads():
    """Threads cannot be killed as worker processes are: once a task has failed, the batch
    running beside it stops at its next task instead of running to its end. 160 tasks on 2
    workers go in batches of 10 (8 per worker); the batch of tasks 10-19 starts with task 0's;
    run to its end it would take 0.5 s, while task 0's error reaches the caller at once."""
    _STARTED.clear()
    gc.collect()  # an earlier test's executor, not yet collected, may still hold its events
    earlier = set(executor_module._CANCEL_EVENTS.keys())
    with executor("local", workers=2, threads=True) as ex:
        with pytest.raises(executor_module.TaskError, match="task 0 fails"):
            ex.map(_fail_first_else_sleep, range(160))
        time.sleep(0.3)  # any batch still running has gone on by now, one that stopped has not
        assert len(set(executor_module._CANCEL_EVENTS.keys()) - earlier) == 1
        assert ex.map(abs, [-1, -2]) == [1, 2]  # a new map of the same executor is not cancelled
    assert 0 < len(_STARTED) < 10, sorted(_STARTED)
    del ex
    gc.collect()
    assert not set(executor_module._CANCEL_EVENTS.keys()) - earlier  # the map's event went with its executor


def test_one_task_runs_in_this_process_whatever_the_scheduler(cluster_address, monkeypatch):
    def no_cluster(workers, threads=False):
        raise AssertionError("a LocalCluster was started for one task")

    monkeypatch.setattr(executor_module, "local_cluster", no_cluster)
    for scheduler in ("local", cluster_address):
        with executor(scheduler, tasks=1) as ex:
            assert (ex.scheduler, ex.address) == ("serial", None)
            assert ex.map(_pid, ["only"]) == [os.getpid()]
    with executor(cluster_address) as ex:  # a map of one task on a cluster runs here too
        assert ex.map(_pid, ["only"]) == [os.getpid()]
        assert set(ex.map(_pid, ["a", "b", "c", "d"])) != {os.getpid()}
    with pytest.raises(UsageError, match="workers cannot be set for the serial"):  # still checked
        with executor("serial", workers=2, tasks=1):
            pass


def test_large_tasks_go_to_a_cluster_without_a_warning(cluster_address):
    """Logs are tens of MB: Dask would warn about "a large graph" (over 10 MB) on the terminal."""
    tasks = [np.full(1_000_000, float(i)) for i in range(3)]  # 8 MB each
    with warnings.catch_warnings(record=True) as caught, executor(cluster_address) as ex:
        warnings.simplefilter("always")
        assert ex.map(np.sum, tasks) == [0.0, 1e6, 2e6]
    assert [str(w.message) for w in caught if "graph" in str(w.message)] == []


def test_one_log_on_the_default_scheduler_starts_no_cluster(sweeps, tmp_path, monkeypatch):
    def no_cluster(workers, threads=False):
        raise AssertionError("a LocalCluster was started for one log")

    monkeypatch.setattr(executor_module, "local_cluster", no_cluster)
    result = _run("identify", "friction", DATASETS / "friction-sweep" / "log.mcap", "--out", tmp_path / "p.toml")
    assert result.exit_code == 0, result.output
    result = _run("validate", TRACKING)
    assert result.exit_code == 0, result.output


def test_jobs_is_a_shorthand_for_the_local_scheduler():
    assert scheduler_options(None, None, jobs=3) == ("local", 3)
    assert scheduler_options(None, None, jobs=1) == ("serial", None)
    assert scheduler_options(None, None) == ("local", None)
    assert scheduler_options(None, None, default="serial") == ("serial", None)
    assert scheduler_options("tcp://10.0.0.1:8786", None) == ("tcp://10.0.0.1:8786", None)


@pytest.mark.parametrize("command", ["simulate", "replay"])
def test_jobs_and_scheduler_together_are_a_usage_error(command, tmp_path):
    args = ["replay", TRACKING] if command == "replay" else ["simulate"]
    result = _run(*args, "--out", tmp_path / "out", "--jobs", "2", "--scheduler", "serial")
    assert result.exit_code == 2
    assert "--jobs and --scheduler cannot be combined" in result.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "args",
    [
        ["identify", "friction", TRACKING, "--out", "p.toml"],
        ["identify", "valve", TRACKING, "--out", "p.toml"],
        ["identify", "dynamic", TRACKING, "--out", "p.toml"],
        ["identify", "greybox", TRACKING, "--out", "p.toml", "--fit", "sigma0"],
        ["validate", TRACKING],
        ["replay", TRACKING],
        ["simulate"],
    ],
)
def test_unknown_scheduler_is_exit_2_with_one_line(args, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = _run(*args, "--scheduler", "threads")
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        "error: --scheduler 'threads' must be serial, local or a Dask address tcp://HOST:PORT"
    ]
    assert list(tmp_path.iterdir()) == []  # refused before anything ran


def test_a_bad_log_on_a_worker_is_reported_as_in_this_process(sweeps, cluster_address, tmp_path):
    """The first bad log in the order given, whichever worker finishes first: on worker
    processes (the cluster reached by address) and on the local scheduler's worker threads."""
    bad, worse = tmp_path / "bad.csv", tmp_path / "worse.csv"
    bad.write_text("time,position\n0.0,0.1\n0.001,oops\n")
    worse.write_text("time,position\n0.0\n")
    outputs = {}
    for name, scheduler in (("serial", "serial"), ("cluster", cluster_address), ("local", "local")):
        args = [*sweeps, bad, *sweeps, worse, "--out", tmp_path / f"{name}.toml", "--scheduler", scheduler]
        result = _run("identify", "friction", *args)
        assert result.exit_code == 1
        outputs[name] = result.output
        assert not (tmp_path / f"{name}.toml").exists()
    assert outputs["cluster"] == outputs["serial"]
    assert outputs["local"] == outputs["serial"]
    assert "bad.csv" in outputs["serial"] and "Traceback" not in outputs["serial"]
    # the phase's label, then the one-line error
    lines = outputs["serial"].strip().splitlines()
    assert len(lines) == 2 and lines[0] == "identifying" and lines[1].startswith("error: ")


def test_the_commands_keep_asyncio_reports_off_the_terminal():
    """A Dask cluster closing under load can leave one of its timed-out futures for asyncio to
    report when it is collected ("Future exception was never retrieved", seen once in about 400
    cluster starts here); with logging unconfigured it would reach stderr through Python's
    last-resort handler, after the command's own clean output. In a fresh process, as a user
    runs a command, through the entry point (pytest's log capture would hide it here)."""
    import subprocess
    import sys

    code = (
        "import logging, sys\n"
        "from lugretool.cli import main\n"
        "sys.argv = ['lugretool', 'params', 'show']\n"
        "try:\n"
        "    main()\n"
        "except SystemExit as done:\n"
        "    assert done.code in (0, None)\n"
        "finally:\n"
        "    logging.getLogger('asyncio').error('Future exception was never retrieved')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "sigma0" in done.stdout and done.stderr == ""

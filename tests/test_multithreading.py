"""Batch tasks on threads: the same answer and the same error, naming the same file, every time.

In the manner of numbagg's ``test_multithreading.py``. The default scheduler runs a batch
command's tasks on a local cluster of threads of one process, so a task must not depend on what
the other threads do at the same time (Python's warnings filters, standard error and the
environment are one setting of the whole process). Each task function that a command maps with
:meth:`lugretool.executor.Executor.map` runs here many times at once from a thread pool, on good
and bad inputs mixed (among them a CSV log whose position is in mm, which an identification
must refuse, naming that file), in shuffled order; every outcome must equal the outcome of the
same task run alone in this thread: results bit for bit, errors by type and message.

Expected values: each task's own outcome run alone (what the serial scheduler gives), so a
difference is a result that depends on the interleaving of threads. With the readers' unit
suspicions collected through ``warnings.catch_warnings`` (before ``BenchLog.notices``),
``test_read_one_on_threads`` and ``test_check_entries_on_threads`` failed in 30 of 30 runs each
on a 2-core machine, and the command of the last test lost the refusal or blamed another log in
17 of 20 runs.
"""

from __future__ import annotations

import dataclasses
import enum
import random
import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from lugretool.errors import LugretoolError
from lugretool.executor import task_threads
from lugretool.logs import BenchLog, read_log, write_log
from lugretool.params import preset

DATASETS = Path(__file__).resolve().parents[1] / "datasets"
#: threads of the pool, as many as a local cluster on a small machine has workers and more
THREADS = 8
SETUP = preset("sobczyk2016")
P0 = SETUP.plant.air.atmospheric_pressure
AREA = SETUP.plant.cylinder.area


# ------------------------------------------------------------------------------ the harness


def _fingerprint(x, seen: frozenset = frozenset()):
    """Everything in ``x`` as nested tuples of plain values, arrays and floats as their bytes
    (so that equal fingerprints are bit-identical results); an unknown type is an error, so
    that no part of a result goes uncompared."""
    if isinstance(x, np.ndarray):
        return ("ndarray", x.dtype.str, x.shape, np.ascontiguousarray(x).tobytes())
    if isinstance(x, float | np.floating):
        return ("float", np.float64(x).tobytes())
    if isinstance(x, bool | np.bool_):
        return ("bool", bool(x))
    if isinstance(x, int | np.integer):
        return ("int", int(x))
    if x is None or isinstance(x, str | bytes):
        return x
    if isinstance(x, Path):
        return ("path", str(x))
    if isinstance(x, enum.Enum):
        return ("enum", repr(x))
    if id(x) in seen:
        return ("cycle", type(x).__name__)
    seen = seen | {id(x)}
    if isinstance(x, dict):
        return ("dict", tuple((_fingerprint(k, seen), _fingerprint(v, seen)) for k, v in x.items()))
    if isinstance(x, list | tuple):
        return (type(x).__name__, tuple(_fingerprint(v, seen) for v in x))
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        fields = tuple((f.name, _fingerprint(getattr(x, f.name), seen)) for f in dataclasses.fields(x))
        return (type(x).__name__, fields)
    if hasattr(x, "to_dict") and hasattr(x, "columns"):  # a pandas DataFrame
        return ("frame", _fingerprint(x.to_dict("list"), seen))
    if hasattr(x, "__dict__"):
        return (type(x).__name__, _fingerprint(vars(x), seen))
    raise TypeError(f"no fingerprint for {type(x).__name__}")


def _outcome(function, task):
    """What one task gives: ``("ok", fingerprint)`` or ``("error", type, message, notices)``."""
    try:
        return ("ok", _fingerprint(function(task)))
    except LugretoolError as err:
        return ("error", type(err).__name__, str(err), _fingerprint(getattr(err, "notices", ())))


def _on_threads(function, tasks, rounds: int, seed: int = 0) -> list:
    """Each task once alone here, then ``rounds`` times each, shuffled, on :data:`THREADS`
    threads at once; asserts every threaded outcome equals the task's own. Returns the
    outcomes alone, in task order."""
    order = [i for i in range(len(tasks)) for _ in range(rounds)]
    random.Random(seed).shuffle(order)
    # one BLAS thread, as on the executor's serial scheduler and for a cluster of threads' life
    with task_threads():
        alone = [_outcome(function, task) for task in tasks]
        with ThreadPoolExecutor(THREADS) as pool:
            futures = [(i, pool.submit(_outcome, function, tasks[i])) for i in order]
            got = [(i, future.result()) for i, future in futures]
    differing = [(i, outcome) for i, outcome in got if outcome != alone[i]]
    assert not differing, (
        f"{len(differing)} of {len(got)} threaded outcomes differ from the task run alone; the first, task "
        f"{differing[0][0]}: {_describe(differing[0][1])} instead of {_describe(alone[differing[0][0]])}"
    )
    return alone


def _describe(outcome) -> str:
    """An outcome in a few words: the error, or that there was a result (too long to print)."""
    return f"{outcome[1]}: {outcome[2]}" if outcome[0] == "error" else f"a result ({str(outcome[1])[:200]}...)"


def _error_names(outcome, path, others) -> None:
    """``outcome`` is an error that names ``path`` and none of ``others``."""
    assert outcome[0] == "error", outcome
    message = outcome[2]
    assert str(path) in message, message
    assert not [p for p in others if p != str(path) and re.search(re.escape(p) + r"\b", message)], message


# ------------------------------------------------------------------------------ the inputs


def _csv(path: Path, t, position, scale: float = 1.0) -> Path:
    """A CSV log with a header without units (time, position, both chamber pressures, force)."""
    p1 = 3e5 + 1e4 * np.sin(7 * t)
    p2 = 2e5 + 1e4 * np.cos(5 * t)
    columns = [t, position * scale, p1, p2, AREA * (p1 - p2) - 50.0 * np.sign(np.cos(t))]
    header = "time,position,pressure_1,pressure_2,force"
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=header, comments="")
    return path


def _cut(log: BenchLog, seconds: float, path: Path) -> Path:
    """The first ``seconds`` of ``log``, with its parameters, written to ``path`` in small chunks."""
    keep = log.time_s <= seconds
    columns = {k: v[keep] for k, v in log.columns.items()}
    part = BenchLog(log.time_ns[keep], columns, str(path), parameters=log.parameters)
    return write_log(part, path, chunk_size=8192)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Small logs: eight CSV logs, the sixth with its position in mm; a cut of the tracking
    log (it carries its controller), a CSV without a position, and a log that does not exist."""
    d = tmp_path_factory.mktemp("logs")
    t = np.arange(0.0, 0.4, 1e-3)
    csvs = [_csv(d / f"log{i}.csv", t, 0.05 + 0.01 * (i + 1) * np.sin(2 * np.pi * t)) for i in range(8)]
    csvs[5] = _csv(d / "log5.csv", t, 0.05 + 0.06 * np.sin(2 * np.pi * t), scale=1000.0)  # mm
    tracking = _cut(read_log(DATASETS / "tracking" / "log.mcap"), 2.0, d / "tracking.mcap")
    cut = d / "cut.mcap"  # a recording cut off: read with a notice
    cut.write_bytes(tracking.read_bytes()[: tracking.stat().st_size * 3 // 5])
    nopos = d / "nopos.csv"
    np.savetxt(nopos, np.column_stack([t, 3e5 + 0 * t]), delimiter=",", header="time,pressure_1", comments="")
    return {
        "csv": csvs,
        "mm": csvs[5],
        "tracking": tracking,
        "cut": cut,
        "nopos": nopos,
        "missing": d / "missing.csv",
    }


@pytest.fixture(scope="module")
def logs():
    """The shipped logs, read once (tasks share them, as the tasks of one map do)."""
    mapping = DATASETS / "zillen-oring" / "mapping.toml"
    return {
        "sweep": read_log(DATASETS / "friction-sweep" / "log.mcap"),
        "valve": read_log(DATASETS / "valve-test" / "log.mcap"),
        "tracking": read_log(DATASETS / "tracking" / "log.mcap"),
        "zillen": read_log(DATASETS / "zillen-oring" / "O-ring257_1bar.csv", mapping),
    }


def _bare(log: BenchLog, keep: tuple[str, ...], source: str) -> BenchLog:
    """``log`` with only the channels ``keep`` and no parameters, named ``source``."""
    return BenchLog(log.time_ns, {k: log.columns[k] for k in keep}, source)


# ------------------------------------------------------------------------------ process-wide state


def test_readers_pause_the_collector_on_the_main_thread_only():
    """The collector is one setting of the process: a reader on a worker thread leaves it alone
    (readers that each paused and restored it could leave it paused for good)."""
    import gc
    import threading

    from lugretool.logs.source import without_gc

    @without_gc
    def state():
        return gc.isenabled()

    assert gc.isenabled()
    assert state() is False and gc.isenabled()  # paused here, and restored
    seen = []
    workers = [threading.Thread(target=lambda: seen.append(state())) for _ in range(THREADS)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join()
    assert seen == [True] * THREADS and gc.isenabled()


def test_a_bad_ros2_schema_is_refused_on_threads_without_printing(tmp_path, capfd):
    """ROS 2's schema parser prints its complaint to standard error; the reader finds it without
    letting it print (redirecting standard error would redirect every thread's), and the error
    names the line."""
    import struct

    from lugretool.logs.mcap.samples import McapChannelSpec, write_mcap_messages

    good = b"\x00\x01\x00\x00" + struct.pack("<d", 0.25)
    paths = []
    for name, schema in (("ok", b"float64 position\n"), ("bad", b"float64 position\nfloat64\n")):
        path = tmp_path / f"{name}.mcap"
        with open(path, "wb") as f:
            spec = McapChannelSpec("/s", "cdr", "m/msg/S", "ros2msg", schema)
            # messages of two sizes: the per-message decoder, which parses the schema, reads them
            write_mcap_messages(f, [spec], [(0, 10, 10, good), (0, 20, 20, good + b"\x00" * 4)])
        paths.append(path)
    tasks = [(str(p), ["position=/s.position"]) for p in paths]
    alone = _on_threads(_read, tasks, rounds=8)
    assert alone[0][0] == "ok"
    assert alone[1][:3] == (
        "error",
        "LogError",
        f"{paths[1]}: channel '/s': cannot parse schema 'm/msg/S': line 'float64' of m/S: expected a type and a name",
    )
    assert capfd.readouterr().err == ""


def _read(task):
    """:func:`read_log` of ``(path, mapping)``."""
    return read_log(*task)


# ------------------------------------------------------------------------------ identify


def test_read_one_on_threads(files):
    """identify's reading task: the mm log refused naming exactly that file, the others read."""
    from lugretool.identify.inputs import _read_one

    paths = [str(p) for p in files["csv"]] + [str(files["missing"])]
    alone = _on_threads(_read_one, [(p, None, {}) for p in paths], rounds=12)
    mm = str(files["mm"])
    for path, outcome in zip(paths, alone, strict=True):
        if path == mm:
            assert outcome[1] == "UnitGuessError"
            assert outcome[2].startswith(f"{mm}: channel 'position': median |position|")
            assert "looks like mm, not m" in outcome[2] and "will not guess" in outcome[2]
            _error_names(outcome, mm, paths)
        elif path == str(files["missing"]):
            _error_names(outcome, path, paths)
        else:
            assert outcome[0] == "ok", outcome


def test_friction_tasks_on_threads(logs):
    from lugretool.identify.friction import _log_levels, _log_plateaus, _log_samples

    sweep, zillen = logs["sweep"], logs["zillen"]
    nopos = _bare(sweep, ("pressure_1", "pressure_2"), "nopos.mcap")
    nodrive = _bare(sweep, ("position",), "nodrive.mcap")
    options = {
        "mass": SETUP.plant.cylinder.moving_mass,
        "area": AREA,
        "atmospheric_pressure": P0,
        "segments": None,
        "drive": "auto",
        "min_speed": 1e-3,
        "min_duration": 0.5,
        "settle": 0.3,
        "tolerance": 0.04,
        "cutoff": 20.0,
        "max_variation": 0.06,
    }
    alone = _on_threads(_log_plateaus, [(sweep, options), (nopos, options), (nodrive, options)], rounds=8)
    assert alone[0][0] == "ok"
    _error_names(alone[1], "nopos.mcap", ["nodrive.mcap"])
    _error_names(alone[2], "nodrive.mcap", ["nopos.mcap"])
    area = 0.0005187476329423806  # the Zillen bore, as in datasets/manifest.toml
    levels = [(zillen, area, "force+pneumatic", P0, 15), (nodrive, area, "force+pneumatic", P0, 15)]
    alone = _on_threads(_log_levels, levels, rounds=16)
    assert alone[0][0] == "ok"
    _error_names(alone[1], "nodrive.mcap", [])
    alone = _on_threads(_log_samples, [(sweep, AREA, "auto", P0), (nopos, AREA, "auto", P0)], rounds=16)
    assert alone[0][0] == "ok"
    _error_names(alone[1], "nopos.mcap", [])


def test_valve_dynamic_and_greybox_tasks_on_threads(logs):
    from lugretool.identify.dynamic import _log_record
    from lugretool.identify.greybox import _log_run
    from lugretool.identify.valve import _log_flows

    valve, tracking = logs["valve"], logs["tracking"]
    nocommand = _bare(valve, ("position", "pressure_1", "pressure_2"), "nocommand.mcap")
    short = BenchLog(valve.time_ns[:40], {k: v[:40] for k, v in valve.columns.items()}, "short.mcap")
    options = {
        "cylinder": SETUP.plant.cylinder,
        "air": SETUP.plant.air,
        "blocked_position": None,
        "cutoff": 40.0,
        "guard": None,
        "saturation": 0.03,
        "max_motion": 1e-3,
    }
    tasks = [(log, options, "preset sobczyk2016") for log in (valve, nocommand, short)]
    alone = _on_threads(_log_flows, tasks, rounds=8)
    assert alone[0][0] == "ok"
    _error_names(alone[1], "nocommand.mcap", ["short.mcap"])
    _error_names(alone[2], "short.mcap", ["nocommand.mcap"])
    friction = SETUP.plant.friction
    nodrive = _bare(tracking, ("position",), "nodrive.mcap")
    alone = _on_threads(_log_record, [(tracking, 0, AREA, "auto", friction), (nodrive, 1, AREA, "auto", friction)], 8)
    assert alone[0][0] == "ok"
    _error_names(alone[1], "nodrive.mcap", [])
    bare = _bare(tracking, ("position", "pressure_1", "pressure_2"), "bare.mcap")  # carries no controller
    alone = _on_threads(_log_run, [(tracking, SETUP, None), (bare, SETUP, None)], rounds=8)
    assert alone[0][0] == "ok"
    _error_names(alone[1], "bare.mcap", [])


# ------------------------------------------------------------------------------ replay, validate


def test_replay_tasks_on_threads(files):
    from lugretool.replay.run import _replay_law

    paths = [files["tracking"], files["mm"], files["missing"]]
    tasks = [(p, None, SETUP, None, law, {}, 1.0, True, None, False) for p in paths for law in (None, "leakage")]
    alone = _on_threads(_replay_law, tasks, rounds=3)
    assert alone[0][0] == alone[1][0] == "ok"
    names = [str(p) for p in paths]
    for outcome in alone[2:4]:  # the mm CSV has no position_ref
        _error_names(outcome, files["mm"], names)
    for outcome in alone[4:]:
        _error_names(outcome, files["missing"], names)


def test_validate_tasks_on_threads(files):
    """validate's task, with each log's notices: a notice belongs to its log, every time."""
    from lugretool.logs import LogNotice
    from lugretool.validate.runs import _validate_one

    options = {"levels": None, "init_window": 0.1, "friction": "lugre", "cutoff": 50.0, "noise": "log"}
    paths = [files["tracking"], files["csv"][0], files["cut"], files["mm"], files["nopos"]]
    tasks = [(p, None, SETUP, "preset", None, "", options, False) for p in paths]
    alone = _on_threads(_validate_one, tasks, rounds=3)
    assert [o[0] for o in alone] == ["ok", "ok", "ok", "error", "error"]
    _error_names(alone[4], files["nopos"], [str(p) for p in paths])
    # the mm log cannot be validated; its error carries its notice, which says why
    assert alone[3][3] == _fingerprint(read_log(files["mm"]).notices) != ("tuple", ())
    # the notices are the third item of each result: the cut-off log's are its own
    notices = [o[1][1][2] for o in alone[:3]]
    assert notices[0] == notices[1] == ("tuple", ())
    expected = read_log(files["cut"]).notices
    assert notices[2] == _fingerprint(expected) and expected and all(isinstance(n, LogNotice) for n in expected)
    assert {(n.kind, n.source) for n in expected} == {("recording", str(files["cut"]))}
    assert "cut off" in expected[0].message


# ------------------------------------------------------------------------------ check, sweep, simulate


def test_check_entries_on_threads(tmp_path, files):
    import shutil

    from lugretool.check import _entry_outcome
    from lugretool.check.manifest import load_manifest

    for name in ("O-ring257_1bar.csv", "mapping.toml"):
        shutil.copy(DATASETS / "zillen-oring" / name, tmp_path / name)
    shutil.copy(files["mm"], tmp_path / "mm.csv")
    shutil.copy(files["csv"][0], tmp_path / "good.csv")
    manifest = tmp_path / "manifest.toml"
    levels = 'options = { method = "levels", mapping = "mapping.toml", area = 0.0005187476329423806 }'
    manifest.write_text(
        "\n".join(
            f'[[entry]]\nname = "{name}"\noperation = "identify-friction"\nlogs = {logs}\n{options}\n'
            f'[entry.expect]\n"O-ring257_1bar.positive" = {{ value = 5.813, rel = 0.05 }}\n'
            for name, logs, options in (
                ("zillen", '["O-ring257_1bar.csv"]', levels),
                ("mm", '["good.csv", "mm.csv"]', 'options = { method = "levels" }'),
            )
        )
    )
    entries = load_manifest(manifest)
    alone = _on_threads(_entry_outcome, [(entry, manifest) for entry in entries], rounds=6)
    ok, refused = alone
    assert ok[0] == "ok" and ok[1][1][1] is None  # a result and no error
    error = refused[1][1][1]
    assert error.startswith(f"entry 'mm': {tmp_path / 'mm.csv'}: channel 'position'") and "looks like mm" in error


def test_sweep_runs_on_threads():
    from lugretool.sweep.run import RunTask, run_one

    # 10 g moving mass with one RK4 step per 1 ms period: the plant blows up in 2 ms (test_sweep.py)
    light = dataclasses.replace(SETUP.plant.cylinder, moving_mass=0.01)
    one_step = dataclasses.replace(SETUP.simulation, substeps=1)
    blows_up = SETUP.replace(plant=dataclasses.replace(SETUP.plant, cylinder=light), simulation=one_step)
    tasks = [RunTask(i, _parts(SETUP), "tracking", 0.3, 1 + i % 5, i, True) for i in range(5)]
    tasks += [
        RunTask(5, _parts(blows_up), "tracking", 0.3, 1, 0, True),
        RunTask(6, _parts(SETUP), "tracking", 0.001, 1, 0, True),
    ]
    alone = _on_threads(run_one, tasks, rounds=3)
    assert all(o[0] == "ok" for o in alone[:6])
    status, message = alone[5][1][1]  # a diverged run is a row, not an error
    assert status == ("status", "diverged") and message[1].startswith("simulation diverged at t = 0.0020 s")
    assert alone[6] == ("error", "UsageError", "duration 0.001 s is shorter than two control periods", ("tuple", ()))


def _parts(setup) -> tuple:
    """A sweep run's records (:func:`lugretool.sweep.runs.setup_of` puts them together)."""
    p = setup.plant
    return (p.cylinder, p.air, p.valve, p.friction, p.sensors, setup.controller, setup.simulation)


def test_gain_sets_on_threads():
    from lugretool.sim.protocol import _simulate_gain_set

    tasks = [(SETUP, n, 0.3, 0, True, "sine", None) for n in (1, 2, 3, 4, 5, 6)]
    alone = _on_threads(_simulate_gain_set, tasks, rounds=3)
    assert all(o[0] == "ok" for o in alone[:5])
    assert alone[5] == ("error", "UsageError", "gain set 6 does not exist; Table 1 has sets 1..5", ("tuple", ()))


# ------------------------------------------------------------------------------ the command


def test_identify_friction_on_four_threads_refuses_the_mm_log_every_time(files, tmp_path):
    """The command of the issue: eight CSV logs, one in mm, on the local cluster of 4 threads."""
    from lugretool.cli.identify import identify_app

    app = typer.Typer()
    app.add_typer(identify_app, name="identify")
    logs = [str(p) for p in files["csv"]]
    out = tmp_path / "plant.toml"
    serial = CliRunner().invoke(app, ["identify", "friction", *logs, "--out", str(out), "--scheduler", "serial"])
    assert serial.exit_code == 1
    refusal = serial.output.strip().splitlines()[-1]
    assert refusal.startswith(f"error: {files['mm']}: channel 'position': median |position|")
    assert "looks like mm" in refusal and "--unit position=mm" in refusal
    for _ in range(5):
        res = CliRunner().invoke(
            app, ["identify", "friction", *logs, "--out", str(out), "--scheduler", "local", "--workers", "4"]
        )
        assert res.exit_code == 1 and res.output.strip().splitlines()[-1] == refusal, res.output
        assert not out.exists()

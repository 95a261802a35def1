"""No output replaces an input, inside ``--out`` too, and outputs that are not regular files
(devices, FIFOs, standard output) are written through, never renamed over.

Each command lists every file it writes before it starts (``*_files`` beside each writer);
the tests below check both that an input among them is refused before any work, and that the
lists hold every file a real run writes.
"""

from __future__ import annotations

import fnmatch
import json
import os
import stat
import threading
import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lugretool.cli import app
from lugretool.commands._paths import with_sidecars

ROOT = Path(__file__).resolve().parents[1]
TRACKING = ROOT / "datasets" / "tracking" / "log.mcap"
SWEEP_LOG = ROOT / "datasets" / "friction-sweep" / "log.mcap"
VALVE_LOG = ROOT / "datasets" / "valve-test" / "log.mcap"
RUNNER = CliRunner()

TINY_SWEEP = """
question = "tiny"
[run]
duration = 0.5
[grid]
gain_set = [1, 5]
[[target]]
name = "small error"
metric = "peak_error"
max = 1.0
"""


def _plant(path: Path) -> Path:
    assert RUNNER.invoke(app, ["params", "init", str(path), "--force"]).exit_code == 0
    return path


def _tree(directory: Path) -> dict[str, bytes]:
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


def _refused(args: list[str], directory: Path, guarded: Path) -> None:
    """The command exits 2 naming the input, and ``directory`` (holding ``guarded``) is unchanged."""
    before = _tree(directory)
    result = RUNNER.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert "inputs are never" in result.output and guarded.name in result.output, result.output
    assert _tree(directory) == before  # nothing replaced, nothing written: refused before any work


# ------------------------------------------------------------------- inputs inside --out


def test_validate_never_replaces_its_log_with_its_predictions(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    log = d / "predictions.mcap"
    log.write_bytes(TRACKING.read_bytes())
    _refused(["validate", str(log), "--out", str(d), "--levels", "inverse"], d, log)


def test_validate_never_replaces_its_plant_with_its_report(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    plant = _plant(d / "report.md")
    _refused(["validate", str(TRACKING), "--plant", str(plant), "--out", str(d), "--levels", "inverse"], d, plant)


def test_validate_of_several_logs_guards_each_log_directory(tmp_path):
    d = tmp_path / "d"
    (d / "log").mkdir(parents=True)
    other = tmp_path / "other.mcap"
    other.write_bytes(TRACKING.read_bytes())
    plant = _plant(d / "log" / "validation.json")  # the outputs of TRACKING (log.mcap) go to d/log/
    args = ["validate", str(TRACKING), str(other), "--plant", str(plant), "--out", str(d)]
    _refused(args, d, plant)


def test_a_hard_link_or_a_symlink_to_an_input_is_the_input(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    log = tmp_path / "run.mcap"
    log.write_bytes(TRACKING.read_bytes())
    os.link(log, d / "predictions.mcap")
    _refused(["validate", str(log), "--out", str(d), "--levels", "inverse"], d, log)
    plant = _plant(tmp_path / "plant.toml")
    e = tmp_path / "e"
    e.mkdir()
    (e / "validation.json").symlink_to(plant)
    before = plant.read_bytes()
    result = RUNNER.invoke(app, ["validate", str(log), "--plant", str(plant), "--out", str(e), "--levels", "inverse"])
    assert result.exit_code == 2 and "inputs are never overwritten" in result.output, result.output
    assert plant.read_bytes() == before and (e / "validation.json").is_symlink()


def test_nothing_is_written_inside_an_input_rosbag2_directory(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "run_0.mcap").write_bytes(TRACKING.read_bytes())
    before = _tree(bag)
    result = RUNNER.invoke(app, ["validate", str(bag), "--out", str(bag), "--levels", "inverse"])
    assert result.exit_code == 2 and "lies inside the input" in result.output, result.output
    assert _tree(bag) == before


def test_replay_never_replaces_its_plant_with_its_summary(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    plant = _plant(d / "replay.json")
    _refused(["replay", str(TRACKING), "--plant", str(plant), "--out", str(d)], d, plant)


def test_simulate_guards_the_report_of_every_tracking_reference(tmp_path):
    """A step reference also writes gain_set_N/ and the report; a plant there is refused before
    the first log is written (it used to be found only when metrics.json was written)."""
    d = tmp_path / "d"
    (d / "gain_set_1").mkdir(parents=True)
    (d / "figures").mkdir()
    args = ["simulate", "--out", str(d), "--trajectory", "step", "--gain-set", "1", "--duration", "1"]
    for plant in (_plant(d / "gain_set_1" / "metrics.json"), _plant(d / "figures" / "estimates.svg")):
        _refused([*args, "--plant", str(plant)], d, plant)


@pytest.mark.parametrize(
    ("command", "name"),
    [
        (["identify", "friction", str(SWEEP_LOG)], "friction.json"),
        (["identify", "valve", str(VALVE_LOG)], "valve_flows.png"),
        (["identify", "dynamic", str(SWEEP_LOG)], "report.md"),
        (["identify", "greybox", str(TRACKING), "--fit", "sigma0"], "greybox_run_1.png"),
    ],
)
def test_identify_never_replaces_its_plant_with_its_report(tmp_path, command, name):
    d = tmp_path / "d"
    d.mkdir()
    plant = _plant(d / name)
    _refused([*command, "--plant", str(plant), "--out", str(tmp_path / "p.toml"), "--report", str(d)], d, plant)
    assert not (tmp_path / "p.toml").exists()


def test_greybox_never_replaces_its_controller_with_the_plant(tmp_path):
    """``--out`` may update the ``--plant`` file in place (the documented chain), never the
    ``--controller`` file."""
    controller = _plant(tmp_path / "controller.toml")
    before = controller.read_bytes()
    args = ["identify", "greybox", str(TRACKING), "--fit", "sigma0", "--controller", str(controller)]
    result = RUNNER.invoke(app, [*args, "--out", str(controller)])
    assert result.exit_code == 2 and "inputs are never overwritten" in result.output, result.output
    assert controller.read_bytes() == before


def test_sweep_never_replaces_its_spec_with_its_table(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    spec = d / "runs.csv"
    spec.write_text(TINY_SWEEP)
    _refused(["sweep", str(spec), "--out", str(d), "--scheduler", "serial"], d, spec)


# ------------------------------------------------------- the lists hold what a run writes


def _covers(planned: list[Path], written: list[Path]) -> None:
    patterns = [os.path.abspath(p) for p in with_sidecars(planned)]
    for path in written:
        full = os.path.abspath(path)
        assert any(fnmatch.fnmatchcase(full, p) for p in patterns), f"{path} is written but not listed"


def _written(directory: Path) -> list[Path]:
    return [p for p in directory.rglob("*") if p.is_file()]


def test_the_listed_files_are_the_files_written(tmp_path):
    """Each command's list, against a real run of it: every file written is listed (sidecars
    of CSV logs follow from their log)."""
    from lugretool.commands.simulate import _planned_files
    from lugretool.commands.sweep import sweep_files
    from lugretool.report.dynamicreport import dynamic_report_files, greybox_report_files
    from lugretool.report.identifyreport import friction_report_files
    from lugretool.report.replayreport import output_files as replay_files
    from lugretool.report.validatereport import output_files as validate_files
    from lugretool.report.valvereport import valve_report_files

    s = tmp_path / "sim"
    sim = ["simulate", "--out", str(s), "--gain-set", "1,2", "--duration", "1.5", "--log-format", "csv"]
    assert RUNNER.invoke(app, sim).exit_code == 0
    _covers(_planned_files(s, True, [1, 2], "csv"), _written(s))
    logs = [s / "gain_set_1" / "log.csv", s / "gain_set_2" / "log.csv"]

    r = tmp_path / "replay"
    schedule = ["--compensation-start", "0.5", "--adaptation-start", "1", "--scheduler", "serial"]
    result = RUNNER.invoke(app, ["replay", *map(str, logs), "--out", str(r), "--compare", "paper,leakage", *schedule])
    assert result.exit_code == 0, result.output
    _covers(replay_files(logs, r, ["paper", "leakage"]), _written(r))

    v = tmp_path / "validate"
    levels = ["--levels", "inverse,pressure", "--scheduler", "serial"]  # (the closed loop's figure: the same code)
    result = RUNNER.invoke(app, ["validate", *map(str, logs), "--out", str(v), *levels])
    assert result.exit_code == 0, result.output
    _covers(validate_files(logs, v), _written(v))

    for command, files in (
        (["friction", str(SWEEP_LOG)], friction_report_files),
        (["valve", str(VALVE_LOG)], valve_report_files),
        (["greybox", str(logs[0]), "--fit", "sigma0"], greybox_report_files),
    ):
        report = tmp_path / command[0]
        result = RUNNER.invoke(
            app,
            ["identify", *command, "--out", str(tmp_path / "p.toml"), "--report", str(report), "--keep-undetermined"],
        )
        assert result.exit_code == 0, result.output
        _covers(files(report), _written(report))

    pre = tmp_path / "presliding"
    assert RUNNER.invoke(app, ["simulate", "--out", str(pre), "--scenario", "presliding"]).exit_code == 0
    _covers(_planned_files(pre, False, None, "mcap"), _written(pre))
    report = tmp_path / "dynamic"
    args = ["identify", "dynamic", str(pre / "log.mcap"), "--out", str(tmp_path / "p.toml"), "--report", str(report)]
    assert RUNNER.invoke(app, [*args, "--keep-undetermined"]).exit_code == 0
    _covers(dynamic_report_files(report), _written(report))

    spec = tmp_path / "spec.toml"
    spec.write_text(TINY_SWEEP)
    w = tmp_path / "sweep"
    assert RUNNER.invoke(app, ["sweep", str(spec), "--out", str(w), "--scheduler", "serial"]).exit_code == 0
    _covers(sweep_files(w), _written(w))


# ----------------------------------------------------- outputs that are not regular files

MANIFEST = """
[[entry]]
name = "inverse"
operation = "validate"
logs = ["log.mcap"]
options = { levels = "inverse" }
[entry.expect]
"inverse.force.fit_percent" = { value = 96.9, abs = 0.1 }
"""


@pytest.fixture(scope="module")
def manifest(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("manifest")
    (d / "log.mcap").write_bytes(TRACKING.read_bytes())
    (d / "m.toml").write_text(MANIFEST)
    return d / "m.toml"


def test_a_symlink_to_a_device_stays_a_symlink(manifest, tmp_path):
    """``--json`` through a link to /dev/null writes into the device; renaming over the link (as
    for a regular file) would have replaced it with a file."""
    null = tmp_path / "null"
    null.symlink_to(os.devnull)
    result = RUNNER.invoke(app, ["check", str(manifest), "--json", str(null)])
    assert result.exit_code == 0, result.output
    assert null.is_symlink() and os.readlink(null) == os.devnull
    assert stat.S_ISCHR(os.stat(null).st_mode)


def test_a_fifo_is_written_through(manifest, tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    try:
        result = RUNNER.invoke(app, ["check", str(manifest), "--json", str(fifo)])
    finally:
        if reader.is_alive() and not got:  # never leave the reader blocked
            with open(fifo, "wb"):
                pass
        reader.join(30)
    assert result.exit_code == 0, result.output
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert json.loads(got[0])["verdicts"][0]["quantity"] == "inverse.force.fit_percent"


def test_a_fifo_without_a_reader_is_an_error_not_a_wait(manifest, tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    result = RUNNER.invoke(app, ["check", str(manifest), "--json", str(fifo)])
    assert result.exit_code == 2, result.output
    assert "nothing reads from it" in result.output and stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_dash_is_standard_output(manifest, tmp_path):
    result = RUNNER.invoke(app, ["check", str(manifest), "--json", "-"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)  # the report alone: the table went to stderr
    assert report["exit_code"] == 0 and "1 of 1 quantities within tolerance" in result.stderr
    assert not Path("-").exists()
    both = RUNNER.invoke(app, ["check", str(manifest), "--json", "-", "--junit", "-"])
    assert both.exit_code == 2 and "cannot both go to standard output" in both.output

    result = RUNNER.invoke(app, ["params", "init", "-"])
    assert result.exit_code == 0 and tomllib.loads(result.stdout)["cylinder"]["moving_mass"] == 3.66

    result = RUNNER.invoke(app, ["identify", "friction", str(SWEEP_LOG), "--out", "-"])
    assert result.exit_code == 0, result.output
    plant = tomllib.loads(result.stdout)
    assert plant["friction"]["coulomb_friction"] == pytest.approx(64.28, rel=1e-3)  # the gate's value
    assert "coulomb_friction = 64.2795 N" in result.stderr


def test_an_out_directory_that_cannot_be_made_is_a_usage_error(tmp_path):
    result = RUNNER.invoke(app, ["simulate", "--out", "/proc/lugre_x", "--gain-set", "1", "--duration", "1"])
    assert result.exit_code == 2, result.output
    assert "cannot create this directory" in result.output and "Traceback" not in result.output
    # a place that can be made is only probed: nothing is left behind by a refused command
    target = tmp_path / "a" / "b"
    result = RUNNER.invoke(app, ["validate", str(tmp_path / "missing.mcap"), "--out", str(target)])
    assert result.exit_code == 1 and not (tmp_path / "a").exists()

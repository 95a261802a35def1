"""Hostile and clumsy input to the commands (issue 12): inputs are never overwritten, manifests
stay in their folder, impossible runs and setups are refused before anything is allocated or
written, and every bad option value is bad usage (exit 2) with one line, never a traceback."""

from __future__ import annotations

import dataclasses
import os
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lugretool._io import atomic_write_text, inputs_protected
from lugretool.check import ManifestError, check, load_manifest
from lugretool.cli import app
from lugretool.errors import SimulationError, UsageError
from lugretool.params import preset, save_setup
from lugretool.sim import scenarios
from lugretool.sim.run import simulate

DATASETS = Path(__file__).resolve().parents[1] / "datasets"
RUNNER = CliRunner()


def _run(*args: str):
    result = RUNNER.invoke(app, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result


def _controller_file(path: Path, **changes) -> Path:
    base = preset("sobczyk2016")
    save_setup(dataclasses.replace(base, controller=dataclasses.replace(base.controller, **changes)), path)
    return path


# ---------------------------------------------------------------------- 1. inputs overwritten


def test_replay_refuses_an_output_that_is_its_input_through_a_symlink(tmp_path):
    """`replay DIR/results_paper.mcap --out DIR` would write DIR/results_paper.mcap: here it is a symlink
    to a log elsewhere. Exit 2, the log untouched, nothing written."""
    log = tmp_path / "elsewhere.mcap"
    shutil.copy(DATASETS / "tracking" / "log.mcap", log)
    before = log.read_bytes()
    out = tmp_path / "out"
    out.mkdir()
    (out / "results_paper.mcap").symlink_to(log)
    result = _run("replay", out / "results_paper.mcap", "--out", out)
    assert result.exit_code == 2 and "is the input" in result.output
    assert log.read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["results_paper.mcap"]


def test_check_refuses_reports_onto_its_manifest_or_logs(tmp_path):
    shutil.copytree(DATASETS / "tracking", tmp_path / "tracking")
    manifest = tmp_path / "m.toml"
    text = '[[entry]]\nname = "r"\noperation = "replay"\nlogs = ["tracking/log.mcap"]\n[entry.expect]\nx = 1.0\n'
    manifest.write_text(text)
    log = tmp_path / "tracking" / "log.mcap"
    before = log.read_bytes()
    for option, target in (("--junit", manifest), ("--json", log)):
        result = _run("check", manifest, option, target)
        assert result.exit_code == 2 and "is the input" in result.output
    assert manifest.read_text() == text and log.read_bytes() == before


def test_simulate_refuses_an_output_sidecar_that_is_its_plant_file(tmp_path):
    """A CSV log's parameters go to NAME.params.toml beside it: that file here is the --plant."""
    plant = tmp_path / "out" / "gain_set_1" / "log.params.toml"
    plant.parent.mkdir(parents=True)
    save_setup(preset("sobczyk2016"), plant, groups=("cylinder",))
    before = plant.read_text()
    result = _run("simulate", "--out", tmp_path / "out", "--plant", plant, "--gain-set", "1", "--log-format", "csv")
    assert result.exit_code == 2 and "is the input" in result.output
    assert plant.read_text() == before


def test_every_atomic_write_refuses_a_protected_input(tmp_path):
    """The backstop under every writer: through a symlink and through a hard link."""
    source = tmp_path / "in.toml"
    source.write_text("kept")
    (tmp_path / "alias.toml").symlink_to(source)
    os.link(source, tmp_path / "hard.toml")
    with inputs_protected([source]):
        for name in ("in.toml", "alias.toml", "hard.toml"):
            with pytest.raises(UsageError, match="is an input"):
                atomic_write_text(tmp_path / name, "overwritten")
        atomic_write_text(tmp_path / "other.toml", "fine")
    assert source.read_text() == "kept" and (tmp_path / "other.toml").read_text() == "fine"


# ------------------------------------------------------------------ 3. manifests stay inside


def test_manifest_files_must_stay_in_the_manifest_folder(tmp_path):
    outside = tmp_path / "secret.csv"
    outside.write_text("time,position\n0,hunter2-SECRET\n")
    folder = tmp_path / "gate"
    folder.mkdir()
    (folder / "inside.csv").symlink_to(outside)
    entry = '[[entry]]\nname = "e"\noperation = "replay"\nlogs = ["{}"]\n[entry.expect]\nx = 1.0\n'
    for name in ("../secret.csv", str(outside), "inside.csv"):
        manifest = folder / "m.toml"
        manifest.write_text(entry.format(name))
        with pytest.raises(ManifestError, match="outside the manifest's folder"):
            load_manifest(manifest)
        assert load_manifest(manifest, allow_outside=True)[0].logs == (folder / name,)
        result = _run("check", manifest)
        assert result.exit_code == 2 and "hunter2" not in result.output
    (folder / "real.csv").write_text("time,position\n0,0.1\n")
    manifest.write_text(
        entry.format("real.csv").replace("[entry.expect]", 'options = { mapping = "../m.toml" }\n[entry.expect]')
    )
    with pytest.raises(ManifestError, match="option mapping"):
        load_manifest(manifest, allow_outside=False)


def test_an_echoed_option_value_is_a_short_excerpt(tmp_path):
    (tmp_path / "log.mcap").write_bytes(b"")
    manifest = tmp_path / "m.toml"
    long_value = "x" * 5000
    manifest.write_text(
        f'[[entry]]\nname = "e"\noperation = "replay"\nlogs = ["log.mcap"]\noptions = {{ window = "{long_value}" }}\n'
        "[entry.expect]\nx = 1.0\n"
    )
    message = check(manifest).errors["e"]
    assert "window = 'xxxx" in message and "..." in message and len(message) < 300


# ------------------------------------------------------------------- 5. one-line usage errors


def test_runs_that_cannot_fit_in_memory_are_refused_before_allocating(tmp_path):
    result = _run("simulate", "--out", tmp_path / "a", "--duration", "1e12", "--gain-set", "1")
    assert result.exit_code == 2 and "would need" in result.output and "PB of memory" in result.output
    controller = _controller_file(tmp_path / "c.toml", control_period=1e-9)
    for scenario in ("tracking", "friction-sweep", "valve-test"):
        result = _run("simulate", "--out", tmp_path / "b", "--controller", controller, "--scenario", scenario)
        assert result.exit_code == 2 and "would need" in result.output
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_bad_output_paths_and_seeds_are_usage_errors(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("")
    cases = [
        (["simulate", "--out", afile], "is an existing file"),
        (["simulate", "--out", afile / "sub"], "which is a file"),
        (["simulate", "--out", tmp_path / "s", "--seed", "-1"], "--seed -1"),
        (["replay", DATASETS / "tracking" / "log.mcap", "--out", afile], "is an existing file"),
        (["params", "init", tmp_path], "is a directory"),
    ]
    for args, message in cases:
        result = _run(*args)
        assert result.exit_code == 2 and message in result.output, (args, result.output)
    assert afile.read_text() == "" and not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    "operation, options, message",
    [
        ("simulate", 'duration = "16"', "option duration = '16' must be a finite number"),
        ("replay", 'window = "abc"', "option window = 'abc' must be a finite number"),
        ("replay", "upper_bounds = 5", "option upper_bounds = 5 must be a list of three numbers"),
        ("simulate", "seed = 1.5", "option seed = 1.5 must be an integer"),
        ("identify-friction", 'asymmetric = "yes"', "option asymmetric = 'yes' must be true or false"),
    ],
)
def test_entries_with_wrong_option_types_are_a_broken_manifest(tmp_path, operation, options, message):
    (tmp_path / "log.mcap").write_bytes(b"")
    logs = "[]" if operation == "simulate" else '["log.mcap"]'
    manifest = tmp_path / "m.toml"
    manifest.write_text(
        f'[[entry]]\nname = "e"\noperation = "{operation}"\nlogs = {logs}\noptions = {{ {options} }}\n'
        "[entry.expect]\nx = 1.0\n"
    )
    outcome = check(manifest)
    assert outcome.exit_code == 2 and message in outcome.errors["e"]
    result = _run("check", manifest)
    assert result.exit_code == 2 and "broken entries" in result.output


# ------------------------------------------------------------------ 8. impossible setups


def test_diverging_estimates_stop_the_run_with_their_time():
    """observer_gain 1e12: zhd = ... - mu0 s makes friction_hat ~1e13 N at the first sample,
    far beyond what 7 bar can push on the piston (A Ps = 293 N)."""
    base = preset("sobczyk2016")
    setup = dataclasses.replace(base, controller=dataclasses.replace(base.controller, observer_gain=1e12))
    with pytest.raises(SimulationError, match=r"estimates diverged at t = 0\.0000 s: friction_hat"):
        simulate(setup, scenarios.tracking(duration=0.5))


def test_a_valve_that_never_opens_is_refused():
    base = preset("sobczyk2016")
    closed = dataclasses.replace(base.plant.valve.fill_1, command_cubic=(0.0, 0.0, 0.2, -0.5))  # fu(1) = -0.3
    plant = dataclasses.replace(base.plant, valve=dataclasses.replace(base.plant.valve, fill_1=closed))
    with pytest.raises(SimulationError, match=r"valve.fill_1.command_cubic gives fu\(1\) = -0.3: the process never"):
        simulate(dataclasses.replace(base, plant=plant), scenarios.tracking(duration=0.5))


def test_a_piston_outside_its_stroke_is_refused():
    base = preset("sobczyk2016")
    short = dataclasses.replace(base.plant.cylinder, stroke=1e-6)
    setup = dataclasses.replace(base, plant=dataclasses.replace(base.plant, cylinder=short))
    with pytest.raises(SimulationError, match=r"starts the piston at 0.5 m, outside the stroke \[0, 1e-06\] m"):
        simulate(setup, scenarios.tracking(duration=0.5))
    half = dataclasses.replace(base.plant.cylinder, stroke=0.6)  # the sine reaches 0.9 m
    setup = dataclasses.replace(base, plant=dataclasses.replace(base.plant, cylinder=half))
    with pytest.raises(SimulationError, match=r"position reference spans \[0.1, 0.9\] m, beyond the stroke"):
        simulate(setup, scenarios.tracking(duration=4.0))  # one whole period pi s of the sine


# ------------------------------------------------------------ 11. bad option values exit 2


def test_bad_option_values_exit_2_everywhere(tmp_path):
    log = DATASETS / "tracking" / "log.mcap"
    cases = [
        (["simulate", "--out", tmp_path / "s", "--substeps", "0"], "--substeps 0"),
        (["simulate", "--out", ""], "--out is empty"),
        (["replay", log, "--out", ""], "--out is empty"),
        (["replay", log, "--out", tmp_path / "r", "--window", "nan"], "--window nan"),
        (["replay", log, "--out", tmp_path / "r", "--leakage-rate", "-1"], "--leakage-rate -1"),
        (["logs", "convert", log, tmp_path / "x.csv", "--rate", "0"], "--rate 0 Hz"),
        (["logs", "convert", log, tmp_path / "x.csv", "--rate", "nan"], "--rate nan Hz"),
        (["logs", "convert", log, ""], "OUT '.' is a directory"),  # typer reads '' as the path '.'
    ]
    for args, message in cases:
        result = _run(*args)
        assert result.exit_code == 2 and message in result.output, (args, result.output)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------- 10. check --update

UPDATE_MANIFEST = """
[[entry]]
name = 'literal name'          # a TOML literal string
operation = "replay"
logs = ["log.mcap"]
expect = { a = 1.0, b = { value = 2.0, rel = 0.1 }, "c.d" = { value = 3.0, source = "paper" } }

[[entry]]
operation = "replay"
logs = ["log.mcap"]
expect.e = 4.0                 # dotted keys, and the name after them
expect.f.value = 5.0
expect.f.abs = 0.5
name = "dotted"

[[entry]]
name = "tables"
operation = "replay"
logs = ["log.mcap"]
[entry.expect]
'g.h' = { value = 6.0, abs = 1.0 }  # a literal quoted key with a dot
i = true
[entry.expect.j]
value = 7.0
rel = 0.01
"""


def test_update_rewrites_every_form_of_expected_value(tmp_path):
    from lugretool.check import CheckOutcome, updated_manifest_text

    (tmp_path / "log.mcap").write_bytes(b"")
    manifest = tmp_path / "m.toml"
    manifest.write_text(UPDATE_MANIFEST)
    results = {
        "literal name": {"a": 1.5, "b": 2.5, "c.d": 3.5},
        "dotted": {"e": 4.5, "f": 5.5},
        "tables": {"g.h": 6.5, "i": False, "j": 7.5},
    }
    text, changes = updated_manifest_text(manifest, CheckOutcome(results=results))
    manifest.write_text(text)
    expect = {e.name: e.expect for e in load_manifest(manifest)}
    got = {name: {q: x.value for q, x in e.items()} for name, e in expect.items()}
    assert got == {
        "literal name": {"a": 1.5, "b": 2.5, "c.d": 3.0},  # c.d has a source: kept
        "dotted": {"e": 4.5, "f": 5.5},
        "tables": {"g.h": 6.5, "i": False, "j": 7.5},
    }
    assert expect["literal name"]["b"].rel == 0.1 and expect["dotted"]["f"].abs == 0.5
    assert expect["tables"]["j"].rel == 0.01
    assert "# a TOML literal string" in text and "# dotted keys, and the name after them" in text
    assert len(changes) == 6  # the inline expect line, e, f.value, g.h, i and j's value: nothing else


def test_update_refuses_what_it_did_not_rewrite_instead_of_claiming_equality(tmp_path):
    """The rewritten text is parsed again: an expected value that still differs from its
    result (a form the rewrite missed) is an error, never "already equal"."""
    from lugretool.check import CheckOutcome
    from lugretool.check.update import _verify_update

    (tmp_path / "log.mcap").write_bytes(b"")
    manifest = tmp_path / "m.toml"
    manifest.write_text(UPDATE_MANIFEST)
    entries = load_manifest(manifest)
    outcome = CheckOutcome(results={"dotted": {"e": 4.5, "f": 5.0}})
    with pytest.raises(ManifestError, match="cannot rewrite the expected value of 'dotted' e"):
        _verify_update(manifest, UPDATE_MANIFEST, entries, outcome)
    _verify_update(manifest, UPDATE_MANIFEST.replace("expect.e = 4.0", "expect.e = 4.5"), entries, outcome)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "{ value = nan }", "{ value = inf, rel = 0.1 }"])
def test_non_finite_expected_values_are_a_broken_manifest(tmp_path, value):
    (tmp_path / "log.mcap").write_bytes(b"")
    manifest = tmp_path / "m.toml"
    manifest.write_text(
        f'[[entry]]\nname = "e"\noperation = "replay"\nlogs = ["log.mcap"]\n[entry.expect]\nq = {value}\n'
    )
    with pytest.raises(ManifestError, match="must be finite"):
        load_manifest(manifest)
    assert _run("check", manifest).exit_code == 2

"""Replay: the simulator's own estimates reproduced offline, laws, diagnostics, bad logs."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from lugretool import control, replay
from lugretool.commands.replay import replay_command
from lugretool.commands.simulate import simulate_command
from lugretool.errors import LogError, UsageError
from lugretool.logs import read_log, write_log
from lugretool.params import preset, save_setup
from lugretool.report.replayreport import write_replay_report


@pytest.fixture(scope="module")
def short_schedule(tmp_path_factory):
    """A controller file whose schedule compensates from 1 s and adapts from 2 s, so that a
    6 s run exercises all three modes."""
    base = preset("sobczyk2016")
    controller = dataclasses.replace(base.controller, compensation_start=1.0, adaptation_start=2.0)
    path = tmp_path_factory.mktemp("ctrl") / "controller.toml"
    save_setup(dataclasses.replace(base, controller=controller), path, groups=("controller",))
    return path


@pytest.fixture(scope="module")
def simulated_log(tmp_path_factory, short_schedule):
    out = tmp_path_factory.mktemp("sim")
    simulate_command(out, gain_set="5", duration=6.0, controller_file=short_schedule, seed=2)
    return out / "gain_set_5" / "log.mcap"


def test_replay_reproduces_the_simulators_estimates(simulated_log):
    """Issue 6 acceptance: replaying a simulate log gives its sigma-hat series to 1e-9 relative.
    This holds only because replay and controller call the same observer step on the same
    measured signals."""
    log = read_log(simulated_log)
    inputs = replay.prepare_inputs(log, preset("sobczyk2016"))
    result = replay.replay_inputs(inputs)
    assert np.count_nonzero(inputs.modes == 2) > 3000  # adaptation really ran
    for name in ("sigma0_hat", "sigma1_hat", "sigma2_hat", "z_hat", "friction_hat"):
        np.testing.assert_allclose(result.estimates[name], log[name], rtol=1e-9, atol=0.0)
    assert result.estimates["sigma1_hat"][-1] != 93.1
    assert replay.observer_step is control.observer_step


def test_laws_behave_as_documented(simulated_log):
    log = read_log(simulated_log)
    inputs = replay.prepare_inputs(log, preset("sobczyk2016"))
    paper = replay.replay_inputs(inputs, "paper")
    frozen = replay.replay_inputs(inputs, "deadzone", deadzone_width=1e9)
    for name, nominal in zip(replay.ESTIMATES, (4500.0, 93.1, 89.9), strict=True):
        assert np.all(frozen.estimates[name] == nominal)  # |s| never exceeds the dead zone
    leak = replay.replay_inputs(inputs, "leakage", leakage_rate=50.0)
    assert abs(leak.estimates["sigma1_hat"][-1] - 93.1) < abs(paper.estimates["sigma1_hat"][-1] - 93.1)
    # caps between the initial values and what the paper law reaches (sigma1_hat: 93.1 -> 93.6)
    cap = (4500.2, 93.3, 89.91)
    bounded = replay.replay_inputs(inputs, "projection", upper_bounds=cap)
    for name, upper in zip(replay.ESTIMATES, cap, strict=True):
        assert bounded.estimates[name].max() <= upper
    assert bounded.drift["sigma1_hat"]["first_time_at_bound"] is not None
    with pytest.raises(UsageError, match="unknown adaptation law"):
        replay.replay_inputs(inputs, "nope")


def test_drift_diagnostics_by_hand():
    """A ramp rising 2 per second over 60 s in 15 s windows: slope 2, monotonic, hits the
    upper bound 100 at t = 50 s, final - initial = 118."""
    time = np.arange(0.0, 60.0, 0.01)
    values = 1.0 + 2.0 * time
    modes = np.full(time.size, 2)
    d = replay.drift_diagnostics(time, values, modes, 0.0, 100.0, 15.0)
    assert d["slope_per_window"] == pytest.approx([2.0] * 4)
    assert d["monotonic_drift"] is True and d["direction"] == "rising"
    assert d["first_time_at_bound"] == pytest.approx(49.5, abs=0.011)
    assert d["change"] == pytest.approx(2.0 * time[-1])
    wobble = replay.drift_diagnostics(time, np.sin(time), modes, -2.0, 2.0, 15.0)
    assert wobble["monotonic_drift"] is False and wobble["first_time_at_bound"] is None


def _columns(log, names):
    return {"time_ns": log.time_ns, **{n: np.array(log[n]) for n in names}}


def test_log_without_reference_is_a_clear_error(simulated_log, tmp_path):
    log = read_log(simulated_log)
    path = tmp_path / "noref.csv"
    write_log(_columns(log, ["position", "pressure_1", "pressure_2"]), path)
    with pytest.raises(LogError, match="position_ref"):
        replay.replay_logs([path], preset("sobczyk2016"))
    assert not (tmp_path / "out" / "report.html").exists()


def test_log_without_pressures_or_velocity_and_at_another_rate(simulated_log, tmp_path):
    """Documented handling: no pressures -> no measured friction; no velocity -> derived by the
    simulator's differentiator; 500 Hz instead of the 1 kHz control rate -> resampled."""
    log = read_log(simulated_log)
    keep = slice(None, None, 2)
    columns = {
        "time_ns": log.time_ns[keep],
        **{n: np.array(log[n])[keep] for n in ("position", "position_ref", "mode")},
    }
    path = tmp_path / "halfrate.csv"
    write_log(columns, path)
    outcome = replay.replay_logs([path], preset("sobczyk2016"))
    write_replay_report(outcome, tmp_path / "out")
    result = outcome.results[str(path)]["paper"]
    assert result.measured_friction is None
    assert any("resampled" in note for note in result.inputs.notes)
    assert any("derived" in note for note in result.inputs.notes)
    assert np.median(np.diff(result.time)) == pytest.approx(1e-3)
    for values in result.estimates.values():
        assert np.all(np.isfinite(values))
    summary = json.loads((tmp_path / "out" / "replay.json").read_text())
    assert "paper" in summary
    # the headline is absent, and the overview and the command line say why
    assert result.friction_rms_gap_adaptive is None
    assert "neither force nor pressure_1 and pressure_2" in outcome.overview[0]["friction_rms_gap_missing"]
    from typer.testing import CliRunner

    from lugretool.cli import app

    said = CliRunner().invoke(app, ["replay", str(path), "--out", str(tmp_path / "cli")])
    assert said.exit_code == 0, said.output
    assert "rms(friction_hat - measured): not computed: the log has neither force nor" in said.stdout


def test_several_logs_in_parallel_with_overview(simulated_log, tmp_path, cluster_address):
    outcome = replay.replay_logs(
        [simulated_log, simulated_log],
        preset("sobczyk2016"),
        laws=["paper", "leakage"],
        scheduler=cluster_address,
    )
    write_replay_report(outcome, tmp_path)
    assert len(outcome.overview) == 4
    overview = json.loads((tmp_path / "overview.json").read_text())
    assert len(overview["runs"]) == 4
    results = read_log(tmp_path / "1_log" / "results_paper.mcap")
    original = read_log(simulated_log)
    np.testing.assert_array_equal(results.time_ns, original.time_ns)  # the log's own stamps
    np.testing.assert_allclose(results["sigma1_hat"], original["sigma1_hat"], rtol=1e-9)


def test_cli_replay_smoke(simulated_log, tmp_path):
    from typer.testing import CliRunner

    from lugretool.cli import app

    runner = CliRunner()
    ok = runner.invoke(
        app,
        ["replay", str(simulated_log), "--compare", "paper,deadzone", "--out", str(tmp_path / "r"), "--jobs", "1"],
    )
    assert ok.exit_code == 0, ok.output
    assert (tmp_path / "r" / "report.html").exists() and (tmp_path / "r" / "results_deadzone.mcap").exists()
    # each law on a topic of its own, none on the raw log's: opened together, they do not merge
    from lugretool.logs import scan_mcap

    topics = {law: scan_mcap(tmp_path / "r" / f"results_{law}.mcap").channels for law in ("paper", "deadzone")}
    assert [c.topic for c in topics["paper"].values()] == ["/lugretool/replay/paper"]
    assert [c.topic for c in topics["deadzone"].values()] == ["/lugretool/replay/deadzone"]
    bad = runner.invoke(app, ["replay", str(simulated_log), "--law", "x", "--out", str(tmp_path / "s")])
    assert bad.exit_code == 2 and "unknown adaptation law" in bad.output
    missing = runner.invoke(app, ["replay", str(tmp_path / "none.mcap")])
    assert missing.exit_code == 1 and "none.mcap" in missing.output


def test_schedule_options_replace_the_mode_channel(simulated_log, tmp_path):
    """--compensation-start/--adaptation-start: adapting from 0 s moves the estimates earlier
    than the logged schedule (adaptation from 2 s) did."""
    outcome = replay_command([simulated_log], tmp_path, compensation_start=0.0, adaptation_start=0.0)
    result = outcome.results[str(simulated_log)]["paper"]
    assert np.all(result.inputs.modes == 2)
    assert result.estimates["sigma1_hat"][1500] != 93.1  # 1.5 s: the log's schedule had not adapted yet
    alone = replay_command([simulated_log], tmp_path / "alone", adaptation_start=3.0)  # one of the two is enough
    modes = alone.results[str(simulated_log)]["paper"].inputs.modes
    # compensation start: the log's own controller's (1 s), as it is before the new adaptation start
    assert np.all(modes[:1000] == 0) and np.all(modes[1000:3000] == 1) and np.all(modes[3000:] == 2)
    with pytest.raises(UsageError, match="schedule"):
        replay_command([simulated_log], tmp_path, compensation_start=4.0, adaptation_start=3.0)


TRACKING = Path(__file__).resolve().parents[2] / "datasets" / "tracking" / "log.mcap"


@pytest.fixture(scope="module")
def rig_log(tmp_path_factory):
    """The tracking dataset as a rig records it: position, pressures and reference only, no
    mode channel, no parameters (16 s; the run compensated from 4 s and adapted from 8 s)."""
    log = read_log(TRACKING)
    path = tmp_path_factory.mktemp("rig") / "rig.csv"
    write_log(_columns(log, ["position", "pressure_1", "pressure_2", "position_ref"]), path)
    return path


def test_short_rig_log_without_schedule_is_an_error_naming_both_options(rig_log, tmp_path):
    """Issue 16: with the preset's schedule (adaptation from 30 s) a 16 s log never adapts."""
    with pytest.raises(LogError, match="--compensation-start and --adaptation-start") as err:
        replay_command([rig_log], tmp_path / "out")
    assert "16 s" in str(err.value) and "30 s" in str(err.value)
    assert not (tmp_path / "out" / "replay.json").exists()
    with pytest.raises(replay.ScheduleError) as bare:  # the library names no option
        replay.prepare_inputs(read_log(rig_log), preset("sobczyk2016"))
    assert "--" not in str(bare.value) and bare.value.duration == pytest.approx(15.999)
    from typer.testing import CliRunner

    from lugretool.cli import app

    result = CliRunner().invoke(app, ["replay", str(rig_log), "--out", str(tmp_path / "cli")])
    assert result.exit_code == 1 and "--adaptation-start" in result.output


def test_rig_log_with_the_schedule_adapts_with_short_windows(rig_log, tmp_path):
    """The given schedule (4 s, 8 s): the 8 s adaptive phase gets four 2 s windows instead of
    the one 15 s window, every estimate drifts, and the headline gap covers the adaptive phase,
    which is far below the no-compensation phase's gap (friction_hat ~ kN there)."""
    outcome = replay_command([rig_log], tmp_path, compensation_start=4.0, adaptation_start=8.0, window=15.0)
    result = outcome.results[str(rig_log)]["paper"]
    assert result.window == 2.0 and any("shrunk from 15 s to 2 s" in n for n in result.notes)
    adaptive = [w for w in result.windows if w["mode"] == 2]
    assert [w["start"] for w in adaptive] == pytest.approx([8.0, 10.0, 12.0, 14.0])
    assert all(w["mode"] == 0 for w in result.windows if w["stop"] < 4.0)  # no window straddles a mode change
    assert result.by_mode["adaptive"]["samples"] == 8000
    gap = result.friction_rms_gap_adaptive
    assert gap == pytest.approx(result.by_mode["adaptive"]["friction_rms_gap"])
    assert gap < 50.0 < 1000.0 < result.by_mode["no compensation"]["friction_rms_gap"]
    assert all(d["monotonic_drift"] for d in result.drift.values())
    assert outcome.overview[0]["friction_rms_gap_adaptive"] == gap
    assert result.by_mode["fixed estimates"]["sigma1_hat_change"] == 0.0
    report = (tmp_path / "report.md").read_text()
    assert "Per compensation mode" in report and "| paper | adaptive | 8-16 s |" in report
    summary = json.loads((tmp_path / "replay.json").read_text())["paper"]
    assert summary["window"] == 2.0 and summary["friction_rms_gap_adaptive"] == pytest.approx(gap)


def test_schedule_inferred_from_the_logged_estimates(tmp_path):
    """A log that recorded the estimates but no mode: adaptation starts where they first move
    (the dataset adapted from 8 s)."""
    log = read_log(TRACKING)
    path = tmp_path / "estimates.csv"
    write_log(_columns(log, ["position", "pressure_1", "pressure_2", "position_ref", "sigma0_hat"]), path)
    inputs = replay.prepare_inputs(read_log(path), preset("sobczyk2016"))
    assert int(np.argmax(inputs.modes == 2)) == 8000
    assert any("first change of the logged estimates" in note for note in inputs.notes)

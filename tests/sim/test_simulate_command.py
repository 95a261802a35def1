"""simulate: step and CSV trajectories with the tracking report, and progress over the whole job."""

from __future__ import annotations

import contextlib
import json

import numpy as np
import pytest

from lugretool.commands.simulate import simulate_command
from lugretool.progress import Progress


class _Recorder(Progress):
    """Records phases (label, total, sum of increments) and status lines in order."""

    def __init__(self):
        self.events: list = []

    def status(self, message):
        self.events.append(("status", message))

    @contextlib.contextmanager
    def phase(self, label, total, unit=""):
        done = [0.0]
        self.events.append(("start", label, total))
        yield lambda amount: done.__setitem__(0, done[0] + amount)
        self.events.append(("end", label, done[0]))


def test_progress_covers_simulation_writing_and_report_in_turn(tmp_path):
    """Two gain sets of 2 s: 4 s simulated, 2 logs written, 3 + 2 figures and the pages; each
    phase ends before the next begins and its increments add up to its total."""
    recorder = _Recorder()
    simulate_command(tmp_path, gain_set="1,2", duration=2.0, log_format="csv", progress=recorder)
    phases = [e for e in recorder.events if e[0] in ("start", "end")]
    assert [(e[0], e[1].split(" ")[0]) for e in phases] == [
        ("start", "simulating"),
        ("end", "simulating"),
        ("start", "writing"),
        ("end", "writing"),
        ("start", "writing"),
        ("end", "writing"),
    ]
    totals = [e[2] for e in phases[0::2]]
    done = [e[2] for e in phases[1::2]]
    assert totals == [4.0, 2, 6]
    assert done == pytest.approx(totals, abs=2e-3)  # the last control period of each run
    assert phases[4][1] == "writing the report"


def test_step_trajectory_writes_the_report_for_several_gain_sets(tmp_path):
    summary = simulate_command(tmp_path, gain_set="1,5", duration=4.0, trajectory="step", log_format="csv")
    assert summary.report == tmp_path / "report.html"
    assert {p.parent.name for p in tmp_path.glob("gain_set_*/log.csv")} == {"gain_set_1", "gain_set_5"}
    html = summary.report.read_text()
    assert "smoothed steps" in html and "not judged on this reference" in html
    assert summary.findings == []  # the paper's findings are about its sine
    runs = json.loads((tmp_path / "metrics.json").read_text())["runs"]
    assert runs["5"]["duration"] == pytest.approx(4.0)


def test_csv_trajectory_defaults_to_the_files_duration(tmp_path):
    """A 2.5 s reference in the file: 2501 control samples (0 to 2.5 s) by default."""
    t = np.arange(0.0, 2.5 + 1e-9, 0.01)
    path = tmp_path / "ref.csv"
    path.write_text("time [s],position_ref [m]\n" + "".join(f"{x:.2f},{0.5 + 0.1 * np.sin(x):.9f}\n" for x in t))
    summary = simulate_command(tmp_path / "out", gain_set="2", trajectory="csv", trajectory_file=path)
    result = summary.protocol.results[2]
    assert result.time.size == 2501 and result.time[-1] == pytest.approx(2.5)
    np.testing.assert_allclose(result["position_ref"][::100], 0.5 + 0.1 * np.sin(t[::10]), atol=1e-6)
    assert summary.report is not None and summary.report.exists()
    # 2501 samples of 1 ms (2.501 s) end before the preset's adaptation starts (30 s): said, not silent
    assert summary.warnings == (
        "the run lasts 2.501 s (the trajectory file's) and adaptation starts at 30 s (controller.adaptation_start): "
        "the estimates never adapt; run it longer, or with a controller whose adaptation_start is earlier",
    )


def test_step_runs_by_default_into_the_adaptive_phase():
    """The preset adapts from 30 s: a step run lasts 45 s by default (15 s adapting); a
    schedule that adapts from 5 s keeps the 30 s floor."""
    import dataclasses

    from lugretool.params import preset
    from lugretool.sim.protocol import step_duration

    setup = preset("sobczyk2016")
    assert setup.controller.adaptation_start == 30.0 and step_duration(setup) == 45.0
    schedule = {"compensation_start": 2.0, "adaptation_start": 5.0}
    early = dataclasses.replace(setup, controller=dataclasses.replace(setup.controller, **schedule))
    assert step_duration(early) == 30.0


def test_cli_phases_each_on_their_own_line(tmp_path):
    """stderr is not a terminal under the runner: each phase prints its label on a line of its own."""
    from typer.testing import CliRunner

    from lugretool.cli import app

    result = CliRunner().invoke(
        app, ["simulate", "--gain-set", "1", "--duration", "1", "--log-format", "csv", "--out", str(tmp_path)]
    )
    assert result.exit_code == 0, result.output
    lines = result.stderr.splitlines()
    assert lines[:3] == ["simulating", "writing 1 log (csv)", "writing the report"]


def test_the_controller_and_schedule_are_named_in_the_terminal_report_and_json(tmp_path):
    """The preset's gain set and schedule, with where they came from, said in all three places
    (the run carries no controller file: the preset's, sobczyk2016's 15/30 s schedule)."""
    from typer.testing import CliRunner

    from lugretool.cli import app

    out = tmp_path / "sim"
    res = CliRunner().invoke(app, ["simulate", "--gain-set", "2", "--duration", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    line = (
        "controller: preset sobczyk2016, with the lambda and KD of Table 1's gain set 2; "
        "schedule 15/30 s (compensation/adaptation start)"
    )
    assert line in res.stdout.splitlines()
    assert json.loads((out / "metrics.json").read_text())["controller"] == line
    assert "Controller: preset sobczyk2016, with the lambda and KD" in (out / "report.md").read_text()

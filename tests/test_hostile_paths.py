"""Hostile and clumsy input that ``logs convert`` must refuse (issue: hostile input, items 1 and 5)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool.cli import app
from lugretool.errors import LogError
from lugretool.logs.align import MAX_ALIGNED_SAMPLES, base_times

RUNNER = CliRunner()


def _write_csv(path, rows=5):
    lines = ["time [s],position [m]"] + [f"{0.001 * i},{0.1 * i}" for i in range(rows)]
    path.write_text("\n".join(lines) + "\n")


def test_convert_refuses_to_overwrite_another_logs_sidecar(tmp_path):
    """a.txt and a.csv share a.params.toml: converting to a.txt must not rewrite a.csv's."""
    _write_csv(tmp_path / "other.csv")
    (tmp_path / "a.csv").write_text("time [s],position [m]\n0,0\n0.001,0.1\n")
    sidecar = tmp_path / "a.params.toml"
    sidecar.write_text("# the parameters of a.csv\n")
    before = sidecar.read_bytes()
    result = RUNNER.invoke(app, ["logs", "convert", str(tmp_path / "other.csv"), str(tmp_path / "a.txt")])
    assert result.exit_code == 2, result.output
    assert "a.params.toml" in result.output and "a.csv" in result.output
    assert sidecar.read_bytes() == before
    assert not (tmp_path / "a.txt").exists()


def test_convert_to_a_fresh_name_still_works(tmp_path):
    _write_csv(tmp_path / "other.csv")
    result = RUNNER.invoke(app, ["logs", "convert", str(tmp_path / "other.csv"), str(tmp_path / "b.parquet")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "b.parquet").exists()


def test_a_fixed_rate_that_cannot_fit_is_refused_before_allocating():
    # 1 s of data at 1e12 Hz is 1e12 + 1 samples, 8 TB per channel, far above the cap
    times = [np.array([0, 1_000_000_000], dtype=np.int64)]
    with pytest.raises(LogError, match=r"1e\+12 samples, which would need 8e\+03 GB per channel"):
        base_times(times, None, 1e12, "log.csv")
    # at the cap's edge it still builds the grid: 1 s at 1 kHz is 1001 samples
    assert base_times(times, None, 1000.0, "log.csv").size == 1001
    # the cap's edge: 1 s at MAX_ALIGNED_SAMPLES Hz is one sample more than the cap, refused
    with pytest.raises(LogError, match="choose a lower rate"):
        base_times(times, None, float(MAX_ALIGNED_SAMPLES), "log.csv")


def test_convert_with_an_impossible_rate_is_one_line_exit_1(tmp_path):
    _write_csv(tmp_path / "other.csv")
    out = tmp_path / "c.parquet"
    result = RUNNER.invoke(app, ["logs", "convert", str(tmp_path / "other.csv"), str(out), "--rate", "1e12"])
    assert result.exit_code == 1, result.output
    assert "choose a lower rate" in result.output and "Traceback" not in result.output
    assert not out.exists()


SWEEP = Path(__file__).resolve().parents[1] / "datasets" / "friction-sweep" / "log.mcap"
VALVE = Path(__file__).resolve().parents[1] / "datasets" / "valve-test" / "log.mcap"


def test_identify_never_overwrites_its_log(tmp_path):
    log = tmp_path / "fs.mcap"
    log.write_bytes(SWEEP.read_bytes())
    before = log.read_bytes()
    link = tmp_path / "plant.toml"
    link.symlink_to(log)
    for out in (log, link):
        result = RUNNER.invoke(app, ["identify", "friction", str(log), "--out", str(out)])
        assert result.exit_code == 2, result.output
        assert "inputs are never overwritten" in result.output
    assert log.read_bytes() == before


def test_identify_report_must_be_a_directory(tmp_path):
    existing = tmp_path / "report"
    existing.write_text("not a directory\n")
    result = RUNNER.invoke(
        app, ["identify", "friction", str(SWEEP), "--out", str(tmp_path / "p.toml"), "--report", str(existing)]
    )
    assert result.exit_code == 2, result.output
    assert "expected a directory" in result.output
    assert existing.read_text() == "not a directory\n" and not (tmp_path / "p.toml").exists()


def test_identify_may_update_its_plant_file_in_place(tmp_path):
    """The documented chain: the base plant file is read whole before the new one replaces it."""
    plant = tmp_path / "p.toml"
    assert RUNNER.invoke(app, ["identify", "friction", str(SWEEP), "--out", str(plant)]).exit_code == 0
    result = RUNNER.invoke(app, ["identify", "valve", str(VALVE), "--plant", str(plant), "--out", str(plant)])
    assert result.exit_code == 0, result.output
    text = plant.read_text()
    assert "Stribeck velocity vs (identified" in text and "valve" in text.split("\n", 2)[0]

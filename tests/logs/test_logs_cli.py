"""Smoke tests of ``lugretool logs info|convert|recover`` through a small typer app."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from typer.testing import CliRunner

from lugretool.cli.logs import logs_app
from lugretool.logs import read_log, write_log

DATA = Path(__file__).parents[1] / "data"
app = typer.Typer()
app.add_typer(logs_app, name="logs")
runner = CliRunner()


def test_info():
    r = runner.invoke(app, ["logs", "info", str(DATA / "rosbag2" / "cdr_test" / "cdr_test_0.mcap")])
    assert r.exit_code == 0, r.output
    assert "/test_topic" in r.output and "3 messages" in r.output  # metadata.yaml
    r = runner.invoke(app, ["logs", "info", "missing.mcap"])
    assert r.exit_code == 1 and "no such file" in r.output


def test_convert(tmp_path):
    out = tmp_path / "z.parquet"
    r = runner.invoke(
        app,
        [
            "logs",
            "convert",
            str(DATA / "zillen" / "O-ring257_1bar.csv"),
            str(out),
            "-m",
            "time=col0",
            "-m",
            "time=ms",
            "-m",
            "force=col6",
        ],
    )
    assert r.exit_code == 0, r.output
    assert read_log(out)["force"][0] == 49.660  # line 1 of the CSV, last column


def test_recover(tmp_path):
    n = 2000
    p = tmp_path / "a.mcap"
    write_log(
        {"time_ns": np.arange(n, dtype=np.int64) * 1_000_000, "position": np.linspace(0, 0.1, n)}, p, chunk_size=4096
    )
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    out = tmp_path / "fixed.mcap"
    r = runner.invoke(app, ["logs", "recover", str(cut), str(out)])
    assert r.exit_code == 0, r.output
    assert "cut off; recovered" in r.output
    assert 0 < len(read_log(out)) < n

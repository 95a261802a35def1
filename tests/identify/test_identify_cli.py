"""CLI smoke tests of ``lugretool identify`` (the sub-app mounted as the main CLI mounts it)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from lugretool.cli.identify import identify_app
from lugretool.params import load_setup

DATASETS = Path(__file__).resolve().parents[2] / "datasets"

app = typer.Typer()
app.add_typer(identify_app, name="identify")


@pytest.fixture()
def runner():
    return CliRunner()


def test_friction_command(runner, tmp_path):
    out = tmp_path / "plant.toml"
    res = runner.invoke(app, ["identify", "friction", str(DATASETS / "friction-sweep/log.mcap"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "coulomb_friction = 64.2" in res.output
    assert load_setup(out).plant.friction.coulomb_friction == pytest.approx(64.3, rel=0.02)


def test_valve_command(runner, tmp_path):
    out = tmp_path / "plant.toml"
    res = runner.invoke(app, ["identify", "valve", str(DATASETS / "valve-test/log.mcap"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "fill_1: qmax" in res.output and out.exists()


def test_levels_command(runner, tmp_path):
    z = DATASETS / "zillen-oring"
    res = runner.invoke(
        app,
        [
            "identify",
            "friction",
            str(z / "O-ring257_1bar.csv"),
            str(z / "O-ring257_7bar.csv"),
            "--mapping",
            str(z / "mapping.toml"),
            "--method",
            "levels",
            "--area",
            repr(math.pi * (25.7e-3 / 2) ** 2),
            "--out",
            str(tmp_path / "z.toml"),
            "--scheduler",
            "serial",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "+5.813" in res.output and "friction rises with pressure" in res.output


def test_bad_input_is_one_line_not_a_traceback(runner, tmp_path):
    res = runner.invoke(
        app, ["identify", "valve", str(DATASETS / "friction-sweep/log.mcap"), "--out", str(tmp_path / "p.toml")]
    )
    assert res.exit_code == 1
    assert "error:" in res.output and "piston moves" in res.output
    assert "Traceback" not in res.output
    res = runner.invoke(
        app, ["identify", "friction", str(tmp_path / "missing.mcap"), "--out", str(tmp_path / "p.toml")]
    )
    assert res.exit_code == 1 and "no such file" in res.output
    res = runner.invoke(
        app,
        [
            "identify",
            "friction",
            str(DATASETS / "friction-sweep/log.mcap"),
            "--method",
            "nope",
            "--out",
            str(tmp_path / "p.toml"),
        ],
    )
    assert res.exit_code == 2

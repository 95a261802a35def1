"""``check`` runs its entries on any scheduler with the same outcome (issue: sweeps on Dask,
item 3: batches of logs through one executor, bit-identical whatever the scheduler)."""

from __future__ import annotations

import shutil
from pathlib import Path

from typer.testing import CliRunner

from lugretool.check import check
from lugretool.cli import app

SWEEP = Path(__file__).resolve().parents[2] / "datasets" / "friction-sweep" / "log.mcap"

MANIFEST = """
[[entry]]
name = "sweep"
operation = "identify-friction"
logs = ["log.mcap"]
[entry.expect]
coulomb_friction = { value = 64.3, rel = 0.01, source = "bench truth" }

[[entry]]
name = "broken"
operation = "identify-friction"
logs = ["missing.mcap"]
[entry.expect]
coulomb_friction = { value = 64.3, rel = 0.01 }
"""


def test_check_on_a_local_cluster_gives_the_serial_outcome(tmp_path):
    shutil.copyfile(SWEEP, tmp_path / "log.mcap")
    manifest = tmp_path / "manifest.toml"
    manifest.write_text(MANIFEST)
    serial = check(manifest)
    clustered = check(manifest, scheduler="local", workers=2)
    assert clustered.results == serial.results  # every quantity, bit for bit
    assert clustered.errors == serial.errors and list(serial.errors) == ["broken"]
    assert [v.passed for v in clustered.verdicts] == [v.passed for v in serial.verdicts] == [True]
    assert clustered.exit_code == serial.exit_code == 2  # a broken entry is a broken manifest


def test_check_scheduler_option_reaches_the_executor(tmp_path):
    shutil.copyfile(SWEEP, tmp_path / "log.mcap")
    manifest = tmp_path / "manifest.toml"
    manifest.write_text(MANIFEST.split('[[entry]]\nname = "broken"')[0])
    result = CliRunner().invoke(app, ["check", str(manifest), "--scheduler", "threads"])
    assert result.exit_code == 2 and "must be serial, local or a Dask address" in result.output
    result = CliRunner().invoke(app, ["check", str(manifest), "--scheduler", "serial"])
    assert result.exit_code == 0, result.output

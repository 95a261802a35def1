"""``check`` says, per entry that runs a controller, which controller and schedule it ran and where
they came from: in the table it prints, the JSON and the JUnit XML (issue 26, item 1)."""

from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

from typer.testing import CliRunner

from lugretool.cli import app

DATASETS = Path(__file__).resolve().parents[2] / "datasets"
#: entries of the project's own manifest: a replay, a simulation and a validation of the tracking
#: log, and an identification (which runs no controller)
ENTRIES = (
    "tracking replay",
    "tracking simulation",
    "tracking closed loop with ideal sensors",
    "Zillen O-ring Coulomb levels",
)


def _entries(names: tuple[str, ...]) -> str:
    """The ``[[entry]]`` tables of ``datasets/manifest.toml`` named ``names``, as they stand there."""
    blocks = (DATASETS / "manifest.toml").read_text(encoding="utf-8").split("[[entry]]")[1:]
    chosen = [b for b in blocks if any(f'name = "{name}"\n' in b for name in names)]
    assert len(chosen) == len(names)
    return "".join("[[entry]]" + block for block in chosen)


def test_each_entry_names_its_controller_and_schedule(tmp_path):
    for folder in ("tracking", "zillen-oring"):
        shutil.copytree(DATASETS / folder, tmp_path / folder)
    manifest = tmp_path / "manifest.toml"
    manifest.write_text(_entries(ENTRIES), encoding="utf-8")
    report, junit = tmp_path / "check.json", tmp_path / "check.xml"
    result = CliRunner().invoke(
        app, ["check", str(manifest), "--json", str(report), "--junit", str(junit), "--scheduler", "serial"]
    )
    assert result.exit_code == 0, result.output
    # the log stores its controller (tracking/controller.toml: gain set 5 = lambda 90, KD 30 of
    # Table 1) and its mode channel; the simulation reads tracking/controller.toml (schedule 4/8 s)
    # and takes lambda and KD from its gain_set option
    logged = (
        "controller: the log's parameters, gain set 5 (lambda 90 1/s, KD 30 N s/m); "
        "schedule from the log's mode channel"
    )
    expected = {
        "tracking replay": [logged],
        "tracking simulation": [
            f"controller: {tmp_path / 'tracking' / 'controller.toml'}, with the lambda and KD of Table 1's gain "
            "set 5; schedule 4/8 s (compensation/adaptation start)"
        ],
        "tracking closed loop with ideal sensors": [logged],
    }
    lines = result.output.splitlines()
    for name, [line] in expected.items():
        assert f"{name}: {line}" in lines
    assert not any(line.startswith("Zillen O-ring Coulomb levels:") for line in lines)
    assert json.loads(report.read_text())["provenance"] == expected
    properties = ET.parse(junit).getroot().find("properties")
    assert properties is not None
    got = [(p.get("name"), p.get("value")) for p in properties]
    assert got == [(name, line) for name, [line] in expected.items()]

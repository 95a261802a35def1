"""The regression gate: manifest parsing, verdicts, exit codes, JUnit XML, --update."""

from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool.check import ManifestError, check, load_manifest, updated_manifest_text
from lugretool.cli import app

DATASETS = Path(__file__).resolve().parents[2] / "datasets"

# Zillen's levels by the upstream method (friction = F - p A, first 15 samples dropped, mean of
# the samples above and below the mean): 1 bar +5.813 / -3.358 N, 7 bar +9.737 / -5.526 N.
MANIFEST = """
[[entry]]
name = "zillen"
operation = "identify-friction"
logs = ["zillen-oring/O-ring257_1bar.csv", "zillen-oring/O-ring257_7bar.csv"]
options = { method = "levels", mapping = "zillen-oring/mapping.toml", area = 0.0005187476329423806 }
[entry.expect]
"O-ring257_1bar.positive" = { value = 5.813, rel = 0.05, source = "upstream" }
"O-ring257_7bar.negative" = { value = -5.526, rel = 0.05, source = "upstream" }
"O-ring257_7bar.positive" = { value = 9.0, abs = 1.0 }
friction_rises_with_pressure = true
"""


@pytest.fixture
def workspace(tmp_path):
    shutil.copytree(DATASETS / "zillen-oring", tmp_path / "zillen-oring")
    manifest = tmp_path / "manifest.toml"
    manifest.write_text(MANIFEST)
    return manifest


def test_passing_manifest(workspace):
    outcome = check(workspace)
    assert outcome.exit_code == 0, outcome.verdicts
    got = outcome.results["zillen"]
    assert got["O-ring257_1bar.positive"] == pytest.approx(5.813, rel=0.05)
    assert got["friction_rises_with_pressure"] is True


def test_tampered_value_is_a_regression_naming_the_quantity(workspace, tmp_path):
    workspace.write_text(MANIFEST.replace("value = 5.813", "value = 7.5"))
    runner = CliRunner()
    junit = tmp_path / "junit.xml"
    report = tmp_path / "check.json"
    result = runner.invoke(app, ["check", str(workspace), "--junit", str(junit), "--json", str(report)])
    assert result.exit_code == 1
    assert "O-ring257_1bar.positive" in result.output and "FAIL" in result.output
    # JUnit XML in the common layout: testsuite > testcase > failure with a message
    suite = ET.parse(junit).getroot()
    assert suite.tag == "testsuite" and suite.get("tests") == "4" and suite.get("failures") == "1"
    failures = [case for case in suite.iter("testcase") if case.find("failure") is not None]
    assert [case.get("name") for case in failures] == ["O-ring257_1bar.positive"]
    assert "expected 7.5" in failures[0].find("failure").get("message")
    data = json.loads(report.read_text())
    assert data["exit_code"] == 1


def test_corrupt_log_exits_2_naming_the_file(workspace):
    log = workspace.parent / "zillen-oring" / "O-ring257_7bar.csv"
    log.write_text("0.0 1.0 2.0\nnot numbers at all\n")
    result = CliRunner().invoke(app, ["check", str(workspace)])
    assert result.exit_code == 2
    assert "O-ring257_7bar.csv" in result.output and "zillen" in result.output


@pytest.mark.parametrize(
    "text, message",
    [
        ("[[entry]]\nname = 'a'\noperation = 'dance'\nlogs = ['x']\n[entry.expect]\nq = 1\n", "operation"),
        ("[[entry]]\nname = 'a'\noperation = 'replay'\n[entry.expect]\nq = 1\n", "needs at least one log"),
        ("[[entry]]\nname = 'a'\noperation = 'replay'\nlogs = ['x']\n", "expect"),
        (
            "[[entry]]\nname = 'a'\noperation = 'replay'\nlogs = ['x']\n[entry.expect]\nq = { value = 1, rel = -1 }\n",
            "rel must be",
        ),
        ("nonsense = 1\n", "unknown top-level key"),
        ("[[entry\n", "not valid TOML"),
    ],
)
def test_broken_manifest_names_the_problem(tmp_path, text, message):
    manifest = tmp_path / "m.toml"
    manifest.write_text(text)
    with pytest.raises(ManifestError, match=message):
        load_manifest(manifest)
    result = CliRunner().invoke(app, ["check", str(manifest)])
    assert result.exit_code == 2


def test_missing_log_is_broken_input(tmp_path):
    manifest = tmp_path / "m.toml"
    manifest.write_text(
        "[[entry]]\nname = 'gone'\noperation = 'replay'\nlogs = ['none.mcap']\n[entry.expect]\nsigma1_hat_final = 1.0\n"
    )
    outcome = check(manifest)
    assert outcome.exit_code == 2 and "none.mcap" in outcome.errors["gone"]


def test_update_shows_the_diff_and_writes_only_with_yes(workspace):
    outcome = check(workspace)
    text, changes = updated_manifest_text(workspace, outcome)
    # only the value without a source follows the result
    assert len(changes) == 1 and '"O-ring257_7bar.positive"' in changes[0]
    assert "value = 5.813" in text and "value = 9.0," not in text
    before = workspace.read_text()
    shown = CliRunner().invoke(app, ["check", str(workspace), "--update"])
    assert shown.exit_code == 0 and "--yes" in shown.output
    assert workspace.read_text() == before
    written = CliRunner().invoke(app, ["check", str(workspace), "--update", "--yes"])
    assert written.exit_code == 0
    entry = load_manifest(workspace)[0]
    got = outcome.results["zillen"]["O-ring257_7bar.positive"]
    assert entry.expect["O-ring257_7bar.positive"].value == got
    assert entry.expect["O-ring257_7bar.positive"].abs == 1.0
    assert entry.expect["O-ring257_1bar.positive"].value == 5.813


CHURN_MANIFEST = """
[[entry]]
name = "churn"
operation = "replay"
logs = ["log.mcap"]
[entry.expect]
same = { value = 0.1, rel = 0.01 }     # moved in the 17th digit: kept
nudged = { value = 2.0, rel = 0.01 }   # within tolerance but moved by 1e-9 relative: rewritten
outside = { value = 3.0, rel = 0.01 }  # out of tolerance: rewritten
flag = true
"""


def test_update_leaves_last_digit_noise_alone(tmp_path):
    """Issue: 'check --update --yes churns'. Only values out of tolerance or moved by more than
    1e-12 relative are rewritten; 0.1 against 0.1 + 1 ulp (a BLAS or machine difference) is not."""
    from lugretool.check import CheckOutcome
    from lugretool.check.update import CHURN

    (tmp_path / "log.mcap").write_bytes(b"")
    manifest = tmp_path / "m.toml"
    manifest.write_text(CHURN_MANIFEST)
    noisy = float(np.nextafter(0.1, 1.0))  # 0.1 + 1.4e-17
    assert noisy != 0.1 and abs(noisy - 0.1) < CHURN * 0.1
    results = {"churn": {"same": noisy, "nudged": 2.0 * (1 + 1e-9), "outside": 3.5, "flag": True}}
    text, changes = updated_manifest_text(manifest, CheckOutcome(results=results))
    expect = {q: x.value for q, x in load_manifest(_written(manifest, text))[0].expect.items()}
    assert expect == {"same": 0.1, "nudged": 2.0 * (1 + 1e-9), "outside": 3.5, "flag": True}
    assert len(changes) == 2 and "same" not in "".join(changes)


def _written(path, text):
    path.write_text(text)
    return path

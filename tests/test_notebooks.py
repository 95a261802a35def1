"""The five notebooks run top to bottom, as a user would run them from notebooks/, each checked
against what it prints."""

from __future__ import annotations

import json
import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

#: slow: the notebooks, the README walk and the cold start (pyproject.toml markers)
pytestmark = pytest.mark.slow

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def test_there_are_five_notebooks():
    assert [p.name for p in NOTEBOOKS] == [
        "01_identify.ipynb",
        "02_replay.ipynb",
        "03_simulate.ipynb",
        "04_sweep.ipynb",
        "05_dynamic.ipynb",
    ]


def _execute(path: Path):
    notebook = nbformat.read(path, as_version=4)
    # stored with outputs cleared
    assert all(not cell.get("outputs") for cell in notebook.cells if cell.cell_type == "code")
    client = NotebookClient(
        notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    return [cell for cell in notebook.cells if cell.cell_type == "code"]


def _printed(cell) -> str:
    return "".join(out.get("text", "") for out in cell.get("outputs", []) if out.get("output_type") == "stream")


def _shows_a_png(cell) -> bool:
    return any("image/png" in out.get("data", {}) for out in cell.get("outputs", []))


def _expected(entry_name: str) -> dict:
    """The expected values of a datasets/manifest.toml entry: what the regression gate holds."""
    from lugretool.check import load_manifest

    manifest = Path(__file__).resolve().parents[1] / "datasets" / "manifest.toml"
    (entry,) = [e for e in load_manifest(manifest) if e.name == entry_name]
    return entry.expect


NUMBER = r"([-+]?[0-9.]+(?:e[-+]?[0-9]+)?)"


def test_identify_notebook_prints_the_identified_map():
    """01: the identified Fc, Fs, vs, sigma2 it prints are the regression gate's values (to the
    5 digits printed), the truth it prints is the preset's, and the error column follows."""
    cells = _execute(NOTEBOOKS[0])
    text = _printed(cells[2])
    rows = re.findall(rf"(\w+)\s+identified\s+{NUMBER}\s+truth\s+{NUMBER}\s+error\s+{NUMBER} %", text)
    assert [r[0] for r in rows] == ["coulomb_friction", "static_friction", "stribeck_velocity", "sigma2"]
    regression, truth = _expected("friction sweep regression"), _expected("friction sweep against the truth")
    for name, got, want, error in rows:
        got, want, error = float(got), float(want), float(error)
        assert got == pytest.approx(regression[name].value, rel=1e-4)  # printed with 5 digits
        assert want == truth[name].value  # 64.3 N, 75 N, 0.02 m/s, 89.9 N s/m
        assert truth[name].passes(got)
        assert error == pytest.approx(100 * (got / want - 1), abs=0.01)
    assert "coulomb_friction" in _printed(cells[1])  # the summary
    assert _shows_a_png(cells[3])
    # its plant file, after friction then valve: the valve step's header, the friction still marked
    plant = _printed(cells[5])
    assert plant.startswith("# Plant identified by lugretool identify valve")
    assert "Stribeck velocity vs (identified, plateau, 95 % CI" in plant


def test_replay_notebook_reproduces_the_logged_estimates():
    """02: replaying the tracking log with the paper law gives the log's own sigma-hat series
    (issue 6 acceptance: 1e-9 relative), and each of the four laws prints its sigma1_hat drift
    from the nominal 93.1 N s/m."""
    cells = _execute(NOTEBOOKS[1])
    differences = re.findall(rf"(sigma[012]_hat) max relative difference to the log: {NUMBER}", _printed(cells[2]))
    assert [d[0] for d in differences] == ["sigma0_hat", "sigma1_hat", "sigma2_hat"]
    assert all(float(d[1]) <= 1e-9 for d in differences)
    laws = re.findall(r"^(\w+)\s+sigma1_hat 93.1 -> ", _printed(cells[3]), flags=re.M)
    assert laws == ["paper", "projection", "leakage", "deadzone"]
    assert _shows_a_png(cells[4])


def test_simulate_notebook_prints_its_metrics():
    """03: the findings and the window table it prints are those of the metrics.json it wrote."""
    cells = _execute(NOTEBOOKS[2])
    report = Path(re.search(r"report: (.+)", _printed(cells[0])).group(1).strip())
    assert report.name == "report.html" and report.exists()
    metrics = json.loads((report.parent / "metrics.json").read_text())
    # one short line per finding: "short name: yes|no, figure", or "short name: not judged: why"
    from lugretool.sim.findings import SHORT

    lines = _printed(cells[1]).splitlines()
    assert len(lines) == len(metrics["findings"])
    for line, finding in zip(lines, metrics["findings"], strict=True):
        verdict = {True: ": yes, ", False: ": no, ", None: ": not judged: "}[finding["holds"]]
        assert line.startswith(SHORT[finding["finding"]] + verdict), line
        assert len(line) <= 100
    printed = re.findall(rf"peak\s+{NUMBER} mm\s+rms\s+{NUMBER} mm", _printed(cells[2]))
    windows = [w for run in metrics["runs"].values() for w in run["windows"]]
    assert len(printed) == len(windows) == 2 * 3  # gain sets 1 and 5, three 15 s windows of 45 s
    for (peak, rms), w in zip(printed, windows, strict=True):
        assert float(peak) == pytest.approx(1e3 * w["peak_error"], abs=0.005)
        assert float(rms) == pytest.approx(1e3 * w["rms_error"], abs=0.005)
    assert _shows_a_png(cells[3])
    described = cells[4]["outputs"][0]["data"]["text/plain"]
    assert "sigma1_hat" in described and "count" in described


def test_sweep_notebook_answers_its_question():
    """04: 3 cutoffs x 3 noise draws = 9 runs; the answer names its target, its share of the
    runs and what decides it, the report exists, and its targets figure shows."""
    cells = _execute(NOTEBOOKS[3])
    assert _printed(cells[0]) == "9 runs\n"
    answer = _printed(cells[1])
    assert re.match(r"cm-level peak error \(last_window.peak_error >= 0.01\): reached in \d+ % of 9 runs;", answer)
    assert "sensors.cutoff_frequency" in answer and "sensors.position_noise" in answer
    report = Path(re.search(r"report: (.+)", answer).group(1).strip())
    assert report.name == "report.html" and report.exists()
    assert _shows_a_png(cells[4])


def test_dynamic_notebook_recovers_the_bristles():
    """05: sigma0 = 3e4 N/m and sigma1 = 300 N s/m of the simulated bench are recovered (within
    their own 95 % intervals' order: 1 % and 3 %), written to the plant file, and a log that
    loads the bristles only slowly (the friction sweep) is refused on sigma1 with the reason."""
    cells = _execute(NOTEBOOKS[4])
    assert "force ramps" in _printed(cells[0])
    found = _printed(cells[1])
    sigma0 = float(re.search(rf"sigma0 = {NUMBER} N/m", found).group(1))
    sigma1 = float(re.search(rf"sigma1 = {NUMBER} N s/m", found).group(1))
    assert sigma0 == pytest.approx(3e4, rel=0.01)
    assert sigma1 == pytest.approx(300.0, rel=0.03)
    assert "'sigma0 = " in found and "'sigma1 = " in found  # the plant file's lines
    assert _printed(cells[2]).startswith("not determined: sigma1: its 95 % interval")

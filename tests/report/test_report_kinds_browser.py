"""Every kind of report the commands write, opened in headless Chromium from file:// with no
network (tests/browser.py): simulate's protocol report, replay (two laws that coincide),
validate, identify friction, valve, dynamic and greybox, and sweep.

Each report is written by its command from the shipped logs or a short simulation. In the
browser, every figure of the page must have drawn every one of its traces (a line path with
points, or markers, counted in the SVG), the page must raise no JavaScript error and request
nothing but itself, and its first screen must not be blank.
"""

from __future__ import annotations

import base64
import os
import re
from pathlib import Path

import pytest
from browser import pixel_spread
from test_report_browser import save_small_png
from typer.testing import CliRunner

from lugretool.cli.app import app

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "datasets"
SWEEP = """question = "Does sigma1 move the peak error?"
[run]
scenario = "tracking"
duration = 2.0
[grid]
friction.sigma1 = [100.0, 200.0]
[monte_carlo]
samples = 2
seed = 1
sensors.position_noise = { distribution = "lognormal", median = 6e-5, sigma = 1.0 }
[[target]]
name = "small"
metric = "peak_error"
max = 0.5
"""


def _commands(out: Path) -> dict[str, tuple[list[str], Path]]:
    """kind -> (command line, the report it writes)."""
    serial = ["--scheduler", "serial"]
    tracking = str(DATA / "tracking" / "log.mcap")
    identify = ["identify"]
    return {
        "simulate": (
            ["simulate", "--gain-set", "1,2", "--duration", "4", "--log-format", "csv", "--out", str(out / "sim")],
            out / "sim" / "report.html",
        ),
        "replay": (
            ["replay", tracking, "--compare", "paper,projection", "--out", str(out / "replay"), *serial],
            out / "replay" / "report.html",
        ),
        "validate": (
            ["validate", tracking, "--levels", "inverse,pressure", "--out", str(out / "validate"), *serial],
            out / "validate" / "report.html",
        ),
        "identify friction": (
            [*identify, "friction", str(DATA / "friction-sweep" / "log.mcap"), "--out", str(out / "f.toml")]
            + ["--report", str(out / "friction"), *serial],
            out / "friction" / "report.html",
        ),
        "identify valve": (
            [*identify, "valve", str(DATA / "valve-test" / "log.mcap"), "--out", str(out / "v.toml")]
            + ["--report", str(out / "valve"), *serial],
            out / "valve" / "report.html",
        ),
        "identify dynamic": (
            [*identify, "dynamic", str(out / "presliding" / "log.mcap"), "--out", str(out / "d.toml")]
            + ["--report", str(out / "dynamic"), *serial],
            out / "dynamic" / "report.html",
        ),
        "identify greybox": (
            [*identify, "greybox", tracking, "--fit", "sigma0", "--out", str(out / "g.toml")]
            + ["--report", str(out / "greybox"), *serial],
            out / "greybox" / "report.html",
        ),
        "sweep": (
            ["sweep", str(out / "sweep.toml"), "--out", str(out / "sweep"), *serial],
            out / "sweep" / "report.html",
        ),
    }


KINDS = list(_commands(Path(".")))


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    out = tmp_path_factory.mktemp("kinds")
    (out / "sweep.toml").write_text(SWEEP)
    runner = CliRunner()
    presliding = ["simulate", "--scenario", "presliding", "--no-noise", "--out", str(out / "presliding")]
    done = runner.invoke(app, presliding)
    assert done.exit_code == 0, done.output
    pages = {}
    for kind, (args, page) in _commands(out).items():
        done = runner.invoke(app, args)
        assert done.exit_code == 0, f"{kind}: {done.output}"
        pages[kind] = page
    return pages


@pytest.mark.parametrize("kind", KINDS)
def test_each_kind_of_report_draws_every_figure(browser, reports, kind):
    path = reports[kind]
    text = path.read_text()
    figures = len(re.findall(r"data-figure='", text))
    assert figures >= 1, kind
    assert not list(path.parent.rglob("*.png")) and "<img" not in text  # no static figure unless asked
    view = browser.open(path)
    assert view.state == "rendered", view.errors
    assert view.errors == []
    assert view.foreign_requests == [] and view.requests == [view.url]
    assert len(view.figures) == figures
    for figure in view.figures:
        assert figure["traces"] >= 1 and figure["drawn"] == figure["traces"], (kind, figure)
    spread, inked = pixel_spread(view.screenshot)
    assert spread > 20 and inked > 0.01, (kind, spread, inked)  # not a blank screen
    target = os.environ.get("LUGRETOOL_SCREENSHOT")
    if target and kind == "simulate":  # the README's picture: the first gain set's panels
        save_small_png(_figure_shot(browser, "figure-1"), Path(target))


def _figure_shot(browser, figure: str) -> bytes:
    """A PNG of one figure of the open page, with its heading."""
    x, y, width, height = browser.evaluate(
        f"(() => {{ const r = document.getElementById('{figure}').getBoundingClientRect();"
        " return [r.left + scrollX, r.top + scrollY - 40, r.width, r.height + 40]; })()"
    )
    clip = {"x": x, "y": y, "width": width, "height": min(height, 1000), "scale": 1}
    shot = browser.call(
        "Page.captureScreenshot", {"format": "png", "clip": clip, "captureBeyondViewport": True}, page=browser.page
    )
    return base64.b64decode(shot["data"])


def test_replay_names_the_laws_that_coincide(reports):
    """paper and projection (no upper bounds reached) give the same estimates on this log."""
    text = reports["replay"].read_text()
    assert "Laws paper and projection coincide" in text
    assert '"dash":"solid"' in text and '"dash":"dash"' in text  # one pattern per law

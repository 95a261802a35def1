"""Interactive pages in a real headless Chromium (tests/browser.py), opened from file:// with
no network.

The page is protocol-like: two gain sets of the paper's tracking test simulated for 40 s (all
three phases of the schedule), eight linked panels each, measured against estimated friction,
a friction map (samples and the bench's static map), a table, a figure of a log with a dropout
(a NaN gap, a trace on its own time base) that is linked to nothing. What the browser drew is
compared with what the page was given: traces per figure, subplots, legend entries. Then a
user's actions, as mouse events: a drag in one panel zooms every panel of both gain sets to the
dragged interval (and not the unlinked figure), a click on a legend entry hides that trace, and
hovering reads the values out with their units.

``LUGRETOOL_SCREENSHOT=docs/img/report.png`` saves the page's first screen there (the README's
picture).
"""

from __future__ import annotations

import base64
import io
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from browser import Browser, pixel_spread

from lugretool.report.interactive import InteractivePage, Panel, Trace, XYPanel
from lugretool.report.simreport import protocol_panels  # the panels the protocol report draws

DURATION = 40.0  # [s] no compensation until 15 s, fixed estimates until 30 s, then adaptation
GAIN_SETS = (1, 3)


@pytest.fixture(scope="module")
def protocol_page(tmp_path_factory):
    from lugretool.model.lugre import static_friction_map
    from lugretool.params import preset
    from lugretool.params.presets import with_gain_set
    from lugretool.sim import scenarios
    from lugretool.sim.run import simulate

    setup = preset("sobczyk2016")
    results = {}
    for n in GAIN_SETS:
        scenario = scenarios.tracking(duration=DURATION, period=setup.controller.control_period)
        results[n] = simulate(with_gain_set(setup, n), scenario, seed=0, noise=True)
    page = InteractivePage("lugretool simulate: adaptive LuGre compensation, the paper's test")
    page.text(f"Gain sets {', '.join(map(str, GAIN_SETS))} of Table 1, {DURATION:g} s each at 1 kHz.")
    page.table(
        ["set", "rms error [mm]"],
        [[str(n), f"{1e3 * np.sqrt(np.mean(r.tracking_error**2)):.2f}"] for n, r in results.items()],
    )
    for n, result in results.items():
        page.heading(f"Gain set {n}")
        page.time_panels(protocol_panels(result), result.time)
    f = setup.plant.friction
    r = results[GAIN_SETS[0]]
    v = np.linspace(-0.6, 0.6, 401)
    curve = [static_friction_map(x, f.coulomb_friction, f.static_friction, f.stribeck_velocity, f.sigma2) for x in v]
    page.heading("Friction map")
    page.xy_panel(
        XYPanel(
            "friction against velocity",
            "velocity [m/s]",
            "m/s",
            "friction [N]",
            [
                Trace("samples", r.data["true_friction"], "N", "markers", x=r.data["true_velocity"]),
                Trace("static map", curve, "N", "predicted", x=v),
            ],
        )
    )
    t = r.time
    dropped = r.data["pressure_1"] / 1e5
    dropped[(t > 10.0) & (t < 10.5)] = np.nan  # a sensor dropout
    windows = np.arange(2.5, DURATION, 5.0)
    page.heading("A log with a dropout")
    page.time_panels(
        [
            Panel(
                "pressure 1",
                "pressure [bar]",
                [
                    Trace("p1", dropped, "bar", "measured"),
                    Trace(
                        "window mean",
                        [np.nanmean(dropped[np.abs(t - w) < 2.5]) for w in windows],
                        "bar",
                        "markers",
                        x=windows,
                    ),
                ],
            )
        ],
        t,
        link=None,
    )
    path = tmp_path_factory.mktemp("report") / "report.html"
    page.write(path)
    # traces, subplots and legend entries of each figure, in page order
    expected = [(11, 8, 11)] * len(GAIN_SETS) + [(2, 1, 2), (2, 1, 2)]
    return path, expected


@pytest.fixture(scope="module")
def browser():
    with Browser(width=1280, height=900) as b:
        yield b


def test_every_figure_draws_its_data_without_errors(browser, protocol_page):
    path, expected = protocol_page
    view = browser.open(path)
    assert view.state == "rendered", view.errors
    assert view.errors == []
    assert view.foreign_requests == [] and view.requests == [view.url]
    drawn = [(f["traces"], f["subplots"], f["legend_items"]) for f in view.figures]
    assert drawn == expected
    for figure in view.figures:
        assert figure["drawn"] == figure["traces"], figure  # every trace drew a line or markers
    assert view.figures[len(GAIN_SETS)]["points"] > 100  # the friction map's samples
    spread, inked = pixel_spread(view.screenshot)
    assert spread > 20 and inked > 0.03, (spread, inked)  # not a blank screen
    notes = browser.evaluate("Array.from(document.querySelectorAll('details.decimation summary'), e => e.textContent)")
    assert len(notes) == len(expected) and notes[0].startswith("Decimated for display (min/max envelopes of ")
    target = os.environ.get("LUGRETOOL_SCREENSHOT")
    if target:
        save_small_png(view.screenshot, Path(target))


def figures_of(text: str) -> list[dict]:
    specs = re.findall(r"<script type='application/json' data-figure='[^']+'>(.*?)</script>", text)
    return [json.loads(s) for s in specs]


def decoded(array: dict) -> np.ndarray:
    return np.frombuffer(base64.b64decode(array["bdata"]), dtype={"f4": np.float32, "f8": np.float64}[array["dtype"]])


#: the x range of every x axis, figure by figure
RANGES = (
    "Array.from(document.querySelectorAll('.js-plotly-plot'), d => Object.keys(d._fullLayout)"
    ".filter(k => /^xaxis\\d*$/.test(k)).sort().map(k => d._fullLayout[k].range.map(Number)))"
)
Y8 = "document.getElementById('figure-0')._fullLayout.yaxis8.range"


def ranges(browser) -> list[list[list[float]]]:
    """The x range of every x axis, figure by figure."""
    return browser.evaluate(RANGES)


def test_a_drag_in_one_panel_zooms_every_linked_panel(browser, protocol_page):
    path, _ = protocol_page
    assert browser.open(path).state == "rendered"
    before = ranges(browser)
    before_y = browser.evaluate("document.getElementById('figure-0')._fullLayout.yaxis8.range")
    # the plotting area of the second gain set's pressure panel (subplot x3y3), in page pixels
    x0, x1, y, start, stop, pixel = browser.evaluate(
        "(() => { const d = document.querySelectorAll('.js-plotly-plot')[1]; const a = d._fullLayout.xaxis3;"
        " const e = d.querySelector('.draglayer .x3y3 .nsewdrag'); e.scrollIntoView({block: 'center'});"
        " const r = e.getBoundingClientRect();"
        " const x0 = Math.round(r.left + 0.25 * r.width), x1 = Math.round(r.left + 0.5 * r.width);"
        " return [x0, x1, Math.round(r.top + 0.5 * r.height), a.p2d(x0 - r.left), a.p2d(x1 - r.left),"
        " a.p2d(1) - a.p2d(0)]; })()"
    )
    browser.drag(x0, y, x1, y)
    # the page relays the zoom to every linked panel: wait for all of them (a busy machine is slow)
    after = browser.wait_for(
        RANGES,
        lambda r: all(
            a != b
            for f, g in zip(r[: len(GAIN_SETS)], before[: len(GAIN_SETS)], strict=True)
            for a, b in zip(f, g, strict=True)
        ),
    )
    for figure in after[: len(GAIN_SETS)]:  # both gain sets, all eight panels: the dragged interval
        for axis in figure:
            assert axis == pytest.approx([start, stop], abs=0.5 * pixel)
    assert 0.2 * DURATION < stop - start < 0.3 * DURATION
    assert after[len(GAIN_SETS) :] == before[len(GAIN_SETS) :]  # the friction map and the unlinked log
    # every panel's y range now fits the points it shows: the friction panel (y8) of the first
    # gain set, from the page's own data, 5 % of the span padded on each side
    first = figures_of(path.read_text())[0]
    lo, hi = np.inf, -np.inf
    for trace in (t for t in first["data"] if t["yaxis"] == "y8"):
        tx, ty = decoded(trace["x"]), decoded(trace["y"])
        inside = (tx >= start) & (tx <= stop)
        inside[:-1] |= (tx[:-1] < start) & (tx[1:] >= start)  # neighbours of the edges
        inside[1:] |= (tx[1:] > stop) & (tx[:-1] <= stop)
        lo, hi = min(lo, ty[inside].min()), max(hi, ty[inside].max())
    pad = 0.05 * (hi - lo)
    fitted = browser.wait_for(Y8, lambda r: r != before_y)
    assert fitted == pytest.approx([lo - pad, hi + pad], rel=1e-6)
    # a double click zooms every linked panel back out, time and values
    for _ in range(3):  # plotly takes two clicks over 300 ms apart as two single clicks: try again
        took = browser.double_click(x0, y)
        if browser.wait_for(RANGES, lambda r: r == before, timeout=5.0) == before or took < 0.25:
            break
    assert ranges(browser) == before
    assert browser.wait_for(Y8, lambda r: r == before_y, timeout=5.0) == before_y


def test_a_click_on_a_legend_entry_hides_its_trace(browser, protocol_page):
    path, _ = protocol_page
    view = browser.open(path)
    assert view.state == "rendered"
    x, y = browser.evaluate(
        "(() => { const r = document.querySelector('#figure-0 .legend .traces .legendtoggle').getBoundingClientRect();"
        " return [r.left + r.width / 2, r.top + r.height / 2]; })()"
    )
    browser.click(x, y)
    # plotly waits out a double click before it acts on a single one
    visible = browser.wait_for(
        "document.getElementById('figure-0').data.map(t => t.visible === undefined ? true : t.visible)",
        lambda v: v[0] != True,  # noqa: E712 (the value may be the string 'legendonly')
    )
    assert visible == ["legendonly"] + [True] * 10
    after = browser.evaluate(
        "Array.from(document.querySelectorAll('#figure-0 .scatterlayer .trace'), t => t.style.opacity || '1')"
    )
    assert len(after) == 10  # plotly no longer draws the hidden trace


def test_hover_reads_out_values_with_units(browser, protocol_page):
    path, _ = protocol_page
    assert browser.open(path).state == "rendered"
    x, y = browser.evaluate(
        "(() => { const e = document.querySelector('#figure-0 .draglayer .x8y8 .nsewdrag');"
        " e.scrollIntoView({block: 'center'}); const r = e.getBoundingClientRect();"
        " return [r.left + 0.6 * r.width, r.top + 0.5 * r.height]; })()"
    )
    browser.hover(x, y)
    text = browser.wait_for("document.querySelector('#figure-0 .hoverlayer').textContent", lambda t: bool(t))
    assert "true: " in text and "estimate: " in text and text.count(" N") >= 2, text


def save_small_png(png: bytes, target: Path) -> None:
    """The screenshot as a 256-colour PNG (a fraction of the size, the same picture)."""
    from PIL import Image

    image = Image.open(io.BytesIO(png)).convert("RGB").quantize(256)
    target.parent.mkdir(parents=True, exist_ok=True)
    image.save(target, optimize=True)

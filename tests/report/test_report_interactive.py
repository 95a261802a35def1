"""The interactive page builder, read back without a browser (tests/report/test_report_browser.py
opens the same pages in Chromium).

Checked against what the page was given: the figure JSON decodes to the decimated series
(float32 round trip of :func:`lugretool.report.decimate.envelope`), panels share one time axis,
the decimation each series underwent is stated, the inlined plotly.js unpacks to the very bundle
plotly ships, and nothing is imported or written that should not be.
"""

from __future__ import annotations

import base64
import gzip
import html
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from lugretool.report.decimate import envelope
from lugretool.report.interactive import InteractivePage, Panel, Trace, XYPanel


def figures_of(text: str) -> list[dict]:
    return [
        json.loads(s) for s in re.findall(r"<script type='application/json' data-figure='[^']+'>(.*?)</script>", text)
    ]


def decoded(array: dict) -> np.ndarray:
    return np.frombuffer(base64.b64decode(array["bdata"]), dtype={"f4": np.float32, "f8": np.float64}[array["dtype"]])


@pytest.fixture
def page():
    t = np.arange(30_001) * 1e-3  # 30 s at 1 kHz
    y = np.sin(2 * t)
    p = InteractivePage("test page", width=1100, columns=500)
    p.heading("run")
    p.text("a <b>paragraph</b> & more")
    p.table(["name", "value [m]"], [["peak", "0.25"]])
    p.time_panels(
        [
            Panel(
                "position",
                "position [m]",
                [Trace("measured", y, "m", "measured"), Trace("model", 0.9 * y, "m", "predicted")],
            ),
            Panel("command", "command [1]", [Trace("u", np.cos(t), "1")], height=100),
        ],
        t,
    )
    p.xy_panel(
        XYPanel(
            "friction map",
            "velocity [m/s]",
            "m/s",
            "friction [N]",
            [Trace("samples", 50 * np.tanh(y / 0.1), "N", "markers", x=y), Trace("fit", [-50, 50], "N", x=[-1, 1])],
        )
    )
    return p, t, y


def test_figure_json_holds_the_envelopes(page):
    p, t, y = page
    time_figure, xy = figures_of(p.html())
    measured, model, command = time_figure["data"]
    expected = envelope(t, y, 500)
    assert np.array_equal(decoded(measured["x"]), expected.x.astype(np.float32))
    assert np.array_equal(decoded(measured["y"]), expected.y.astype(np.float32))
    assert decoded(model["y"]).max() == np.float32(0.9 * y.max())
    # the predicted trace is drawn dashed, translucent and after (over) the measured one
    assert model["line"]["dash"] == "dash" and model["opacity"] < 1 and measured["line"]["dash"] == "solid"
    # units in the hover read-out, panels on one time axis, one legend each
    assert measured["hovertemplate"].startswith("measured: %{y:.5g} m") and " 1<" in command["hovertemplate"]
    layout = time_figure["layout"]
    assert layout["xaxis2"]["matches"] == "x" and command["xaxis"] == "x2" and command["legend"] == "legend2"
    assert layout["yaxis"]["title"]["text"] == "position [m]"
    assert xy["data"][0]["mode"] == "markers" and "%{x:.5g} m/s" in xy["data"][0]["hovertemplate"]
    assert decoded(xy["data"][1]["x"]).tolist() == [-1, 1]  # a two-point fit is drawn whole


def test_page_states_how_far_it_decimated(page):
    p, t, y = page
    record = p.decimation
    assert [d.trace for d in record] == [
        "position: measured",
        "position: model",
        "command: u",
        "friction map: samples",
        "friction map: fit",
    ]
    first = record[0]
    assert first.samples == 30_001 and first.points == envelope(t, y, 500).points and first.method == "envelope"
    assert record[-1].factor == 1.0 and record[3].method == "scatter"
    text = p.html()
    summary = html.escape(f"up to {max(d.factor for d in record[:3]):.0f}x, ")
    assert summary in text and "min/max envelopes of 500 pixel columns" in text
    assert f"<td class='num'>30001</td><td class='num'>{first.points}</td>" in text


def test_text_is_escaped_and_links_follow_the_key(page):
    p, _, _ = page
    text = p.html()
    assert "a &lt;b&gt;paragraph&lt;/b&gt; &amp; more" in text
    assert "data-link='time'" in text and text.count("data-link=''") == 1  # the x-y figure is on its own
    md = p.markdown()
    assert "| peak | 0.25 |" in md and "*Interactive figure in the HTML report: position; command.*" in md


def _plotly_offline():
    """plotly's own accessors of its bundle (the reference), imported without keeping the
    warnings filter plotly adds on import."""
    import warnings

    with warnings.catch_warnings():
        from plotly import offline
    return offline


def test_inline_bundle_is_plotly_js_itself(page, tmp_path, monkeypatch):
    get_plotlyjs, get_plotlyjs_version = _plotly_offline().get_plotlyjs, _plotly_offline().get_plotlyjs_version

    from lugretool.report import _plotly

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    _plotly.packed_plotly_js.cache_clear()
    try:
        p, _, _ = page
        (written,) = p.write(tmp_path / "out" / "report.html")
        text = written.read_text()
        packed = re.search(r"<script type='application/octet-stream' id='lugretool-plotly'>(.*?)</script>", text)
        assert gzip.decompress(base64.b64decode(packed.group(1))).decode() == get_plotlyjs()
        (cached,) = (tmp_path / "cache" / "lugretool" / "plotly").iterdir()
        assert cached.name == f"plotly-{get_plotlyjs_version()}-{len(get_plotlyjs().encode())}.min.js.gz.b64"
        assert cached.read_text() == packed.group(1)  # packed once, then read back
        assert not re.search(r"(src|href)=['\"]?https?:", text.replace(packed.group(1), ""))
        assert sorted(x.name for x in (tmp_path / "out").iterdir()) == ["report.html"]  # no temporary left
    finally:
        _plotly.packed_plotly_js.cache_clear()


def test_bundle_beside_is_written_once(page, tmp_path):
    get_plotlyjs_version = _plotly_offline().get_plotlyjs_version

    p, _, _ = page
    bundle = f"plotly-{get_plotlyjs_version()}.min.js"
    first = p.write(tmp_path / "a.html", javascript="beside")
    assert [f.name for f in first] == ["a.html", bundle]
    second = p.write(tmp_path / "b.html", javascript="beside")
    assert [f.name for f in second] == ["b.html"]
    assert f"<script src='{bundle}'></script>" in second[0].read_text()
    assert "lugretool-plotly" not in second[0].read_text().split("<script>")[0]


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="unknown style 'bold'"):
        Trace("a", [1.0], "m", "bold")  # type: ignore[arg-type]
    p = InteractivePage("x")
    with pytest.raises(ValueError, match="at least one panel"):
        p.time_panels([], [0.0])
    with pytest.raises(ValueError, match=r"panel 'a': trace 'b' has shape \(3,\), the time \(4,\)"):
        p.time_panels([Panel("a", "a [1]", [Trace("b", [1.0, 2.0, 3.0], "1")])], np.arange(4.0))
    with pytest.raises(ValueError, match="trace 'b' has no x"):
        p.xy_panel(XYPanel("map", "v [m/s]", "m/s", "F [N]", [Trace("b", [1.0], "N")]))
    with pytest.raises(ValueError, match="javascript must be"):
        p.html(javascript="cdn")  # type: ignore[arg-type]


def test_writing_a_page_imports_no_plotting_library():
    """plotly supplies only its plotly.js file: importing it would add a process-wide warnings
    filter (plotly.tools) and 0.3 s; matplotlib is for the static figures only."""
    code = (
        "import sys, warnings, numpy as np\n"
        "import lugretool.report.interactive as i\n"
        "filters = list(warnings.filters)\n"
        "p = i.InteractivePage('x')\n"
        "p.time_panels([i.Panel('a', 'a [1]', [i.Trace('a', np.zeros(10), '1')])], np.arange(10.0))\n"
        "p.html(javascript='beside')\n"
        "p.html()\n"
        "print('plotly' in sys.modules, 'matplotlib' in sys.modules, warnings.filters == filters)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.split() == ["False", "False", "True"]

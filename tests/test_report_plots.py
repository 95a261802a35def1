"""Report figures: min/max decimation keeps every peak; each figure is drawn once; the HTML
embeds every image.

Expected values are derived by hand from the constructed lines (a spike at a known sample, a
sine whose extremes are known) or counted on matplotlib's own draw calls.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from lugretool.report import plots
from lugretool.report.pages import Page


def test_envelope_keeps_peaks_and_bounds_the_points():
    n = 300_000
    x = np.arange(n) * 1e-3
    y = np.sin(2 * np.pi * x / 7.0)
    y[123_457] = 5.0  # a one-sample spike
    y[200_001] = -4.0
    xd, yd = plots.envelope(x, y, 1100)
    assert len(yd) <= 2 * 1100 + 2
    assert yd.max() == 5.0 and yd.min() == -4.0  # the spikes survive
    assert xd[np.argmax(yd)] == x[123_457] and xd[np.argmin(yd)] == x[200_001]
    assert np.all(np.diff(xd) > 0)  # points stay in time order
    # every run of 273 samples (ceil(300000 / 1100)) keeps its own extremes
    per = -(-n // 1100)
    runs = y[: (n // per) * per].reshape(-1, per)
    kept = set(yd.tolist())
    assert all(r.max() in kept and r.min() in kept for r in runs)


def test_envelope_leaves_short_lines_and_gaps_alone():
    x, y = np.arange(10.0), np.arange(10.0) ** 2
    xd, yd = plots.envelope(x, y, 5)
    assert xd is x and yd is y
    y = np.arange(1000.0)
    y[5] = np.nan
    assert plots.envelope(np.arange(1000.0), y, 10)[1] is y
    flat_x, flat_y = plots.envelope(np.arange(1000.0), np.zeros(1000), 10)
    assert len(flat_y) == 10  # one index per flat run


def test_figure_is_drawn_once_and_html_is_self_contained(tmp_path, monkeypatch):
    import matplotlib.figure

    draws = []
    original = matplotlib.figure.Figure.draw
    monkeypatch.setattr(matplotlib.figure.Figure, "draw", lambda self, r: (draws.append(1), original(self, r))[1])
    plt = plots._pyplot()
    fig, ax = plt.subplots(figsize=(4, 2))
    line = plots.line(ax, np.arange(100_000.0), np.cos(np.arange(100_000.0) / 500.0))
    assert len(line[0].get_xdata()) <= 2 * 4 * plots.DPI + 2
    fig.tight_layout()
    png = plots.save_figure(fig, tmp_path / "f.png")
    assert len(draws) == 1
    page = Page("t")
    page.image(png, "a cosine")
    html, _md = page.write(tmp_path)
    text = html.read_text()
    assert "data:image/png;base64," in text
    assert not re.search(r"src=['\"](?!data:)", text)  # nothing fetched from outside the file


@pytest.mark.parametrize("columns", [1, 3])
def test_envelope_tiny_widths(columns):
    y = np.array([0.0, 3.0, -1.0, 2.0, 7.0, -5.0, 1.0, 0.5])
    xd, yd = plots.envelope(np.arange(8.0), y, columns)
    assert 7.0 in yd and -5.0 in yd and len(yd) <= 2 * columns + 2

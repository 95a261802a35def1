"""Report figures: plain tick labels, the command envelope, SVG or PNG, what the plots draw;
min/max decimation keeps every peak; each figure is drawn once; the HTML embeds every image.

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


class _Run:
    """The part of a SimulationResult the plots read."""

    def __init__(self, time, columns):
        self.time = time
        self.columns = columns
        self.tracking_error = columns["position"] - columns["position_ref"]

    def __getitem__(self, name):
        return self.columns[name]


def _run(seconds=12.0, period=1e-3):
    time = np.arange(0.0, seconds, period)
    ref = 0.5 + 0.4 * np.sin(2 * time)
    command = np.where(np.arange(time.size) % 2 == 0, 1.0, -1.0)  # chatters at full scale
    return _Run(
        time,
        {
            "position_ref": ref,
            "position": ref + 1e-3 * np.cos(7 * time),
            "valve_command": command,
            "pressure_1": 3e5 + 1e5 * np.sin(time),
            "pressure_2": 3e5 - 1e5 * np.sin(time),
        },
    )


def test_no_offset_or_multiplier_on_any_axis():
    """Values 4500.40 .. 4500.60 get an offset "+4.5004e3" by default; the house style drops it."""
    plt = plots._pyplot()
    fig, ax = plt.subplots()
    ax.plot([0.0, 1.0], [4500.40, 4500.60])
    twin = ax.twinx()
    twin.plot([0.0, 1.0], [2e7, 3e7])
    fig.canvas.draw()
    assert ax.yaxis.get_major_formatter().get_offset() != ""  # what the issue saw
    plots.tidy_axes(fig)
    fig.canvas.draw()
    for axis in (ax.yaxis, ax.xaxis, twin.yaxis):
        assert axis.get_major_formatter().get_offset() == ""
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert any(label.startswith("4500.") for label in labels)
    plt.close(fig)


def test_binned_envelope_by_hand():
    """Ten samples 0..9 in 5 bins of 2: minima 0, 2, 4, 6, 8, maxima one more, means + 0.5."""
    time = np.arange(10) * 0.1
    centres, low, high, mean = plots.binned_envelope(time, np.arange(10.0), bins=5)
    np.testing.assert_array_equal(low, [0, 2, 4, 6, 8])
    np.testing.assert_array_equal(high, [1, 3, 5, 7, 9])
    np.testing.assert_array_equal(mean, [0.5, 2.5, 4.5, 6.5, 8.5])
    np.testing.assert_allclose(centres, [0.05, 0.25, 0.45, 0.65, 0.85])


def test_svg_when_small_png_otherwise(tmp_path):
    plt = plots._pyplot()
    fig, ax = plt.subplots()
    ax.plot(np.arange(100.0))
    small = plots.save_figure(fig, tmp_path / "small.png", vector=True)
    assert small.suffix == ".svg" and small.stat().st_size <= plots.SVG_BUDGET
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot(np.arange(plots.SVG_MAX_POINTS + 1.0))
    big = plots.save_figure(fig, tmp_path / "big.png", vector=True)
    assert big.suffix == ".png"
    # PNG at PNG_DPI: a 4 x 3 inch figure is about 600 x 450 pixels (tight bounding box)
    width = int.from_bytes(big.read_bytes()[16:20], "big")
    assert 0.8 * 4 * plots.PNG_DPI < width < 1.1 * 4 * plots.PNG_DPI
    fig, ax = plt.subplots()
    ax.plot(np.arange(10.0))
    assert plots.save_figure(fig, tmp_path / "default.png").suffix == ".png"  # vector is opt-in


def test_command_plot_is_an_envelope_with_a_readable_zoom(tmp_path):
    path = plots.command_and_pressures("run", _run(), tmp_path / "command.png")
    text = path.read_text()
    assert path.suffix == ".svg"
    assert "min/max per bin" in text and "mean per bin" in text and "last 250 ms" in text
    # the chattering +-1 command averages to 0 per bin of 25 samples (12 ones, 13 minus ones or
    # the other way round): the mean line sits at +-1/25, not in a solid band
    _, low, high, mean = plots.binned_envelope(np.arange(10_000) * 1e-3, _run()["valve_command"][-10_000:])
    assert np.all(low == -1.0) and np.all(high == 1.0) and np.all(np.abs(mean) <= 1 / 25 + 1e-12)


def test_last_cycle_plots_draw_the_tracking_error(tmp_path):
    path = plots.tracking_cycles([("gain set 1", _run(seconds=7.0, period=4e-3))], tmp_path / "tracking.png")
    assert path.suffix == ".svg"
    text = path.read_text()
    assert "error [mm]" in text and "tracking error" in text and "last cycle" in text


@pytest.mark.parametrize("vector", [True, False])
def test_pages_embed_either_format(tmp_path, vector):
    from lugretool.report.pages import Page

    plt = plots._pyplot()
    fig, ax = plt.subplots()
    ax.plot([0.0, 1.0])
    figure = plots.save_figure(fig, tmp_path / "f.png", vector=vector)
    page = Page("t")
    page.image(figure, "a figure")
    html = page.html()
    assert ("data:image/svg+xml;base64," in html) is vector and ("data:image/png;base64," in html) is not vector
    assert f"]({figure.name})" in page.markdown(tmp_path)

"""Files of a validation: validation.json, a report (HTML, Markdown, PNGs) and a predictions MCAP.

The MCAP holds the predictions on the log's own time stamps, one JSON message per sample on
the topic :data:`VALIDATION_TOPIC`, one field ``<level>.<channel>`` per predicted channel, so
that it can be opened beside the recording in Foxglove or PlotJuggler (which overlay the
recording's channels of the same name and unit).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from lugretool._io import write_json
from lugretool.report import plots
from lugretool.report.pages import Page

VALIDATION_TOPIC = "/lugretool/validation"
SCHEMA_NAME = "lugretool.Validation"
TITLES = {"inverse": "inverse model", "pressure": "pressure model", "closed_loop": "closed loop"}


def _number(value: float, digits: int = 4) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def table_rows(result) -> list[list[str]]:
    """Rows of the score table: level, channel, unit, RMSE, NRMSE, fit %, relative error %."""
    return [
        [
            r["level"],
            r["channel"],
            r["unit"],
            _number(r["rmse"]),
            _number(r["nrmse"]),
            _number(r["fit_percent"], 5),
            _number(r["relative_error"]),
        ]
        for r in result.rows()
    ]


HEADER = ["level", "channel", "unit", "RMSE", "NRMSE", "fit [%]", "rel. error [%]"]


def format_table(results: dict) -> str:
    """The terminal table of one or more logs' results."""
    rows = [["log", *HEADER]]
    for label, result in results.items():
        rows.extend([Path(label).name, *row] for row in table_rows(result))
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(widths[i]) for i, cell in enumerate(row)).rstrip() for row in rows]
    for label, result in results.items():
        for name, level in result.levels.items():
            if not level.ran:
                lines.append(f"{Path(label).name}: the {TITLES[name]} did not run: it {level.skipped}")
    return "\n".join(lines)


def _plot_level(result, level, path: Path) -> Path:
    plt = plots._pyplot()
    channels = list(level.predicted)
    fig, axes = plt.subplots(len(channels), 2, figsize=(12, 2.4 * len(channels) + 0.6), squeeze=False)
    t = result.time
    step = max(1, t.size // 4000)  # plotting more points than pixels only costs time
    for row, channel in enumerate(channels):
        measured, predicted = level.measured[channel], level.predicted[channel]
        unit = _unit(channel)
        ax = axes[row, 0]
        ax.plot(t[::step], measured[::step], color="0.55", lw=0.8, label="measured")
        ax.plot(t[::step], predicted[::step], lw=0.9, label="predicted")
        ax.axvspan(t[0], t[0] + result.init_window, color="0.9", lw=0)
        ax.set_ylabel(f"{channel} [{unit}]")
        ax.grid(alpha=0.3)
        ax = axes[row, 1]
        ax.plot(t[::step], (measured - predicted)[::step], lw=0.7, color="C3")
        ax.axvspan(t[0], t[0] + result.init_window, color="0.9", lw=0)
        ax.set_ylabel(f"residual [{unit}]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title("measured and predicted (grey band: initialization window)", fontsize=9)
    axes[0, 1].set_title("residual: measured - predicted", fontsize=9)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.tight_layout()
    return plots.save_figure(fig, path)


def _unit(channel: str) -> str:
    from lugretool.validate import UNITS

    return UNITS[channel]


def predictions_columns(result) -> dict[str, np.ndarray]:
    """``<level>.<channel>``: the predictions of every level that ran."""
    columns = {}
    for level in result.levels.values():
        for channel, predicted in level.predicted.items():
            columns[f"{level.name}.{channel}"] = np.asarray(predicted, dtype=float)
    return columns


def write_predictions_mcap(result, path: Path) -> Path:
    """The predictions on the log's own time stamps, on :data:`VALIDATION_TOPIC`."""
    from lugretool.logs.atomic import atomic_write_with
    from lugretool.logs.mcap_write import McapChannelSpec, json_payloads, write_mcap_messages

    columns = predictions_columns(result)
    units = {}
    for name in columns:
        channel = name.split(".")[1]
        units[name] = _unit(channel)
    schema = {
        "title": SCHEMA_NAME,
        "type": "object",
        "properties": {name: {"type": ["number", "null"], "unit": unit} for name, unit in units.items()},
    }
    spec = McapChannelSpec(
        topic=VALIDATION_TOPIC,
        message_encoding="json",
        schema_name=SCHEMA_NAME,
        schema_encoding="jsonschema",
        schema_data=json.dumps(schema, separators=(",", ":")).encode(),
        metadata={"lugretool.units": json.dumps(units), "lugretool.log": str(result.source)},
    )
    times = np.asarray(result.time_ns, dtype=np.int64)
    payloads = json_payloads(columns, path)
    atomic_write_with(
        path,
        lambda f: write_mcap_messages(
            f,
            [spec],
            channel_ids=np.zeros(times.size, np.int64),
            log_times=times.astype(np.uint64),
            payloads=payloads,
        ),
    )
    return Path(path)


def validation_files(out: Path) -> list[Path]:
    """Every file :func:`write_validation_outputs` may write under ``out``."""
    from lugretool.validate import LEVELS

    out = Path(out)
    figures = [f for name in LEVELS for f in plots.figure_files(out / "figures" / name)]
    return [out / "validation.json", out / "predictions.mcap", *Page.files(out, "report"), *figures]


def write_validation_outputs(result, out: Path, extra: dict | None = None) -> list[Path]:
    """validation.json, predictions.mcap and report.html / report.md with figures, under ``out``."""
    out = Path(out)
    figures = out / "figures"
    files = [write_json({**result.to_dict(), **(extra or {})}, out / "validation.json")]
    files.append(write_predictions_mcap(result, out / "predictions.mcap"))
    page = Page(f"lugretool validate: {Path(result.source).name}")
    text = f"Log {result.source}, {result.time.size} samples over {result.time[-1]:.4g} s. " + "; ".join(result.notes)
    if extra and extra.get("sources"):
        text += ". Parameters: " + "; ".join(extra["sources"])
    page.text(text + ".")
    page.heading("Scores")
    page.table(HEADER, table_rows(result))
    page.text(
        "fit = 100 (1 - ||y - y_hat|| / ||y - mean(y)||); NRMSE = RMSE / std(y); relative error = "
        "100 ||y - y_hat|| / ||y||. A fit of n/a belongs to a constant channel."
    )
    for name, level in result.levels.items():
        page.heading(TITLES[name])
        if not level.ran:
            page.text(f"Not run: it {level.skipped}.")
            continue
        page.text("; ".join(level.notes) + ".")
        page.image(_plot_level(result, level, figures / f"{name}.png"), f"{TITLES[name]}: measured and predicted")
    files.extend(page.write(out, stem="report"))
    return files

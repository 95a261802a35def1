"""The score table of a validation, as text: one row per scored channel of each log."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

TITLES = {"inverse": "inverse model", "pressure": "pressure model", "closed_loop": "closed loop"}


def _number(value: float, digits: int = 4) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def table_rows(result: Any) -> list[list[str]]:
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

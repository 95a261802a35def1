"""How much each metric and each finding moves with each swept parameter, and the question's answer.

Levels of a parameter are its grid values; a Monte Carlo parameter is cut into quantile bins
(:data:`BINS` at most). For a metric and a parameter, the *effect* is the spread of the
metric's per-level median (for a finding or another true/false column, the per-level share of
runs in which it holds) divided by the spread of the metric over all runs: 0 when moving the
parameter alone does not move the metric, 1 when it spans the metric's whole range. The rank
correlation (Spearman) between the parameter and the metric gives the direction. Diverged runs
are left out of both.

A target of the sweep file is reached in a run when its metric lies within its bounds. Per
parameter, the share of runs that reach it at each level tells which parameter carries it: a
spread of shares of at least :data:`DECIDES` "decides" the target, of at least
:data:`CONTRIBUTES` "contributes", below that it has "no clear effect".
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from lugretool.sweep.entries import controller_provenance
from lugretool.sweep.spec import SweepSpec

BINS = 5
DECIDES = 0.5
CONTRIBUTES = 0.2
#: columns of the table that are not metrics
SETTINGS = ("run", "gain_set", "seed", "status", "message")
#: columns that echo a run's inputs back (the gains a gain set stands for, the run's length):
#: they follow the parameters by construction, so they are no metrics either (matched on the
#: last part of a dotted name, e.g. ``stability.true_parameters.damping_gain``)
ECHOED = ("sliding_gain", "damping_gain", "observer_gain", "duration", "noise")
#: a difference between level medians below this share of the metric's size ranks low in the
#: report whatever its effect: 0.04 s on a 30 s time is no finding
RELEVANT = 0.05


def metric_columns(table: Any, parameters: list[str]) -> list[str]:
    """Numeric and true/false columns of the table that are neither settings nor parameters."""
    out = []
    for column in table.columns:
        if column in SETTINGS or column in parameters or column.split(".")[-1] in ECHOED:
            continue
        if is_judgeable(table[column]):
            out.append(column)
    return out


def is_judgeable(series: Any) -> bool:
    """Whether a column holds numbers or true/false values (not text, lists or mixed values)."""
    import pandas as pd

    return is_boolean(series) or pd.api.types.is_numeric_dtype(series.dtype)


def is_boolean(series: Any) -> bool:
    """Whether a column holds true/false values (numpy bool or pandas' nullable boolean)."""
    return str(series.dtype) in ("boolean", "bool")


def numeric(series: Any) -> np.ndarray:
    """Float values of a column (true/false as 1/0, empty as NaN)."""
    if is_boolean(series):
        return series.astype("Float64").to_numpy(dtype=float, na_value=np.nan)
    return series.to_numpy(dtype=float, na_value=np.nan)


def levels(table: Any, name: str, spec: SweepSpec) -> Any:
    """(label per run, ordered list of (label, representative value)) of parameter ``name``."""
    import pandas as pd

    column = table[name]
    continuous = any(d.name == name for d in spec.distributions)
    if continuous:
        count = min(BINS, max(1, len(column) // 2))
        codes = pd.qcut(column.astype(float), count, labels=False, duplicates="drop")
        names = {}
        order = []
        for code in sorted(set(codes.dropna().astype(int))):
            members = column[codes == code].astype(float)
            names[code] = bin_label(float(members.min()), float(members.max()))
            order.append((names[code], float(members.median())))
        return codes.map(names).astype(str), order
    values = list(dict.fromkeys(column.tolist()))
    try:
        values.sort()
    except TypeError:
        pass
    return column.astype(str), [(str(v), v) for v in values]


def bin_label(low: float, high: float) -> str:
    """``low..high`` with the fewest significant digits (3 at least) that tell the two apart:
    ``0.000113..0.000113`` becomes ``0.0001126..0.0001134``."""
    for digits in range(3, 17):
        a, b = f"{low:.{digits}g}", f"{high:.{digits}g}"
        if a != b or low == high:
            return f"{a}..{b}"
    return f"{low!r}..{high!r}"


def relevance(effect: float, low: float, high: float, boolean: bool) -> float:
    """The effect, scaled down where the level medians differ by less than :data:`RELEVANT` of
    their size (for shares holding, the effect itself): what the report ranks by."""
    if boolean:
        return effect
    size = max(abs(low), abs(high))
    relative = abs(high - low) / size if size > 0 else 0.0
    return effect * min(1.0, relative / RELEVANT)


def _rank_correlation(x: np.ndarray, y: np.ndarray) -> float:
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return math.nan
    rx = _ranks(x[ok])
    ry = _ranks(y[ok])
    if rx.std() == 0 or ry.std() == 0:
        return math.nan
    return float(np.corrcoef(rx, ry)[0, 1])


def _ranks(values: np.ndarray) -> np.ndarray:
    import pandas as pd

    return pd.Series(values).rank(method="average").to_numpy()


def _level_statistic(values: np.ndarray, boolean: bool) -> float:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return math.nan
    return float(values.mean() if boolean else np.median(values))


def sensitivity_table(table: Any, parameters: list[str], spec: SweepSpec) -> Any:
    """One row per (metric, parameter): effect, rank correlation, lowest and highest level.

    Metrics that do not vary over the sweep (or are empty) are left out.
    """
    import pandas as pd

    ok = table[table["status"] == "ok"] if "status" in table else table
    rows = []
    for metric in metric_columns(ok, parameters):
        values = numeric(ok[metric])
        finite = values[np.isfinite(values)]
        if finite.size == 0 or finite.max() == finite.min():
            continue
        spread = float(finite.max() - finite.min())
        boolean = is_boolean(ok[metric])
        for name in parameters:
            labels, order = levels(ok, name, spec)
            stats = [(label, _level_statistic(values[(labels == label).to_numpy()], boolean)) for label, _ in order]
            stats = [(label, s) for label, s in stats if math.isfinite(s)]
            if not stats:
                continue
            low = min(stats, key=lambda item: item[1])
            high = max(stats, key=lambda item: item[1])
            x = _parameter_numbers(ok[name])
            rows.append(
                {
                    "metric": metric,
                    "parameter": name,
                    "effect": (high[1] - low[1]) / spread,
                    "relevance": relevance((high[1] - low[1]) / spread, low[1], high[1], boolean),
                    "rank_correlation": _rank_correlation(x, values),
                    "level_of_lowest": low[0],
                    "lowest": low[1],
                    "level_of_highest": high[0],
                    "highest": high[1],
                    "kind": "share holding" if boolean else "median",
                }
            )
    columns = [
        "metric",
        "parameter",
        "effect",
        "relevance",
        "rank_correlation",
        "level_of_lowest",
        "lowest",
        "level_of_highest",
        "highest",
        "kind",
    ]
    return pd.DataFrame(rows, columns=columns)


def _parameter_numbers(series: Any) -> np.ndarray:
    try:
        return series.to_numpy(dtype=float)
    except (TypeError, ValueError):
        return np.full(len(series), np.nan)


def reached(table: Any, metric: str, low: float | None, high: float | None) -> np.ndarray:
    """Whether each run's ``metric`` lies within [low, high] (False where it is empty)."""
    values = numeric(table[metric])
    hit = np.isfinite(values)
    if low is not None:
        hit &= values >= low
    if high is not None:
        hit &= values <= high
    return hit


def verdict(effect: float) -> str:
    if effect >= DECIDES:
        return "decides"
    if effect >= CONTRIBUTES:
        return "contributes"
    return "no clear effect"


def answer(table: Any, parameters: list[str], spec: SweepSpec) -> list[dict[str, Any]]:
    """Per target of the sweep file: the share of runs that reach it, and per parameter the
    share at each level, its spread and the verdict (decides / contributes / no clear effect)."""
    ok = table[table["status"] == "ok"] if "status" in table else table
    diverged = int(len(table) - len(ok))
    out = []
    for target in spec.targets:
        entry: dict[str, Any] = {
            "target": target.name,
            "criterion": target.describe(),
            "runs": int(len(ok)),
            "diverged": diverged,
        }
        if target.metric not in ok.columns:
            close = [c for c in ok.columns if target.metric.split(".")[-1] in c][:8]
            entry["error"] = f"{target.metric} is not a column of the table" + (
                f"; similar: {', '.join(close)}" if close else ""
            )
            out.append(entry)
            continue
        if not is_judgeable(ok[target.metric]):
            entry["error"] = f"{target.metric} holds text, not numbers or true/false"
            out.append(entry)
            continue
        hit = reached(ok, target.metric, target.min, target.max)
        entry["share"] = float(hit.mean()) if hit.size else math.nan
        entry["parameters"] = []
        for name in parameters:
            labels, order = levels(ok, name, spec)
            shares = []
            for label, value in order:
                members = (labels == label).to_numpy()
                if members.any():
                    shares.append({"level": label, "value": _plain(value), "share": float(hit[members].mean())})
            values = [s["share"] for s in shares]
            spread = (max(values) - min(values)) if values else 0.0
            entry["parameters"].append(
                {
                    "parameter": name,
                    "levels": shares,
                    "spread": spread,
                    "verdict": verdict(spread),
                    "reached_at": [s["level"] for s in shares if s["share"] >= 0.5],
                }
            )
        out.append(entry)
    return out


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    return value


def summary_lines(verdicts: list[dict[str, Any]]) -> list[str]:
    """One sentence per target: the share of runs that reach it and what carries it."""
    lines = []
    for entry in verdicts:
        if "error" in entry:
            lines.append(f"{entry['target']}: cannot be judged: {entry['error']}")
            continue
        parts = []
        for p in sorted(entry["parameters"], key=lambda p: -p["spread"]):
            shares = p["levels"]
            where = ""
            if shares and p["verdict"] != "no clear effect":
                low = min(shares, key=lambda s: s["share"])
                high = max(shares, key=lambda s: s["share"])
                where = (
                    f" ({100 * low['share']:.0f} % at {low['level']}, {100 * high['share']:.0f} % at {high['level']})"
                )
            parts.append(f"{p['parameter']} {p['verdict']}{where}")
        share = entry["share"]
        lines.append(
            f"{entry['target']} ({entry['criterion']}): reached in {100 * share:.0f} % of {entry['runs']} runs; "
            + "; ".join(parts)
        )
    return lines


def answer_json(spec: SweepSpec, verdicts: list[dict[str, Any]]) -> str:
    """``answer.json``: the question, which controller and schedule the runs start from and what
    the sweep varies of it (:func:`lugretool.sweep.entries.controller_provenance`), each
    target's verdicts and the one-line summaries."""

    def safe(value: Any) -> Any:
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: safe(v) for k, v in value.items()}
        if isinstance(value, list):
            return [safe(v) for v in value]
        return value

    data = {
        "question": spec.question,
        "controller": controller_provenance(spec),
        "targets": verdicts,
        "summary": summary_lines(verdicts),
    }
    return json.dumps(safe(data), indent=2, allow_nan=False) + "\n"

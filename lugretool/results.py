"""What every result type of the library has: ``summary()``, ``to_dict()`` and ``to_pandas()``.

The result of each entry point (an identification, a simulation, a replay, a validation, a
sweep, a check) derives from :class:`ResultMethods`: ``summary()`` is the text a terminal
shows, ``to_dict()`` a JSON-able dict of every field (arrays as lists, paths as text, NaN and
infinities as ``json.dumps`` writes them, through :func:`lugretool._io.json_safe`) and
``to_pandas()`` the result's table (estimates, runs, scores, ...) as a ``pandas.DataFrame``.
A type overrides what its own data call for.
"""

from __future__ import annotations

import dataclasses
import enum
from pathlib import Path
from typing import Any

import numpy as np


def plain(value: Any) -> Any:
    """``value`` as plain Python data: dicts, lists, numbers, strings, booleans and None."""
    if isinstance(value, ResultMethods):
        return value.to_dict()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple) and hasattr(value, "_asdict"):  # a NamedTuple
        return {k: plain(v) for k, v in value._asdict().items()}
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if hasattr(value, "to_dict") and callable(value.to_dict):  # a DataFrame, a BenchLog's parts
        try:
            return plain(value.to_dict(orient="list"))
        except TypeError:
            return plain(value.to_dict())
    return str(value)


class ResultMethods:
    """``summary()``, ``to_dict()`` and ``to_pandas()`` for a result dataclass (see the module
    docstring); a result type overrides them where its data call for it."""

    def summary(self) -> str:
        """The result in a few lines of text."""
        scalars = {k: v for k, v in self.to_dict().items() if isinstance(v, bool | int | float | str)}
        return f"{type(self).__name__}: " + ", ".join(f"{k} {v}" for k, v in scalars.items())

    def to_dict(self) -> dict[str, Any]:
        """Every field as JSON-able data (``json.dumps`` takes it)."""
        from lugretool._io import json_safe

        names = [f.name for f in dataclasses.fields(self)] if dataclasses.is_dataclass(self) else list(vars(self))
        return dict(json_safe({name: plain(getattr(self, name)) for name in names}))

    def to_pandas(self) -> Any:
        """The result's table as a ``pandas.DataFrame`` (by default one row of its scalars)."""
        import pandas as pd

        scalars = {k: v for k, v in self.to_dict().items() if isinstance(v, bool | int | float | str) or v is None}
        return pd.DataFrame([scalars])


def estimates_frame(estimates: Any) -> Any:
    """One row per :class:`~lugretool.identify.results.Estimate`: name, value, its 95 %
    interval, unit, whether it is identified and why not."""
    import pandas as pd

    rows = []
    for e in estimates:
        low, high = getattr(e, "ci95", (np.nan, np.nan))
        rows.append(
            {
                "name": e.name,
                "branch": getattr(e, "branch", ""),
                "value": float(e.value),
                "ci95_low": float(low),
                "ci95_high": float(high),
                "unit": e.unit,
                "identified": bool(e.identified),
                "reason": getattr(e, "reason", ""),
            }
        )
    return pd.DataFrame(
        rows, columns=["name", "branch", "value", "ci95_low", "ci95_high", "unit", "identified", "reason"]
    )

"""The in-memory bench log every reader produces."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lugretool.errors import LogError
from lugretool.signals import UNITS

#: :attr:`LogNotice.kind` of a channel that looks like another unit than the one assumed
UNIT = "unit"
#: :attr:`LogNotice.kind` of what happened to the recording (cut off, a CRC mismatch ignored, messages lost)
RECORDING = "recording"


@dataclass(frozen=True)
class LogNotice:
    """Something in a log that looks wrong but does not stop it being read.

    A reader returns these with the log (:attr:`BenchLog.notices`) instead of warning through
    Python's :mod:`warnings`, whose filters are one setting of the whole process: logs read on
    several threads at once would each see the others' filters. Whoever reads the log decides
    what to do with them (the command line prints each as ``warning: ...``, an identification
    refuses a ``unit`` notice whose unit the mapping does not state).

    Attributes
    ----------
    kind : str
        :data:`UNIT` (``channel`` looks like ``unit``, not the SI unit it was read as) or
        :data:`RECORDING` (the file: cut off, a CRC mismatch ignored, messages lost).
    message : str
        The whole notice, naming the file.
    source : str
        The log file.
    channel : str
        The canonical channel of a ``unit`` notice (``""`` otherwise).
    unit : str
        The unit the channel looks like (``"mm"``, ``"bar"``; ``""`` otherwise).
    """

    kind: str
    message: str
    source: str = ""
    channel: str = ""
    unit: str = ""

    def __str__(self) -> str:
        return self.message


@dataclass(frozen=True, eq=False)
class BenchLog:
    """One bench recording on one time base, under canonical names in SI units.

    ``time_ns`` is int64 nanoseconds as the source had them (MCAP: log time since the epoch;
    tables: whatever the time column held, converted to ns). ``columns`` holds float64 arrays
    of the same length. The dataclass is frozen; the arrays are made read-only. ``notices``
    are what the reader found suspicious (:class:`LogNotice`), ``warnings`` their messages.
    """

    time_ns: np.ndarray
    columns: dict[str, np.ndarray]
    source: str = ""
    #: canonical name -> source channel (CSV column, or ``topic.field`` for MCAP)
    channel_map: dict[str, str] = field(default_factory=dict)
    #: canonical name -> unit the source was in (``"bar_gauge"``, ``"mm"``, ``"m"``...)
    units: dict[str, str] = field(default_factory=dict)
    #: (start_ns, end_ns) of every interval longer than the gap threshold
    gaps: list[tuple[int, int]] = field(default_factory=list)
    #: parameter records stored with the log (e.g. ``{"plant": {...}}``); TOML-able
    parameters: dict = field(default_factory=dict)
    #: what looks wrong in the log but did not stop it being read, in the order found
    notices: tuple[LogNotice, ...] = ()
    #: None for an intact file; for a cut recording: messages, end_offset, file_size...
    recovered: dict | None = None

    def __post_init__(self) -> Any:
        t = np.ascontiguousarray(self.time_ns, dtype=np.int64)
        cols = {}
        for k, v in self.columns.items():
            a = np.ascontiguousarray(v, dtype=np.float64)
            if a.shape != t.shape:
                raise LogError(f"{self.source}: column {k!r} has {a.size} samples, time has {t.size}")
            a.flags.writeable = False
            cols[k] = a
        t.flags.writeable = False
        object.__setattr__(self, "time_ns", t)
        object.__setattr__(self, "columns", cols)
        object.__setattr__(self, "notices", tuple(self.notices))

    @property
    def warnings(self) -> list[str]:
        """The messages of :attr:`notices`."""
        return [notice.message for notice in self.notices]

    def __len__(self) -> int:
        return int(self.time_ns.size)

    def __contains__(self, name: str) -> bool:
        return name in self.columns or name == "time"

    def __getitem__(self, name: str) -> np.ndarray:
        """A column by canonical name; ``"time"`` gives :attr:`time_s`."""
        if name == "time":
            return self.time_s
        try:
            return self.columns[name]
        except KeyError:
            raise LogError(
                f"{self.source}: no channel {name!r} in the log (it has {', '.join(self.columns) or 'none'})"
            ) from None

    @property
    def time_s(self) -> np.ndarray:
        """Float seconds since the first sample."""
        if self.time_ns.size == 0:
            return np.zeros(0)
        return (self.time_ns - self.time_ns[0]).astype(np.float64) / 1e9

    @property
    def duration_s(self) -> float:
        return float((self.time_ns[-1] - self.time_ns[0]) / 1e9) if len(self) else 0.0

    @property
    def signal_units(self) -> dict[str, str]:
        """SI unit of every column (what the arrays are in)."""
        return {k: UNITS[k] for k in self.columns if k in UNITS}

    def require(self, *names: str, command: str = "") -> BenchLog:
        """Raise LogError naming the first missing channel and the file; return self."""
        missing = [n for n in names if n not in self.columns and n != "time"]
        if missing:
            what = f" {command}" if command else ""
            raise LogError(
                f"{self.source}: channel {missing[0]!r} is required{what} but the "
                f"log has no such channel (it has "
                f"{', '.join(self.columns) or 'none'}); map it, e.g. "
                f"{missing[0]}=<source channel>"
            )
        return self

    def to_pandas(self) -> Any:
        """DataFrame with a ``time`` column in float seconds since the first sample, then one
        column per canonical signal (SI). The absolute start is in ``df.attrs["t0_ns"]``."""
        import pandas as pd

        data = {"time": self.time_s}
        data.update({k: np.array(v) for k, v in self.columns.items()})
        df = pd.DataFrame(data)
        df.attrs["t0_ns"] = int(self.time_ns[0]) if len(self) else 0
        df.attrs["source"] = self.source
        return df

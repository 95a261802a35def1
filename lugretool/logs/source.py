"""What every reader hands to :func:`~lugretool.logs.read_log`: streams of raw columns."""

from __future__ import annotations

import functools
import gc
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from lugretool.logs.mapping import Mapping


@dataclass
class Stream:
    """Samples that share one time axis (a table, or one MCAP channel)."""

    name: str  # "" for a table, the topic for MCAP
    #: int64 ns, or None when a time column must be mapped (tables)
    time_ns: np.ndarray | None
    #: path -> float64 array (loaded lazily)
    column: Callable[[str], np.ndarray]
    paths: Callable[[], list[str]]
    #: column header -> unit written in the header or the file's metadata
    header_units: dict[str, str] = field(default_factory=dict)
    #: position i -> "line 12" / "message 3 (log time ... ns)"
    locate: Callable[[int], str] = lambda i: f"row {i}"
    length: int = 0
    info: dict = field(default_factory=dict)


@dataclass
class Source:
    path: str
    kind: str  # "csv", "parquet", "mcap"
    streams: dict[str, Stream]
    parameters: dict = field(default_factory=dict)
    #: the mapping a file lugretool wrote carries (or that canonical headers imply)
    self_mapping: Mapping | None = None
    recovered: dict | None = None
    warnings: list[str] = field(default_factory=list)
    info: dict = field(default_factory=dict)


def without_gc(fn):
    """Run ``fn`` with the cyclic garbage collector paused (and restored after). Reading a
    file with tens of thousands of channels creates objects per channel and per message; the
    collector's repeated passes over all of them would make the cost grow faster than the
    file. Nothing created here forms reference cycles that must be freed early."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        enabled = gc.isenabled()
        gc.disable()
        try:
            return fn(*args, **kwargs)
        finally:
            if enabled:
                gc.enable()

    return wrapper

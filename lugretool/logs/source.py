"""What every reader hands to :func:`~lugretool.logs.read_log`: streams of raw columns."""

from __future__ import annotations

import functools
import gc
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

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


def without_gc(fn: Any) -> Any:
    """Run ``fn`` with the cyclic garbage collector paused (and restored after), on the main
    thread. Reading a file with tens of thousands of channels creates objects per channel and
    per message; the collector's repeated passes over all of them would make the cost grow
    faster than the file. Nothing created here forms reference cycles that must be freed early.

    On any other thread (a worker of a local cluster of threads) ``fn`` runs as it is: the
    collector is one setting of the whole process, and readers on several threads that each
    paused and restored it would restore it under each other's feet, or leave it paused."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        if threading.current_thread() is not threading.main_thread():
            return fn(*args, **kwargs)
        enabled = gc.isenabled()
        gc.disable()
        try:
            return fn(*args, **kwargs)
        finally:
            if enabled:
                gc.enable()

    return wrapper

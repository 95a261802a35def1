"""``write_log`` and ``convert_log``: CSV, Parquet and MCAP by suffix, always atomic."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from lugretool.errors import LogError, UsageError
from lugretool.logs.benchlog import BenchLog
from lugretool.signals import SIGNALS

WRITERS = (".csv", ".tsv", ".txt", ".parquet", ".mcap")


def _is_dataframe(obj: Any) -> bool:
    """Whether ``obj`` is a pandas DataFrame, judged by its class: pandas is not imported here,
    and ``sys.modules`` may hold a pandas that another thread is still importing (a log written
    on a worker thread while the caller imports pandas saw a module without ``DataFrame``)."""
    return any(c.__name__ == "DataFrame" and c.__module__.split(".")[0] == "pandas" for c in type(obj).__mro__)


def _columns_of(obj: Any) -> tuple[np.ndarray, dict[str, np.ndarray], dict]:
    if isinstance(obj, BenchLog):
        return obj.time_ns, dict(obj.columns), dict(obj.parameters)
    if _is_dataframe(obj):
        obj = {str(c): obj[c].to_numpy() for c in obj.columns}
    if not isinstance(obj, dict):
        raise LogError(f"write_log: expected a BenchLog, a dict of columns or a DataFrame, got {type(obj).__name__}")
    cols = dict(obj)
    if "time_ns" in cols:
        t = np.asarray(cols.pop("time_ns"))
        if t.dtype.kind not in "iu":
            raise LogError("write_log: time_ns must be integer nanoseconds")
        t = t.astype(np.int64)
    elif "time" in cols:
        t = np.rint(np.asarray(cols.pop("time"), np.float64) * 1e9).astype(np.int64)
    else:
        raise LogError("write_log: the columns need 'time' [s] or 'time_ns' [ns]")
    out = {}
    for k, v in cols.items():
        if k not in SIGNALS:
            raise LogError(f"write_log: {k!r} is not a canonical signal (known: {', '.join(SIGNALS)})")
        a = np.asarray(v, np.float64)
        if a.shape != t.shape:
            raise LogError(f"write_log: column {k!r} has {a.size} samples, time has {t.size}")
        out[k] = a
    return t, out, {}


def write_log(
    log: Any,
    path: str | Path,
    parameters: dict | None = None,
    *,
    compression: str = "zstd",
    chunk_size: int | None = None,
    message_encoding: str = "cdr",
    float_type: str = "float64",
    topic: str | None = None,
    stem: str = "Sample",
) -> Path:
    """Write ``log``, a BenchLog (or ``{"time": s | "time_ns": ns, <canonical>: values}``), to ``path``;
    the format follows the suffix. ``parameters`` (default: the log's own) travel with the
    file: MCAP metadata record, Parquet key-value metadata, or ``<name>.params.toml`` beside
    a CSV. The file appears under its name only once it is complete. MCAP messages are ROS 2
    CDR (``message_encoding`` ``"cdr"``, the default) or JSON (``"json"``); CDR fields are
    ``float_type`` float64 (the default, every bit) or float32 (half the bytes, values rounded
    to 7 significant digits). Only MCAP with CDR messages takes float32. ``compression``
    (``zstd``, ``lz4`` or ``none``) and ``chunk_size`` [B] are those of the MCAP chunks; ``topic``
    (default ``/lugretool/samples``) and ``stem`` (the schema name's start, see
    :func:`lugretool.logs.cdr.schema_name`) are the MCAP channel's."""
    path = Path(path)
    t, cols, own = _columns_of(log)
    params = own if parameters is None else parameters
    if t.size > 1 and np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise LogError(f"{path}: time at sample {i} is not after the one before (expected strictly increasing time)")
    suffix = path.suffix.lower()
    if float_type != "float64" and (suffix != ".mcap" or message_encoding != "cdr"):
        raise LogError(f"{path}: only MCAP logs with cdr messages can store {float_type} values")
    if suffix in (".csv", ".tsv", ".txt"):
        from lugretool.logs.csv import write_csv

        write_csv(t, cols, path, params)
    elif suffix == ".parquet":
        from lugretool.logs.parquet import write_parquet

        write_parquet(t, cols, path, params)
    elif suffix == ".mcap":
        from lugretool.logs.mcap.samples import DEFAULT_CHUNK_SIZE, SAMPLES_TOPIC, write_mcap

        write_mcap(
            t,
            cols,
            path,
            params,
            compression=compression,
            chunk_size=chunk_size or DEFAULT_CHUNK_SIZE,
            message_encoding=message_encoding,
            float_type=float_type,
            stem=stem,
            topic=topic or SAMPLES_TOPIC,
        )
    else:
        raise LogError(f"{path}: cannot write {suffix or '(no suffix)'!r} (supported: {', '.join(WRITERS)})")
    return path


def convert_log(
    src: str | Path, dst: str | Path, mapping: Any = None, *, notices: list | None = None, **read_options: Any
) -> Path:
    """Read ``src`` (mapped, validated) and write it to ``dst``; formats by suffix. ``notices``,
    when given, receives the notices of the log read (:attr:`BenchLog.notices`)."""
    from lugretool.logs.read import read_log

    if Path(dst).exists() and os.path.samefile(src, dst):
        raise UsageError(f"{dst}: output is the input file; inputs are never overwritten")
    log = read_log(src, mapping, **read_options)
    if notices is not None:
        notices.extend(log.notices)
    return write_log(log, dst)

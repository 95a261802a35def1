"""Delimited text logs: sniffing, reading into a :class:`Source`, writing."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from lugretool._io import read_toml
from lugretool.errors import LogError
from lugretool.logs.atomic import atomic_write
from lugretool.logs.mapping import Mapping, canonical_of, split_header
from lugretool.logs.source import Source, Stream
from lugretool.signals import UNITS

_NUMBER = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf)$", re.I)


def params_path(path: str | Path) -> Path:
    """``run.csv`` -> ``run.params.toml`` (the sibling that carries a CSV log's parameters)."""
    p = Path(path)
    return p.with_name(p.stem + ".params.toml")


def sniff(lines: list[str]) -> tuple[str, str]:
    """Return (delimiter, decimal) for the first lines of a file. Delimiter is ``","``,
    ``";"``, ``"\\t"`` or ``"ws"`` (runs of whitespace)."""
    for cand in ("\t", ";", ","):
        counts = [ln.count(cand) for ln in lines]
        if counts and counts[0] > 0 and len(set(counts)) == 1:
            decimal = "."
            if cand == ";" and any(_NUMBER.match(f.strip()) and "," in f for f in lines[-1].split(";")):
                decimal = ","
            if cand == "\t" and all(ln.strip(" \t") for ln in lines):
                return "\t", decimal
            if cand != "\t":
                return cand, decimal
    return "ws", "."


def _fields(line: str, delim: str) -> list[str]:
    return line.split() if delim == "ws" else line.split(delim)


def read_csv_source(path: str | Path) -> Source:
    import pandas as pd

    path = str(path)
    try:
        with open(path, "rb") as f:
            head = f.read(65536)
    except OSError as err:
        raise LogError(f"{path}: cannot read: {err}") from None
    try:
        text = head.decode("utf-8-sig")
    except UnicodeDecodeError:
        try:  # a multibyte character cut by the 64 KiB read
            text = head[:-4].decode("utf-8-sig")
        except UnicodeDecodeError as err:
            raise LogError(f"{path}: not UTF-8 text: {err}") from None
    all_lines = text.splitlines()
    if len(head) == 65536 and all_lines:
        all_lines = all_lines[:-1]
    skip = 0
    while skip < len(all_lines) and (not all_lines[skip].strip() or all_lines[skip].lstrip().startswith("#")):
        skip += 1
    lines = [ln for ln in all_lines[skip : skip + 50] if ln.strip()]
    if not lines:
        raise LogError(f"{path}: empty file, no messages (no data rows)")
    delim, decimal = sniff(lines[:20])
    first = [f.strip().strip('"') for f in _fields(lines[0], delim)]
    headerless = all(_NUMBER.match(f) for f in first if f) and any(first)
    sep = r"\s+" if delim == "ws" else delim
    # pandas' default float parser round-trips repr-formatted float64 exactly
    kwargs = dict(sep=sep, decimal=decimal, skiprows=skip, skip_blank_lines=True)
    if headerless:
        kwargs["header"] = None
    else:
        kwargs["header"] = 0
        if delim == "ws" and len(lines) > 1:
            n_data = len(lines[1].split())
            if len(first) != n_data:  # "time [s]  position [mm]": names with single spaces
                names = [h.strip() for h in re.split(r"\s{2,}|\t", lines[0].strip())]
                if len(names) == n_data:
                    kwargs.update(header=None, names=names, skiprows=skip + 1)
    try:
        df = pd.read_csv(path, **kwargs)
    except (
        ValueError,
        pd.errors.ParserError,
        pd.errors.EmptyDataError,
        UnicodeError,
        OverflowError,
        IndexError,
        MemoryError,
    ) as err:
        msg = str(err).replace("\n", " ")
        raise LogError(f"{path}: cannot parse as delimited text ({delim!r}): {msg}") from None
    if headerless:
        df.columns = [f"col{i}" for i in range(df.shape[1])]
    if len(df) == 0:
        raise LogError(f"{path}: no messages (the file has a header but no data rows)")
    names = [str(c).strip() for c in df.columns]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise LogError(f"{path}: column {dup!r} appears twice in the header")
    arrays = {n: df.iloc[:, i].to_numpy() for i, n in enumerate(names)}
    first_line = skip + (1 if headerless else 2)
    return table_source(
        path,
        "csv",
        arrays,
        header_units={},
        parameters=_read_params(path),
        locate=lambda i: f"line {first_line + i}",
        info={
            "delimiter": {"ws": "whitespace", "\t": "tab"}.get(delim, delim),
            "header": not headerless,
            "rows": len(df),
        },
    )


def _read_params(path: str) -> dict:
    p = params_path(path)
    if not p.exists():
        return {}
    return read_toml(p, error=LogError, what="parameter file")


def table_source(
    path: str,
    kind: str,
    arrays: dict[str, np.ndarray],
    *,
    header_units: dict[str, str],
    parameters: dict,
    locate,
    info: dict,
) -> Source:
    """A one-stream Source over named columns; canonical headers map themselves."""
    units = dict(header_units)
    bare: dict[str, str] = {}  # bare name (header without unit) -> header
    for h in arrays:
        name, unit = split_header(h)
        if unit is not None and h not in units:
            units[h] = unit
        bare.setdefault(name, h)
        bare.setdefault(name.lower(), h)

    def resolve(spec: str) -> str | None:
        if spec in arrays:
            return spec
        return bare.get(spec) or bare.get(spec.lower())

    def column(spec: str) -> np.ndarray:
        h = resolve(spec)
        if h is None:
            raise KeyError(spec)
        a = arrays[h]
        if a.dtype.kind in "iub":
            return a
        if a.dtype.kind != "f":
            try:
                return a.astype(np.float64)
            except (TypeError, ValueError):
                bad = next(i for i, v in enumerate(a) if not _is_float(v))
                raise LogError(f"{path}: column {h!r}, {locate(bad)}: expected a number, got {a[bad]!r}") from None
        return a

    sm = Mapping(where=path)
    for h in arrays:
        name, unit = split_header(h)
        canon = canonical_of(name)
        if canon is not None and canon not in sm.sources:
            sm.sources[canon] = h
            if unit is not None:
                sm.units[canon] = unit
            elif h in units:
                sm.units[canon] = units[h]
    n = len(next(iter(arrays.values()))) if arrays else 0
    stream = Stream(
        name="",
        time_ns=None,
        column=column,
        paths=lambda: list(arrays),
        header_units={**units, **{k: units[v] for k, v in bare.items() if v in units}},
        locate=locate,
        length=n,
    )
    stream.resolve = resolve  # type: ignore[attr-defined]
    return Source(
        path=path,
        kind=kind,
        streams={"": stream},
        parameters=parameters,
        self_mapping=sm if sm.sources else None,
        info=info,
    )


def _is_float(v) -> bool:
    try:
        float(v)
        return True
    except (TypeError, ValueError):
        return False


def _fmt(col: np.ndarray) -> list[str]:
    return list(map(repr, col.tolist()))


def write_csv(
    time_ns: np.ndarray, columns: dict[str, np.ndarray], path: str | Path, parameters: dict | None = None
) -> None:
    """Canonical names with SI units in the header (``position [m]``), comma-separated (tab
    for ``.tsv``); time in seconds when
    that round-trips to the nanosecond, else ``time [ns]``; parameters in the sibling
    ``<name>.params.toml``."""
    path = Path(path)
    t = np.asarray(time_ns, np.int64)
    ts = t / 1e9
    if _exact_seconds(t):
        header = ["time [s]"]
        cols = [_fmt(ts)]
    else:
        header = ["time [ns]"]
        cols = [list(map(str, t.tolist()))]
    for name, col in columns.items():
        header.append(f"{name} [{UNITS.get(name, '1')}]")
        cols.append(_fmt(np.asarray(col, np.float64)))
    sep = "\t" if path.suffix.lower() == ".tsv" else ","
    lines = [sep.join(header)]
    lines.extend(sep.join(row) for row in zip(*cols, strict=True))
    data = ("\n".join(lines) + "\n").encode()
    atomic_write(path, data)
    if parameters:
        import tomli_w

        try:
            text = tomli_w.dumps(parameters)
        except (TypeError, ValueError) as err:
            raise LogError(f"{params_path(path)}: parameters are not TOML-able: {err}") from None
        atomic_write(params_path(path), text.encode())


def _exact_seconds(t: np.ndarray) -> bool:
    """Does ``t / 1e9`` written with repr and read back times 1e9 give ``t`` again?"""
    if t.size and np.abs(t).max() >= 2**53:
        return False
    return bool(np.array_equal(np.rint((t / 1e9) * 1e9).astype(np.int64), t))


def remove_quietly(path: str | Path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass

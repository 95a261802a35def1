"""Delimited text logs: sniffing, reading into a :class:`Source`, writing."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from lugretool._io import open_regular, read_toml
from lugretool._jit import jit
from lugretool.errors import LogError
from lugretool.logs.atomic import atomic_write
from lugretool.logs.mapping import Mapping, bracket_unit, canonical_of, split_header, supported_units
from lugretool.logs.source import Source, Stream
from lugretool.signals import UNITS

_NUMBER = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf)$", re.I | re.ASCII)
#: what a cell must look like to be read as a number: ASCII digits, no ``_`` separators
_STRICT_NUMBER = re.compile(
    r"^\s*[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?\s*$|^\s*[+-]?(nan|inf|infinity)\s*$|^\s*$", re.I | re.ASCII
)
#: the header line and the lines sniffed are read from the first this many bytes
HEAD_BYTES = 1 << 20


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
    # ragged rows: the delimiter of the header that most lines share (the rows that differ are
    # then reported by line)
    for cand in ("\t", ";", ","):
        counts = [ln.count(cand) for ln in lines]
        if counts and counts[0] > 0 and 2 * counts.count(counts[0]) > len(counts):
            return cand, "."
    return "ws", "."


def _fields(line: str, delim: str) -> list[str]:
    return line.split() if delim == "ws" else line.split(delim)


def read_csv_source(path: str | Path) -> Source:
    import pandas as pd

    path = str(path)
    fd = open_regular(path, LogError, "log")
    try:
        with os.fdopen(fd, "rb") as f:
            data = f.read()
    except OSError as err:
        raise LogError(f"{path}: cannot read: {err}") from None
    head = data[:HEAD_BYTES]
    try:
        text = head.decode("utf-8-sig")
    except UnicodeDecodeError:
        try:  # a multibyte character cut by the 64 KiB read
            text = head[:-4].decode("utf-8-sig")
        except UnicodeDecodeError as err:
            raise LogError(f"{path}: not UTF-8 text: {err}") from None
    all_lines = text.splitlines()
    full = len(head) == HEAD_BYTES
    if full and all_lines:
        all_lines = all_lines[:-1]
    skip = 0
    while skip < len(all_lines) and (not all_lines[skip].strip() or all_lines[skip].lstrip().startswith("#")):
        skip += 1
    lines = [ln for ln in all_lines[skip : skip + 50] if ln.strip()]
    if not lines:
        if full:
            raise LogError(
                f"{path}: line {skip + 1} is longer than {HEAD_BYTES} bytes (expected a header of column names "
                f"or a row of numbers)"
            )
        raise LogError(f"{path}: empty file, no messages (no data rows)")
    delim, decimal = sniff(lines[:20])
    first = [f.strip().strip('"') for f in _fields(lines[0], delim)]
    headerless = all(_NUMBER.match(f) for f in first if f) and any(first)
    header_names: list[str] | None = None if headerless else list(first)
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
                    header_names = names
    if header_names is not None:
        _check_header(path, header_names, skip + 1)
    start = skip + (0 if headerless else 1)
    lazy: list[_LineTable] = []

    def table() -> _LineTable:  # one pass over the bytes, only when a row needs a line number
        if not lazy:
            lazy.append(_line_table(data, start, delim))
        return lazy[0]

    def ragged() -> None:
        _check_ragged(path, table(), len(header_names) if header_names is not None else None, skip + 1)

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
        ragged()  # a row with too many fields: say which line
        msg = str(err).replace("\n", " ")
        raise LogError(f"{path}: cannot parse as delimited text ({delim!r}): {msg}") from None
    # a row with more fields than the header makes pandas use the first column as the index; one
    # with fewer leaves NaN in the last column: only then are the rows counted
    if not isinstance(df.index, pd.RangeIndex) or (df.shape[1] and bool(df.iloc[:, -1].isna().any())):
        ragged()
    if headerless:
        df.columns = [f"col{i}" for i in range(df.shape[1])]
    if len(df) == 0:
        raise LogError(f"{path}: no messages (the file has a header but no data rows)")
    names = [str(c).strip() for c in df.columns]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise LogError(f"{path}: column {dup!r} appears twice in the header")
    arrays = {n: df.iloc[:, i].to_numpy() for i, n in enumerate(names)}
    n_rows = len(df)

    def locate(i: int) -> str:
        rows = table().lines
        if len(rows) != n_rows:  # quoted fields: pandas knows the rows better than a byte count
            return f"data row {i + 1}"
        return f"line {int(rows[i])}" if i < len(rows) else f"data row {i + 1}"

    return table_source(
        path,
        "csv",
        arrays,
        header_units={},
        parameters=_read_params(path),
        locate=locate,
        header_line=None if headerless else skip + 1,
        info={
            "delimiter": {"ws": "whitespace", "\t": "tab"}.get(delim, delim),
            "header": not headerless,
            "rows": len(df),
        },
    )


def _check_header(path: str, names: list[str], line: int) -> None:
    """Each column name once (pandas would silently rename a repeated one ``x.1``)."""
    seen: dict[str, int] = {}
    for j, raw in enumerate(names):
        n = str(raw).strip()
        if n and n in seen:
            raise LogError(
                f"{path}: line {line}, column {j + 1}: header {n!r} appears twice (also column {seen[n] + 1}); "
                f"expected each column name once"
            )
        seen.setdefault(n, j)


class _LineTable:
    """Line numbers (1-based) and field counts of the non-blank lines after the header."""

    def __init__(self, lines: np.ndarray, fields: np.ndarray | None):
        self.lines = lines
        self.fields = fields


@jit
def _scan_lines(a, delim, start_line, lines, fields):
    """One pass over the bytes: for each non-blank line after line ``start_line``, its number
    (1-based) and field count (``delim`` a byte, or -1 for runs of white space). Returns the
    number of lines stored and whether a quote was seen."""
    n = 0
    line = 1
    content = False
    count = 0
    in_token = False
    quote = False
    i = 3 if a.shape[0] >= 3 and a[0] == 0xEF and a[1] == 0xBB and a[2] == 0xBF else 0
    size = a.shape[0]
    while i <= size:
        c = a[i] if i < size else 10
        if c == 10:
            if content and line > start_line:
                lines[n] = line
                fields[n] = count + 1 if delim >= 0 else count
                n += 1
            line += 1
            content = False
            count = 0
            in_token = False
        else:
            space = c == 32 or c == 9 or c == 13
            if not space:
                content = True
            if c == 34:
                quote = True
            if delim >= 0:
                if c == delim:
                    count += 1
            elif space:
                in_token = False
            elif not in_token:
                in_token = True
                count += 1
        i += 1
    return n, quote


def _line_table(data: bytes, start_line: int, delim: str) -> _LineTable:
    """Number and count the fields of every non-blank line from line ``start_line + 1`` on
    (blank lines are those pandas skips: empty or white space only). Fields are not counted in
    a file with quotes, where a delimiter may sit inside a field."""
    a = np.frombuffer(data, np.uint8)
    most = int(np.count_nonzero(a == 10)) + 1
    lines = np.empty(most, np.int64)
    fields = np.empty(most, np.int64)
    n, quote = _scan_lines(a, -1 if delim == "ws" else ord(delim), start_line, lines, fields)
    return _LineTable(lines[:n], None if quote else fields[:n])


def _check_ragged(path: str, table: _LineTable, header_fields: int | None, header_line: int) -> None:
    """Every data line has as many fields as the header (or the first data line)."""
    if table.fields is None or not len(table.fields):
        return
    expected = header_fields if header_fields is not None else int(table.fields[0])
    bad = np.flatnonzero(table.fields != expected)
    if bad.size:
        i = int(bad[0])
        against = f"the header (line {header_line})" if header_fields is not None else f"line {int(table.lines[0])}"
        raise LogError(
            f"{path}: line {int(table.lines[i])}: {int(table.fields[i])} fields, expected {expected} as in {against}"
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
    header_line: int | None = None,
) -> Source:
    """A one-stream Source over named columns; canonical headers map themselves. A header
    ``name [unit]`` with a unit not known is an error for a canonical name and is kept as the
    column's unit otherwise (an error if the column is used)."""
    units = dict(header_units)
    bare: dict[str, str] = {}  # bare name (header without unit) -> header
    for j, h in enumerate(arrays):
        name, unit = split_header(h)
        if unit is None:
            written = bracket_unit(h)
            if written is not None:
                base, text = written
                if canonical_of(base) is not None:
                    at = f"line {header_line}, column {j + 1}" if header_line is not None else f"column {j + 1}"
                    raise LogError(
                        f"{path}: {at} {h!r}: unknown unit {text!r} for {canonical_of(base)} "
                        f"(supported: {', '.join(supported_units())})"
                    )
                units.setdefault(h, text)
                name = base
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
        j = list(arrays).index(h) + 1
        if a.dtype.kind == "b":
            raise LogError(f"{path}: {locate(0)}, column {j} {h!r}: expected a number, got {bool(a[0])}")
        if a.dtype.kind in "iu":
            return a
        if a.dtype.kind != "f":
            bad = next((i for i, v in enumerate(a) if not _is_number(v)), None)
            if bad is not None:
                raise LogError(f"{path}: {locate(bad)}, column {j} {h!r}: expected a number, got {_excerpt(a[bad])}")
            return np.array([(float(v) if v.strip() else np.nan) if isinstance(v, str) else v for v in a], np.float64)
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


def _is_number(v) -> bool:
    """A float NaN (an empty cell), a number pandas parsed, or text with ASCII digits only."""
    if isinstance(v, bool):
        return False
    if isinstance(v, int | float | np.integer | np.floating):
        return True
    return isinstance(v, str) and _STRICT_NUMBER.match(v) is not None


def _excerpt(v, limit: int = 40) -> str:
    text = repr(v)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _fmt(col: np.ndarray) -> list[str]:
    return list(map(repr, col.tolist()))


def write_csv(
    time_ns: np.ndarray, columns: dict[str, np.ndarray], path: str | Path, parameters: dict | None = None
) -> None:
    """Canonical names with SI units in the header (``position [m]``), comma-separated (tab
    for ``.tsv``); time in seconds when that round-trips to the nanosecond (a simulated log,
    a recording timed from zero), else ``time [ns]``: a float of seconds keeps 15-16
    significant digits, which cannot hold the nanoseconds of a stamp since 1970
    (1.7e18 ns); parameters in the sibling ``<name>.params.toml``."""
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

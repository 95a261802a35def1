"""Flat JSON objects (what lugretool writes) parsed into columns without one dict per message."""

from __future__ import annotations

import json
import re
import sys

import numpy as np

from lugretool._jit import jit

_JSON_VALUE_CHARS = b"0123456789+-.eEnul"


def json_flat_columns(payloads: list[bytes]) -> dict[str, np.ndarray] | None:
    """Compact flat JSON objects with the same keys in the same order and only numbers or
    null as values (what lugretool writes), parsed without building a dict per message.

    The key bytes are checked against the first message's keys, in order, for every message
    (:func:`_flat_json_rows`). Anything else falls back to json.loads.
    """
    if not payloads:
        return None
    try:
        first = json.loads(payloads[0])
    except (ValueError, UnicodeDecodeError, RecursionError):
        return None
    if (
        not isinstance(first, dict)
        or not 0 < len(first) < 30
        or not all(v is None or type(v) in (int, float) for v in first.values())
    ):
        return None
    keys = [json.dumps(k).encode() for k in first]
    n = len(payloads)
    m = len(keys)
    template = b"{" + b",".join(k + b":" for k in keys) + b"}"
    bodies = []
    for start in range(0, n, _JSON_BATCH):
        batch = payloads[start : start + _JSON_BATCH]
        body = _flat_json_rows(batch, template)
        if body is None:
            return None
        bodies.append(body)
    body = b"".join(bodies)
    vals = _parse_rows(body, n, m)
    if vals is None:
        return None
    return {json.loads(k): np.ascontiguousarray(vals[:, i]) for i, k in enumerate(keys)}


_JSON_BATCH = 50_000
_VALUE_BYTE = np.zeros(256, dtype=np.bool_)
_VALUE_BYTE[np.frombuffer(_JSON_VALUE_CHARS, dtype=np.uint8)] = True


@jit
def _flat_json_kernel(raw, ends, template, is_value_byte, out):
    """Walk concatenated flat JSON objects once: every byte outside the values must follow
    ``template`` (``{"k1":,"k2":}``) cyclically; value bytes (after ``:``, up to ``,`` or
    ``}``) must be number characters and are copied to ``out``, with ``,`` between values and
    a newline per object. Object k must end exactly at ``ends[k]`` (each message one whole
    object). Returns (bytes written, objects seen), or (-1, -1) on any deviation.
    """
    size = template.shape[0]
    t = 0
    written = 0
    objects = 0
    in_value = False
    value_length = 0
    for i in range(raw.shape[0]):
        c = raw[i]
        if in_value:
            if c == 44 or c == 125:  # "," or "}" ends the value
                if value_length == 0 or template[t] != c:
                    return -1, -1
                in_value = False
                out[written] = 10 if c == 125 else 44
                written += 1
                t += 1
                if t == size:
                    if objects >= ends.shape[0] or ends[objects] != i + 1:
                        return -1, -1
                    t = 0
                    objects += 1
            elif is_value_byte[c]:
                out[written] = c
                written += 1
                value_length += 1
            else:
                return -1, -1
        else:
            if template[t] != c:
                return -1, -1
            t += 1
            if c == 58:  # ":" starts a value
                in_value = True
                value_length = 0
    if in_value or t != 0:
        return -1, -1
    return written, objects


def _flat_json_rows(payloads: list[bytes], template: bytes) -> bytes | None:
    """Flat JSON objects, one per payload -> CSV rows of their values, or None when any
    payload is not exactly one object like ``template`` (same keys, same order, numbers or
    null only)."""
    raw = np.frombuffer(b"".join(payloads), dtype=np.uint8)
    ends = np.cumsum(np.fromiter(map(len, payloads), np.int64, len(payloads)))
    out = np.empty(raw.size, dtype=np.uint8)
    written, objects = _flat_json_kernel(raw, ends, np.frombuffer(template, dtype=np.uint8), _VALUE_BYTE, out)
    if written < 0 or objects != len(payloads):
        return None
    return out[:written].tobytes()


#: above this many values pandas' C parser (about 3x quicker per value than numpy's) pays for its
#: import (about 0.5 s); below it numpy parses the values (both round-trip repr floats exactly)
_PANDAS_VALUES = 1_000_000
#: a ``null`` that is not a whole value (``-null``, ``1null``): not a number
_PARTIAL_NULL = re.compile(rb"[^,\n]null|null[^,\n]")


def _parse_rows(body: bytes, n: int, m: int) -> np.ndarray | None:
    """``n`` lines of ``m`` comma-separated numbers (``null`` = NaN) -> (n, m) float64, or
    None if any field is not a number. Both parsers used (numpy's ``loadtxt`` for small logs,
    pandas' C parser for large ones, or when pandas is loaded anyway) round-trip repr floats
    exactly."""
    import io

    # the regex scans every byte (0.1 s on a 3.5 MB body); most logs hold no null at all
    if b"null" in body and _PARTIAL_NULL.search(body) is not None:
        return None
    if n * m <= _PANDAS_VALUES and "pandas" not in sys.modules:
        try:
            values = np.loadtxt(
                io.BytesIO(body.replace(b"null", b"nan")),
                delimiter=",",
                dtype=np.float64,
                comments=None,
                ndmin=2,
                encoding=None,
            )
        except ValueError:
            return None
        return values if values.shape == (n, m) else None
    import pandas as pd

    try:
        df = pd.read_csv(
            io.BytesIO(body),
            header=None,
            names=list(range(m)),
            sep=",",
            keep_default_na=False,
            na_values=["null"],
            skip_blank_lines=False,
            dtype=None,
            engine="c",
        )
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return None
    if df.shape != (n, m) or not all(dt.kind in "fi" for dt in df.dtypes):
        return None
    return df.to_numpy(np.float64)

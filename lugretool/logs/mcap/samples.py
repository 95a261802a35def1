"""Writing lugretool's own logs as MCAP: one message per sample on one channel.

JSON messages are formatted column-wise; CDR samples are encoded into fixed-size records. The
records go through the MCAP writer of :mod:`lugretool.logs.mcap.write` (re-exported here:
``McapChannelSpec``, ``write_mcap_messages``).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lugretool.errors import LogError
from lugretool.logs.atomic import atomic_write_with
from lugretool.logs.mcap.write import DEFAULT_CHUNK_SIZE, McapChannelSpec, write_mcap_messages
from lugretool.signals import SIGNALS, UNITS

#: the topic of a bench log's samples (replay results: ``/lugretool/replay/<law>``; validation
#: predictions: ``/lugretool/validation``)
SAMPLES_TOPIC = "/lugretool/samples"
META_PARAMETERS = "lugretool.parameters"
META_LOG = "lugretool.log"


def _json_strings(col: np.ndarray, name: str, path: str | Path) -> list[str]:
    col = np.asarray(col, np.float64)
    if np.isinf(col).any():
        i = int(np.flatnonzero(np.isinf(col))[0])
        raise LogError(
            f"{path}: column {name!r}, sample {i}: {col[i]} cannot be written (expected a finite number or NaN)"
        )
    if col.size == 0:
        return []
    # json.dumps formats floats with repr (shortest round-trip) in C
    s = json.dumps(col.tolist())[1:-1].split(", ")
    if np.isnan(col).any():
        for i in np.flatnonzero(np.isnan(col)).tolist():
            s[i] = "null"
    return s


def samples_schema(names: Sequence[str], stem: str = "Sample") -> tuple[str, bytes]:
    """The jsonschema of a JSON sample of ``names`` and its name, one per definition
    (``lugretool.Sample`` and eight hex digits of the schema, as for CDR)."""
    from lugretool.logs.cdr import schema_name

    props = {}
    for n in names:
        p: dict = {"type": ["number", "null"]}
        if n in SIGNALS:
            p["description"] = SIGNALS[n].description
            p["unit"] = UNITS[n]
        props[n] = p
    body = json.dumps(props, separators=(",", ":"), sort_keys=True)
    name = schema_name(body, stem, "lugretool.")
    return name, json.dumps({"title": name, "type": "object", "properties": props}, separators=(",", ":")).encode()


def json_payloads(columns: dict[str, np.ndarray], path: str | Path = "") -> list[bytes]:
    """One compact JSON object per sample, floats in repr precision, NaN as null."""
    names = list(columns)
    if not names:
        n = 0
        return []
    strs = [_json_strings(columns[k], k, path) for k in names]
    template = "{" + ",".join(json.dumps(k) + ":%s" for k in names) + "}"
    n = len(strs[0])
    return [(template % row).encode() for row in zip(*strs, strict=True)] if n else []


@dataclass
class SampleMessages:
    """What an encoder of lugretool's samples gives the writer: the channel, its messages (as
    ``payloads`` or as preallocated ``fixed_records``) and the file's profile."""

    channel: McapChannelSpec
    payloads: list[bytes] | None = None
    fixed_records: np.ndarray | None = None
    #: fills the payloads of fixed records start:stop (the writer calls it per chunk)
    fill_records: Callable[[int, int], None] | None = None
    profile: str = ""


def _json_samples(
    columns: dict[str, np.ndarray],
    n: int,
    topic: str,
    path: str | Path,
    float_type: str = "float64",
    stem: str = "Sample",
) -> SampleMessages:
    """The samples channel with one compact JSON object per sample and its jsonschema (JSON
    numbers keep every float64 digit; ``float_type`` must be float64)."""
    if float_type != "float64":
        raise LogError(f"{path}: JSON messages keep float64 values; {float_type} is for the cdr encoding")
    payloads = json_payloads(columns, path) if columns else [b"{}"] * n
    units = {k: UNITS.get(k, "1") for k in columns}
    name, schema = samples_schema(list(columns), stem)
    ch = McapChannelSpec(
        topic=topic,
        message_encoding="json",
        schema_name=name,
        schema_encoding="jsonschema",
        schema_data=schema,
        metadata={"lugretool.units": json.dumps(units)},
    )
    return SampleMessages(ch, payloads=payloads)


def _cdr_samples(
    columns: dict[str, np.ndarray],
    n: int,
    topic: str,
    path: str | Path,
    float_type: str = "float64",
    stem: str = "Sample",
    msgdef: str | None = None,
    units: dict[str, str] | None = None,
) -> SampleMessages:
    """The samples channel as ROS 2 CDR messages (every field ``float_type``: float64, or
    float32 for half the bytes at 7 significant digits) with a ros2msg schema, under the
    ``ros2`` profile (:mod:`lugretool.logs.cdr` says why). ``msgdef`` replaces the flat
    definition by one of the same float64 layout (nested messages:
    :func:`lugretool.logs.cdr.nested_msgdef`); the schema is named after it with ``stem``;
    ``units`` replaces the ``lugretool.units`` of the channel (default: each canonical
    column's SI unit)."""
    if not columns:  # a message needs at least one field: no columns stay JSON
        return _json_samples(columns, n, topic, path, stem=stem)
    from lugretool.logs import cdr

    if float_type not in cdr.FLOAT_TYPES:
        raise LogError(f"{path}: float type {float_type!r} (expected {' or '.join(cdr.FLOAT_TYPES)})")
    try:
        msgdef = msgdef or cdr.sample_msgdef(list(columns), float_type)
    except LogError as err:
        raise LogError(f"{path}: {err}") from None
    cols = []
    for k, v in columns.items():
        col = np.asarray(v, np.float64)
        if col.shape != (n,):
            raise LogError(f"{path}: column {k!r} has {col.size} samples, time has {n}")
        if np.isinf(col).any():  # the same rule as the JSON writer: finite or NaN
            i = int(np.flatnonzero(np.isinf(col))[0])
            raise LogError(
                f"{path}: column {k!r}, sample {i}: {col[i]} cannot be written (expected a finite number or NaN)"
            )
        if float_type == "float32":
            big = np.abs(col) > np.finfo(np.float32).max
            if big.any():
                i = int(np.flatnonzero(big)[0])
                raise LogError(
                    f"{path}: column {k!r}, sample {i}: {col[i]} is beyond the float32 range (write float64)"
                )
        cols.append(col)
    units = units or {k: UNITS.get(k, "1") for k in columns}
    ch = McapChannelSpec(
        topic=topic,
        message_encoding="cdr",
        schema_name=cdr.schema_name(msgdef, stem),
        schema_encoding="ros2msg",
        schema_data=msgdef.encode(),
        metadata={"lugretool.units": json.dumps(units)},
    )
    rows = cdr.sample_rows(n, len(cols), cdr.MESSAGE_HEAD_SIZE, float_type)

    def fill(start: int, stop: int) -> None:
        cdr.fill_samples(rows, cols, start, stop, cdr.MESSAGE_HEAD_SIZE, float_type)

    return SampleMessages(ch, fixed_records=rows, fill_records=fill, profile="ros2")


#: message encoding of lugretool's own logs -> (columns, samples, topic, path) -> SampleMessages;
#: the reading side chooses its decoder in :data:`lugretool.logs.mcap.decode.DECODERS`
SAMPLE_ENCODERS = {"cdr": _cdr_samples, "json": _json_samples}


def write_mcap(
    time_ns: np.ndarray,
    columns: dict[str, np.ndarray],
    path: str | Path,
    parameters: dict | None = None,
    *,
    compression: str = "zstd",
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    topic: str = SAMPLES_TOPIC,
    message_encoding: str = "cdr",
    float_type: str = "float64",
    stem: str = "Sample",
    msgdef: str | None = None,
    metadata: dict[str, str] | None = None,
    units: dict[str, str] | None = None,
) -> None:
    """One message per sample on ``topic`` (all columns as fields, log time = publish time =
    ``time_ns``), encoded as ``message_encoding`` (:data:`SAMPLE_ENCODERS`): ``"cdr"`` (the
    default) writes ROS 2 CDR messages with a ros2msg schema under the ``ros2`` profile,
    ``"json"`` JSON messages with a jsonschema; ``float_type="float32"`` makes the CDR fields
    float32 (half the bytes, 7 significant digits); zstd chunks, parameters as the metadata record
    ``lugretool.parameters`` (key ``json``: a JSON string). The schema is named ``stem`` and
    a digest of its definition (:func:`lugretool.logs.cdr.schema_name`); ``msgdef`` (CDR only)
    replaces the flat definition by a nested one of the same layout, with its ``units``;
    ``metadata`` is added to the ``lugretool.log`` record. Written atomically."""
    t = np.asarray(time_ns, np.int64)
    if t.size and t.min() < 0:
        raise LogError(f"{path}: MCAP log times are unsigned; time {int(t.min())} ns is negative")
    encoder = SAMPLE_ENCODERS.get(message_encoding)
    if encoder is None:
        raise LogError(
            f"{path}: unsupported message encoding {message_encoding!r} (supported: {', '.join(SAMPLE_ENCODERS)})"
        )
    if msgdef is not None and message_encoding != "cdr":
        raise LogError(f"{path}: a message definition is for cdr messages, not {message_encoding}")
    extra: dict = {"msgdef": msgdef, "units": units} if msgdef is not None else {}
    messages = encoder(columns, len(t), topic, path, float_type, stem, **extra)

    from lugretool import __version__

    meta = [(META_LOG, {"version": str(__version__), "channel": topic, "time": "log_time", **(metadata or {})})]
    if parameters:
        try:
            meta.append((META_PARAMETERS, {"json": json.dumps(parameters, allow_nan=False)}))
        except (TypeError, ValueError) as err:
            raise LogError(f"{path}: parameters are not JSON-able: {err}") from None
    atomic_write_with(
        path,
        lambda f: write_mcap_messages(
            f,
            [messages.channel],
            channel_ids=np.zeros(len(t), np.int64),
            log_times=t.astype(np.uint64),
            payloads=messages.payloads,
            fixed_records=messages.fixed_records,
            fill_records=messages.fill_records,
            metadata=meta,
            compression=compression,
            chunk_size=chunk_size,
            profile=messages.profile,
        ),
    )

"""Parquet logs. Parameters and units live in the file's key-value metadata."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from lugretool.errors import LogError
from lugretool.logs.atomic import atomic_write_with
from lugretool.logs.csv import table_source
from lugretool.logs.source import Source
from lugretool.signals import UNITS

META_PARAMETERS = b"lugretool.parameters"
META_UNITS = b"lugretool.units"


def read_parquet_source(path: str | Path) -> Source:
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = str(path)
    try:
        table = pq.read_table(path)
    except OSError as err:
        raise LogError(f"{path}: cannot read as Parquet: {err}") from None
    except (pa.ArrowException, ValueError) as err:
        raise LogError(f"{path}: cannot read as Parquet: {err}") from None
    meta = table.schema.metadata or {}
    try:
        parameters = json.loads(meta[META_PARAMETERS]) if META_PARAMETERS in meta else {}
        units = json.loads(meta[META_UNITS]) if META_UNITS in meta else {}
    except (ValueError, UnicodeDecodeError) as err:
        raise LogError(f"{path}: invalid lugretool metadata: {err}") from None
    if not isinstance(parameters, dict) or not isinstance(units, dict):
        raise LogError(f"{path}: lugretool metadata must be JSON objects")
    if table.num_rows == 0:
        raise LogError(f"{path}: no messages (the table has no rows)")
    arrays: dict[str, np.ndarray] = {}
    for name, col in zip(table.column_names, table.columns, strict=True):
        typ = col.type
        if pa.types.is_timestamp(typ) or pa.types.is_duration(typ):
            col = col.cast(pa.timestamp("ns") if pa.types.is_timestamp(typ) else pa.duration("ns"))
            arrays[name] = col.cast(pa.int64()).to_numpy()
            units.setdefault(name, "ns")
        elif pa.types.is_integer(typ) or pa.types.is_floating(typ) or pa.types.is_boolean(typ):
            if col.null_count:
                arrays[name] = col.cast(pa.float64()).to_numpy(zero_copy_only=False)
            else:
                arrays[name] = col.to_numpy()
        else:
            arrays[name] = np.asarray(col.to_pylist(), dtype=object)
    return table_source(
        path,
        "parquet",
        arrays,
        header_units={str(k): str(v) for k, v in units.items()},
        parameters=parameters,
        locate=lambda i: f"row {i}",
        info={"rows": table.num_rows},
    )


def write_parquet(
    time_ns: np.ndarray, columns: dict[str, np.ndarray], path: str | Path, parameters: dict | None = None
) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = ["time", *columns]
    arrays = [pa.array(np.asarray(time_ns, np.int64))]
    arrays += [pa.array(np.asarray(c, np.float64)) for c in columns.values()]
    units = {"time": "ns", **{k: UNITS.get(k, "1") for k in columns}}
    meta = {META_UNITS: json.dumps(units).encode()}
    if parameters:
        try:
            meta[META_PARAMETERS] = json.dumps(parameters).encode()
        except (TypeError, ValueError) as err:
            raise LogError(f"{path}: parameters are not JSON-able: {err}") from None
    table = pa.Table.from_arrays(arrays, names=names).replace_schema_metadata(meta)
    atomic_write_with(path, lambda f: pq.write_table(table, f))

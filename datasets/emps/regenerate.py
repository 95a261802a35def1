"""Regenerate the EMPS log: python datasets/emps/regenerate.py

Reads the estimation set of the EMPS benchmark (``tests/data/emps/DATA_EMPS.mat``, see its
README) and writes ``log.parquet`` (zstd-compressed) with lugretool's canonical channels: ``position`` = qm [m],
``position_ref`` = qg [m] and ``force`` = gtau * vir [N] (the drive force the controller
commanded), the time stamps t [s] in nanoseconds. No value is changed; qm and qg are float64 as
in the file, the time is rounded to the nanosecond.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.io

from lugretool.logs import write_log

HERE = Path(__file__).resolve().parent
SOURCE = HERE.parents[1] / "tests" / "data" / "emps" / "DATA_EMPS.mat"


def columns() -> dict[str, np.ndarray]:
    """The channels of the log from ``DATA_EMPS.mat``."""
    d = scipy.io.loadmat(SOURCE)
    gtau = float(np.asarray(d["gtau"]).ravel()[0])
    return {
        "time_ns": np.rint(np.asarray(d["t"], float).ravel() * 1e9).astype(np.int64),
        "position": np.asarray(d["qm"], float).ravel(),
        "position_ref": np.asarray(d["qg"], float).ravel(),
        "force": gtau * np.asarray(d["vir"], float).ravel(),
    }


def main() -> Path:
    """Write ``log.parquet`` beside this script (lugretool's writer, then zstd recompression)."""
    import tempfile

    import pyarrow.parquet as pq

    run = {"description": "EMPS estimation set (DATA_EMPS.mat), Janot, Gautier, Brunot 2019"}
    path = HERE / "log.parquet"
    with tempfile.TemporaryDirectory() as tmp:
        plain = write_log(columns(), Path(tmp) / "log.parquet", {"run": run})
        pq.write_table(pq.read_table(plain), path, compression="zstd", compression_level=19)
    return path


if __name__ == "__main__":
    written = main()
    print(f"wrote {written} ({written.stat().st_size} bytes)")

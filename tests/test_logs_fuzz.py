"""Fuzzing: whatever the bytes, the readers raise LogError or read cleanly."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lugretool.errors import LogError
from lugretool.logs import LogWarning, iter_raw_messages, log_info, read_log, write_log

DATA = Path(__file__).parent / "data"
FUZZ = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)


def _try(path: Path, mapping=None) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        try:
            read_log(path, mapping)
        except LogError:
            pass
        try:
            log_info(path)
        except LogError:
            pass
        if path.suffix == ".mcap":
            try:
                list(iter_raw_messages(path))
            except LogError:
                pass


@FUZZ
@given(data=st.binary(max_size=2000), suffix=st.sampled_from([".mcap", ".csv", ".parquet"]))
def test_random_bytes(tmp_path_factory, data, suffix):
    p = tmp_path_factory.mktemp("f") / f"x{suffix}"
    p.write_bytes(data)
    _try(p)
    _try(p, ["position=col1", "time=col0"])


_cell = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**20), 10**20).map(str),
    st.text(alphabet="0123456789.,;-e+ \tabnN\"'#[]()_", max_size=8),
)


@FUZZ
@given(
    header=st.lists(
        st.sampled_from(
            ["time", "time [ms]", "position [mm]", "pressure_1", "force_kN", "x", "valve_command [V]", "", "time"]
        ),
        max_size=5,
    ),
    rows=st.lists(st.lists(_cell, min_size=0, max_size=5), max_size=12),
    sep=st.sampled_from([",", ";", "\t", " "]),
)
def test_random_csv(tmp_path_factory, header, rows, sep):
    text = "\n".join([sep.join(header)] + [sep.join(r) for r in rows])
    p = tmp_path_factory.mktemp("c") / "x.csv"
    p.write_text(text)
    _try(p)


def _intact_bytes() -> bytes:
    import tempfile

    rng = np.random.default_rng(0)
    n = 300
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "a.mcap"
        write_log(
            {
                "time_ns": np.arange(n, dtype=np.int64) * 1_000_000 + 1,
                "position": rng.uniform(0, 0.1, n),
                "pressure_1": rng.uniform(1e5, 5e5, n),
            },
            p,
            parameters={"plant": {"m": 1.0}},
            compression="",
            chunk_size=2048,
        )
        return p.read_bytes()


INTACT = _intact_bytes()
SEEDS = [
    INTACT,
    (DATA / "rosbag2" / "cdr_test" / "cdr_test_0.mcap").read_bytes(),
    (DATA / "mcap-conformance" / "TenMessages" / "TenMessages-ch-chx-mx-st-sum.mcap").read_bytes(),
]


@FUZZ
@given(
    which=st.integers(0, len(SEEDS) - 1),
    edits=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 255)), min_size=1, max_size=6),
    cut=st.one_of(st.none(), st.floats(0, 1)),
)
def test_mutated_mcap(tmp_path_factory, which, edits, cut):
    data = bytearray(SEEDS[which])
    for where, value in edits:
        data[int(where * len(data))] = value
    if cut is not None:
        data = data[: int(cut * len(data))]
    p = tmp_path_factory.mktemp("m") / "x.mcap"
    p.write_bytes(bytes(data))
    _try(p)
    _try(p, ["force=/test_topic.int32_value"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        try:
            read_log(p, ignore_crc=True)
        except LogError:
            pass

"""CSV and Parquet logs, mapping and units, validation.

Expected values: the raw Zillen CSV rows (tests/data/zillen, CC0, E. Zillen 2021; row numbers
are 1-based file lines), unit definitions (1 bar = 1e5 Pa, 1 psi = 6894.757293168 Pa, default
atmosphere 1.013e5 Pa as the project specifies), or the data the test itself wrote.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lugretool.errors import LogError
from lugretool.logs import (
    ATMOSPHERIC_PRESSURE,
    convert_log,
    load_mapping,
    log_info,
    parse_unit,
    read_log,
    write_log,
)
from lugretool.logs.csv import params_path

DATA = Path(__file__).parents[1] / "data"


def _log_columns(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    t = (1_700_000_000_000_000_000 + np.cumsum(rng.integers(900_000, 1_100_000, n))).astype(np.int64)
    cols = {
        "position": rng.uniform(0, 0.1, n),
        "pressure_1": rng.uniform(1e5, 6e5, n),
        "pressure_2": rng.uniform(1e5, 6e5, n),
        "valve_command": rng.uniform(-1, 1, n),
        "force": rng.standard_normal(n) * 1e-3,
    }
    cols["valve_command"][7] = np.nan
    return t, cols


ZILLEN = DATA / "zillen"
ZMAP = ["time=col0", "time=ms", "position=col4", "position=mm", "pressure_1=col5", "pressure_1=bar_gauge", "force=col6"]


def test_zillen_1bar_values_by_hand():
    log = read_log(ZILLEN / "O-ring257_1bar.csv", ZMAP)
    assert len(log) == 5828  # wc -l of the file
    # line 1: 0.000 4.469 0.504 1.076 -0.004 0.995 49.660
    assert log.time_ns[0] == 0
    assert log["position"][0] == pytest.approx(-0.004e-3)
    assert log["pressure_1"][0] == pytest.approx(0.995e5 + 1.013e5)
    assert log["force"][0] == 49.660
    # line 2: 276.000 4.625 0.516 1.269 2.066 1.020 58.639
    assert log.time_ns[1] == 276_000_000
    assert log.time_s[1] == pytest.approx(0.276)
    assert log["position"][1] == pytest.approx(2.066e-3)
    assert log["pressure_1"][1] == pytest.approx(1.020e5 + ATMOSPHERIC_PRESSURE)
    # line 100: 1266.000 5.570 0.526 1.278 14.679 1.039 59.052
    assert log.time_ns[99] == 1_266_000_000
    assert log["position"][99] == pytest.approx(14.679e-3)
    assert log["force"][99] == 59.052
    # 0 -> 276 ms between lines 1 and 2 is far more than 5 x the 10 ms median interval
    assert log.gaps[0] == (0, 276_000_000)
    assert log.units == {"time": "ms", "position": "mm", "pressure_1": "bar_gauge", "force": "N"}
    assert log.channel_map["pressure_1"] == "col5"
    df = log.to_pandas()
    assert list(df.columns) == ["time", "position", "pressure_1", "force"]
    assert df["time"].iloc[1] == pytest.approx(0.276)


def test_zillen_7bar_with_toml_mapping(tmp_path):
    m = tmp_path / "map.toml"
    m.write_text(
        "atmospheric_pressure = 100000.0\n"
        'time = { source = "col0", unit = "ms" }\n'
        'position = { source = "col4", unit = "mm" }\n'
        'pressure_1 = { source = "col5", unit = "bar", gauge = true }\n'
        'force = "col6"\n'
    )
    log = read_log(ZILLEN / "O-ring257_7bar.csv", m, required=("position", "force"))
    assert len(log) == 8557
    # line 2: 11.000 4.483 3.501 7.879 0.004 6.991 366.157
    assert log.time_ns[1] == 11_000_000
    assert log["pressure_1"][1] == pytest.approx(6.991e5 + 1e5)
    assert log["force"][1] == 366.157
    with pytest.raises(LogError, match="'valve_command' is required"):
        log.require("valve_command", command="for replay")


def test_headerless_without_mapping_is_an_error():
    with pytest.raises(LogError, match=r"col0.*col6|does not map itself"):
        read_log(ZILLEN / "O-ring257_1bar.csv")


def test_gauge_as_absolute_is_an_error():
    # col5 is gauge bar; read as absolute Pa it is ~1 Pa: a warning
    log = read_log(ZILLEN / "O-ring257_1bar.csv", ["time=col0", "time=ms", "pressure_1=col5"])
    (notice,) = log.notices
    assert (notice.kind, notice.channel, notice.unit) == ("unit", "pressure_1", "bar")
    assert "looks like bar" in notice.message and notice.message.startswith(str(ZILLEN / "O-ring257_1bar.csv"))
    assert log.warnings == [notice.message]


@pytest.mark.parametrize("sep", [",", ";", "\t", "  "])
@pytest.mark.parametrize(
    "header",
    ["time [s]{s}position [mm]{s}pressure_1[bar]{s}force_kN", "time (s){s}position_mm{s}pressure_1_bar{s}force [kN]"],
)
def test_csv_sniffing_and_header_units(tmp_path, sep, header):
    p = tmp_path / "a.txt"
    rows = [f"{0.01 * i!r}{sep}{i}{sep}{2 + 0.5 * i}{sep}{0.1 * i}" for i in range(20)]
    p.write_text(header.format(s=sep) + "\n" + "\n".join(rows) + "\n")
    log = read_log(p)
    assert log.time_ns[:3].tolist() == [0, 10_000_000, 20_000_000]
    assert log["position"][3] == pytest.approx(3e-3)
    assert log["pressure_1"][2] == pytest.approx(3e5)  # 2 + 0.5*2 bar
    assert log["force"][4] == pytest.approx(400.0)


def test_semicolon_decimal_comma(tmp_path):
    p = tmp_path / "eu.csv"
    p.write_text("time [ms];position [mm]\n0;1,5\n10;2,5\n20;3,5\n")
    log = read_log(p)
    assert log["position"].tolist() == pytest.approx([1.5e-3, 2.5e-3, 3.5e-3])


def test_units():
    assert parse_unit("psi").factor == pytest.approx(6894.757293168)
    assert parse_unit("kPa_gauge").gauge
    assert parse_unit("MPa").factor == 1e6
    assert parse_unit("uN").factor == 1e-6
    assert parse_unit("furlong") is None
    with pytest.raises(LogError, match="unknown unit"):
        load_mapping({"position": {"source": "x", "unit": "furlong"}})
    with pytest.raises(LogError, match="not a canonical signal"):
        load_mapping(["pozition=x"])


def test_valve_volts_and_unit_mismatch(tmp_path):
    p = tmp_path / "v.csv"
    p.write_text("t,u,p\n0,0,1\n1,5,2\n2,10,3\n")
    log = read_log(p, ["time=t", "valve_command=u", "valve_command=V", "pressure_2=p", "pressure_2=psi"])
    assert log["valve_command"].tolist() == [-1.0, 0.0, 1.0]  # (u - 5) / 5
    assert log["pressure_2"][0] == pytest.approx(6894.757293168)
    with pytest.raises(LogError, match="does not fit position"):
        read_log(p, ["time=t", "position=p", "position=bar"])


@pytest.mark.parametrize(
    "body, match",
    [
        ("time,position\n0,1\n1,2\n1,3\n", r"line 4: duplicate timestamp"),
        ("time,position\n0,1\n2,2\n1,3\n", r"line 4: decreasing timestamp"),
        ("time,position\n0,1\n1,nan\n2,nan\n3,nan\n4,1\n", r"'position', line 3: a run of 3 NaN"),
        ("time,position\n0,1\n1,inf\n2,1\n", r"'position', line 3: inf"),
        ("time,pressure_1\n0,1e5\n1,-3\n2,1e5\n", r"negative"),
        ("time,position\n", r"no messages"),
        ("", r"no messages"),
        ("time,position\n0,abc\n1,2\n", r"expected a number"),
    ],
)
def test_validation_errors(tmp_path, body, match):
    p = tmp_path / "bad.csv"
    p.write_text(body)
    with pytest.raises(LogError, match=match) as e:
        read_log(p)
    assert str(p) in str(e.value)


def test_stroke_and_nan_dropout(tmp_path):
    p = tmp_path / "s.csv"
    p.write_text("time,position [mm]\n0,10\n1,nan\n2,20\n3,500\n")
    with pytest.raises(LogError, match="far outside the 0.1 m stroke"):
        read_log(p, stroke=0.1)
    log = read_log(p, stroke=1.0)  # an isolated NaN is kept
    assert np.isnan(log["position"][1])


@pytest.mark.parametrize("suffix", [".csv", ".tsv", ".parquet", ".mcap"])
def test_round_trips(tmp_path, suffix):
    t, cols = _log_columns(500, seed=5)
    params = {"plant": {"area": 8.04e-4, "name": "bench A"}, "controller": {"kp": 2.0}}
    p = tmp_path / f"r{suffix}"
    write_log({"time_ns": t, **cols}, p, parameters=params)
    log = read_log(p)
    assert log.time_ns.tolist() == t.tolist()
    for k, v in cols.items():
        assert np.array_equal(log[k], v, equal_nan=True), k
    assert log.parameters == params
    # and once more through the BenchLog itself, into every other format
    for other in (".csv", ".parquet", ".mcap"):
        q = tmp_path / f"again{other}"
        write_log(log, q)
        back = read_log(q)
        assert back.time_ns.tolist() == t.tolist()
        assert all(np.array_equal(back[k], v, equal_nan=True) for k, v in cols.items())
        assert back.parameters == params
    if suffix == ".csv":
        assert params_path(p).exists()
        assert p.read_text().splitlines()[0].startswith("time [ns],position [m],pressure_1 [Pa]")


def test_csv_time_in_seconds_when_exact(tmp_path):
    p = tmp_path / "s.csv"
    write_log({"time": np.arange(5) * 0.01, "position": np.zeros(5)}, p)
    assert p.read_text().splitlines()[:2] == ["time [s],position [m]", "0.0,0.0"]
    assert read_log(p).time_ns.tolist() == [0, 10_000_000, 20_000_000, 30_000_000, 40_000_000]


def test_convert_does_not_touch_input(tmp_path):
    src = ZILLEN / "O-ring257_1bar.csv"
    before = src.read_bytes()
    out = tmp_path / "z.mcap"
    convert_log(src, out, ZMAP)
    assert src.read_bytes() == before
    a = read_log(src, ZMAP)
    b = read_log(out)
    assert b.time_ns.tolist() == a.time_ns.tolist()
    assert np.array_equal(b["pressure_1"], a["pressure_1"])
    info = log_info(out)
    assert info["mapping"]["force"] == "/lugretool/samples.force"


def test_parquet_foreign_timestamp_column(tmp_path):
    import pandas as pd

    df = pd.DataFrame({"time": pd.to_datetime([0, 10, 20], unit="ms"), "position [mm]": [1.0, 2.0, 3.0]})
    p = tmp_path / "f.parquet"
    df.to_parquet(p)
    log = read_log(p)
    assert log.time_ns.tolist() == [0, 10_000_000, 20_000_000]
    assert log["position"].tolist() == pytest.approx([1e-3, 2e-3, 3e-3])


def test_unknown_suffix_lists_supported(tmp_path):
    p = tmp_path / "x.xlsx"
    p.write_bytes(b"x")
    with pytest.raises(LogError, match=r"\.csv.*\.parquet.*\.mcap"):
        read_log(p)
    with pytest.raises(LogError, match="cannot write"):
        write_log({"time": [0.0]}, tmp_path / "x.xlsx")


@pytest.mark.parametrize(
    "text,match",
    [
        ("time,position\n1.797693134862316e+299,0.1\n", "beyond"),  # time overflows once in ns
        ("time,force_kN\n0.0,1.797693134862316e+305\n", "beyond the float range"),  # kN to N overflows
    ],
)
def test_values_beyond_the_float_range_after_conversion_are_errors(tmp_path, text, match):
    """Found by the fuzz test: a value that overflows float64 once converted to SI is refused in
    one line, not left to a RuntimeWarning."""
    path = tmp_path / "huge.csv"
    path.write_text(text)
    with pytest.raises(LogError, match=match):
        read_log(path)


def test_a_pandas_still_being_imported_does_not_break_writing(tmp_path, monkeypatch):
    """A protocol writes its logs on a thread while the caller may be importing pandas: the
    writer then found ``sys.modules["pandas"]`` without ``DataFrame`` and failed with
    AttributeError (seen in the simulate notebook). Its columns are read by their class now."""
    import sys
    import types

    import pandas as pd

    t, cols = _log_columns(50, seed=6)
    monkeypatch.setitem(sys.modules, "pandas", types.ModuleType("pandas"))  # partially initialised
    write_log({"time_ns": t, **cols}, tmp_path / "dict.mcap")
    monkeypatch.undo()
    frame = pd.DataFrame({"time_ns": t, **cols})
    write_log(frame, tmp_path / "frame.mcap")
    for name in ("dict.mcap", "frame.mcap"):
        log = read_log(tmp_path / name)
        assert log.time_ns.tolist() == t.tolist()
        assert all(np.array_equal(log[k], v, equal_nan=True) for k, v in cols.items())

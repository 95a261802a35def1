"""CSV that is not data: each case is an exact error naming the line and the column.

The expected line numbers are counted by hand from the text written in each test (line 1 is
the header)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from lugretool.errors import LogError
from lugretool.logs import read_log


def _csv(tmp_path, text: str, name: str = "x.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


@pytest.mark.parametrize(
    "cell, shown",
    [("1_000", "'1_000'"), ("\u0661\u0662", "'\u0661\u0662'"), ("0x10", "'0x10'"), ("1.5.2", "'1.5.2'")],
    ids=["underscore", "arabic-indic", "hex", "two-points"],
)
def test_numbers_are_ascii_decimal(tmp_path, cell, shown):
    p = _csv(tmp_path, f"time [s],position [m]\n0.0,0.1\n0.1,{cell}\n0.2,0.3\n")
    with pytest.raises(LogError, match=rf"line 3, column 2 'position \[m\]': expected a number, got {shown}$"):
        read_log(p)


def test_true_false_are_not_numbers(tmp_path):
    p = _csv(tmp_path, "time [s],position [m],force [N]\n0.0,0.1,True\n0.1,0.2,False\n")
    with pytest.raises(LogError, match=r"line 2, column 3 'force \[N\]': expected a number, got True"):
        read_log(p)


def test_duplicate_header(tmp_path):
    p = _csv(tmp_path, "time [s],position [m],position [m]\n0.0,0.1,0.2\n0.1,0.2,0.3\n")
    with pytest.raises(LogError, match=r"line 1, column 3: header 'position \[m\]' appears twice \(also column 2\)"):
        read_log(p)


def test_line_numbers_count_blank_lines(tmp_path):
    # the bad value sits on line 6: header, 0.0, blank, blank (spaces), 0.1, 0.2
    p = _csv(tmp_path, "time [s],position [m]\n0.0,0.1\n\n   \n0.1,0.2\n0.2,abc\n")
    with pytest.raises(LogError, match=r"line 6, column 2 'position \[m\]': expected a number, got 'abc'"):
        read_log(p)
    # and with a comment block above the header
    p = _csv(tmp_path, "# rig 3\n\ntime [s],position [m]\n0.0,0.1\n\n0.1,inf\n", "c.csv")
    with pytest.raises(LogError, match=r"line 6: inf"):
        read_log(p)


def test_long_header_is_not_an_empty_file(tmp_path):
    names = [f"extra_{i:06d}" for i in range(8000)]  # 100 kB of header
    header = ",".join(["time [s]", "position [m]", *names])
    row = ",".join(["0.0", "0.1", *(["1"] * len(names))])
    row2 = ",".join(["0.1", "0.2", *(["1"] * len(names))])
    p = _csv(tmp_path, f"{header}\n{row}\n{row2}\n")
    assert len(header) > 65536
    log = read_log(p)
    assert log.columns["position"].tolist() == [0.1, 0.2]
    # a single line beyond the 1 MiB the sniffer reads is an error naming it
    p = _csv(tmp_path, "x" * (1 << 21), "huge.csv")
    with pytest.raises(LogError, match=r"line 1 is longer than 1048576 bytes"):
        read_log(p)


@pytest.mark.parametrize(
    "rows, line, fields",
    [("0.0,0.1\n0.1,0.2,9\n", 3, 3), ("0.0,0.1\n0.1\n", 3, 1), ("0.0,0.1,7\n0.1,0.2\n", 2, 3)],
    ids=["one-more", "one-less", "implicit-index"],
)
def test_ragged_rows(tmp_path, rows, line, fields):
    p = _csv(tmp_path, "time [s],position [m]\n" + rows)
    with pytest.raises(LogError, match=rf"line {line}: {fields} fields, expected 2 as in the header \(line 1\)"):
        read_log(p)


def test_ragged_rows_whitespace_delimited(tmp_path):
    p = _csv(tmp_path, "time position\n0.0 0.1\n0.1 0.2\n0.2 0.3 0.4\n", "w.txt")
    with pytest.raises(LogError, match=r"line 4: 3 fields, expected 2 as in the header"):
        read_log(p)


def test_unknown_unit(tmp_path):
    p = _csv(tmp_path, "time [s],position [furlong]\n0.0,0.1\n0.1,0.2\n")
    with pytest.raises(LogError, match=r"line 1, column 2 'position \[furlong\]': unknown unit 'furlong' for position"):
        read_log(p)
    # a column that is not canonical keeps its unit: using it is the error
    p = _csv(tmp_path, "time [s],stroke [furlong]\n0.0,0.1\n0.1,0.2\n", "m.csv")
    with pytest.raises(LogError, match=r"unknown unit 'furlong' for position"):
        read_log(p, ["position=stroke"])


@pytest.mark.parametrize(
    "header, value, message",
    [
        ("pressure_1 [Pa]", "1e308", r"pressure_1 = 1e\+308 Pa is physically impossible"),
        ("position [mm]", "5e7", r"position = 50000 m is physically impossible"),
        ("force [kN]", "-2e6", r"force = -2e\+09 N is physically impossible"),
    ],
)
def test_physically_impossible_values(tmp_path, header, value, message):
    p = _csv(tmp_path, f"time [s],{header}\n0.0,1\n0.1,{value}\n0.2,1\n")
    with pytest.raises(LogError, match=re.escape(f"channel {header!r}, line 3: ") + message):
        read_log(p)


def test_clean_csv_still_reads(tmp_path):
    # quoted cells, a BOM, CRLF line ends and blank lines: all fine
    p = tmp_path / "ok.csv"
    p.write_bytes(b'\xef\xbb\xbf"time [s]","position [mm]"\r\n0.0,1.5\r\n\r\n0.1,2.5\r\n')
    log = read_log(p)
    assert log.columns["position"].tolist() == [0.0015, 0.0025]
    assert np.array_equal(log.time_ns, [0, 100_000_000])

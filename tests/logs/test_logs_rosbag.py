"""rosbag2 directories read as one log, field names listed on a bad field, notices in one line.

Expected counts come from the bags' metadata.yaml (tests/data/rosbag2, Apache-2.0) or from the
messages written here."""

from __future__ import annotations

from pathlib import Path

import pytest
import typer

from lugretool.cli.console import reports_errors, warn_notices
from lugretool.errors import LogError
from lugretool.logs import LogNotice, log_info, read_log
from lugretool.logs.benchlog import RECORDING
from lugretool.logs.mcap.samples import McapChannelSpec, write_mcap_messages
from lugretool.logs.rosbag import bag_files

DATA_ROSBAG = Path(__file__).parents[1] / "data" / "rosbag2"


def _split(path, specs, messages):
    with open(path, "wb") as f:
        write_mcap_messages(f, specs, messages)


def _bag(tmp_path, with_metadata: bool = True):
    """Two split files; the channel ids of the two topics swap between them."""
    d = tmp_path / "bag"
    d.mkdir()
    a, b = McapChannelSpec("/a", "json"), McapChannelSpec("/b", "json")
    # file 0: /a id 1, /b id 2; file 1: /b id 1, /a id 2
    _split(d / "bag_0.mcap", [a, b], [(0, 10, 10, b'{"v":0}'), (1, 15, 15, b'{"v":100}'), (0, 20, 20, b'{"v":1}')])
    _split(d / "bag_1.mcap", [b, a], [(1, 30, 30, b'{"v":2}'), (0, 35, 35, b'{"v":101}'), (1, 40, 40, b'{"v":3}')])
    if with_metadata:
        (d / "metadata.yaml").write_text(
            "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
            "  relative_file_paths:\n    - bag_0.mcap\n    - bag_1.mcap\n  message_count: 6\n"
        )
    return d


@pytest.mark.parametrize("with_metadata", [True, False])
def test_split_bag_reads_as_one_log(tmp_path, with_metadata):
    d = _bag(tmp_path, with_metadata)
    assert [p.name for p in bag_files(d)] == ["bag_0.mcap", "bag_1.mcap"]
    log = read_log(d, ["force=/a.v"])
    assert log.columns["force"].tolist() == [0.0, 1.0, 2.0, 3.0]
    assert log.time_ns.tolist() == [10, 20, 30, 40]
    info = log_info(d)
    assert {c["name"]: c["messages"] for c in info["channels"]} == {"/a": 4, "/b": 2}
    assert info["messages"] == 6 and info["finished"]


def test_shipped_bag_directories_match_their_metadata():
    for name, topic, count in [("cdr_test", "/test_topic", 3), ("talker", "/topic", 10)]:
        info = log_info(DATA_ROSBAG / name)
        counts = {c["name"]: c["messages"] for c in info["channels"]}
        assert counts[topic] == count  # topics_with_message_count in metadata.yaml


def test_bag_with_a_missing_split(tmp_path):
    d = _bag(tmp_path)
    (d / "bag_1.mcap").unlink()
    with pytest.raises(LogError, match="lists 'bag_1.mcap', which the bag directory does not hold"):
        read_log(d, ["force=/a.v"])


def test_cut_off_last_split_is_recovered(tmp_path):
    d = _bag(tmp_path)
    data = (d / "bag_1.mcap").read_bytes()
    (d / "bag_1.mcap").write_bytes(data[: len(data) // 2])
    log = read_log(d, ["force=/a.v"])
    assert log.columns["force"].tolist()[:2] == [0.0, 1.0]
    (notice,) = [n for n in log.notices if "cut off" in n.message]
    assert notice.kind == RECORDING and notice.source == str(d)


def test_a_directory_that_is_not_a_bag(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(LogError, match="is a directory, expected a log file"):
        read_log(tmp_path / "empty")


def test_bad_field_name_lists_the_fields():
    with pytest.raises(LogError, match=r"no numeric field 'int33_value' .*fields: bool_value, byte_value"):
        read_log(DATA_ROSBAG / "cdr_test" / "cdr_test_0.mcap", ["force=/test_topic.int33_value"])


def test_bad_field_name_lists_the_fields_json(tmp_path):
    p = tmp_path / "j.mcap"
    _split(p, [McapChannelSpec("/s", "json")], [(0, 1, 1, b'{"a":{"x":1},"b":2}'), (0, 2, 2, b'{"a":{"x":3},"b":4}')])
    with pytest.raises(LogError, match=r"no numeric field 'a.y' .*its fields: a\.x, b$"):
        read_log(p, ["force=/s.a.y"])


def test_log_notices_print_as_one_line_each_in_order(capsys):
    @reports_errors
    def command():
        warn_notices(
            [
                LogNotice(RECORDING, "x.mcap: the recording is cut off (no footer)", "x.mcap"),
                LogNotice("unit", "y.csv: channel 'position': median |position| 300 m looks like mm", "y.csv"),
            ]
        )
        return 0

    assert command() == 0
    err = capsys.readouterr().err
    assert err == (
        "warning: x.mcap: the recording is cut off (no footer)\n"
        "warning: y.csv: channel 'position': median |position| 300 m looks like mm\n"
    )


def test_an_error_prints_the_notices_of_its_log_first(capsys):
    @reports_errors
    def command():
        err = LogError("y.csv: no validation level can run")
        err.notices = (LogNotice("unit", "y.csv: channel 'position': median |position| 300 m looks like mm", "y.csv"),)
        raise err

    with pytest.raises(typer.Exit) as info:
        command()
    assert info.value.exit_code == 1
    assert capsys.readouterr().err == (
        "warning: y.csv: channel 'position': median |position| 300 m looks like mm\n"
        "error: y.csv: no validation level can run\n"
    )

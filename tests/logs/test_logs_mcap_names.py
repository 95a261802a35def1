"""Schema names one per definition, so that logs of different fields never share a name (which
Foxglove and PlotJuggler merge), and files written before, with the one name of old, still read."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lugretool.logs import read_log, scan_mcap, write_log
from lugretool.signals import SIGNALS

DATASETS = Path(__file__).resolve().parents[2] / "datasets"
NAMES = list(SIGNALS)[:22]


def _schema(path: Path) -> tuple[str, str]:
    scan = scan_mcap(path)
    (channel,) = scan.channels.values()
    return scan.schemas[channel.schema_id].name, channel.topic


def _write(path: Path, names: list[str], **options) -> Path:
    t = np.arange(4, dtype=np.int64) * 1_000_000
    return write_log({"time_ns": t, **{n: np.full(4, 0.5) for n in names}}, path, **options)


def test_each_definition_has_its_own_name_and_the_same_fields_the_same(tmp_path):
    f64 = _schema(_write(tmp_path / "a.mcap", NAMES))[0]
    again = _schema(_write(tmp_path / "b.mcap", NAMES))[0]
    f32 = _schema(_write(tmp_path / "c.mcap", NAMES, float_type="float32"))[0]
    fewer = _schema(_write(tmp_path / "d.mcap", NAMES[:14]))[0]
    as_json = _schema(_write(tmp_path / "e.mcap", NAMES, message_encoding="json"))[0]
    replayed = _schema(_write(tmp_path / "f.mcap", NAMES[:7], stem="ReplayResult"))[0]
    assert f64 == again
    assert len({f64, f32, fewer, as_json, replayed}) == 5
    assert f64.startswith("lugretool_msgs/msg/Sample") and len(f64) == len("lugretool_msgs/msg/Sample") + 8
    assert as_json.startswith("lugretool.Sample") and replayed.startswith("lugretool_msgs/msg/ReplayResult")


def test_topic_is_the_writers_and_read_back(tmp_path):
    path = _write(tmp_path / "r.mcap", ["position", "sigma0_hat"], topic="/lugretool/replay/paper")
    assert _schema(path)[1] == "/lugretool/replay/paper"
    np.testing.assert_array_equal(read_log(path)["position"], np.full(4, 0.5))


def test_shipped_logs_with_the_old_name_still_read():
    """The shipped datasets were written (JSON) with the one name of old: they still map themselves."""
    for name in ("tracking", "friction-sweep", "valve-test"):
        path = DATASETS / name / "log.mcap"
        assert _schema(path) == ("lugretool.Sample", "/lugretool/samples")
        assert "position" in read_log(path).columns

"""What ``logs info`` and ``logs convert`` say: units once, a bag's splits, a bag's
metadata.yaml pointing at the folder, the CSV sidecar written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool.cli import app
from lugretool.errors import LogError
from lugretool.logs import read_log, write_log

BAGS = Path(__file__).resolve().parents[1] / "data" / "rosbag2"
runner = CliRunner()


def test_info_gives_a_header_unit_once(tmp_path):
    path = write_log({"time_ns": np.arange(3) * 1_000_000, "position": np.zeros(3)}, tmp_path / "a.csv")
    text = runner.invoke(app, ["logs", "info", str(path)]).stdout
    assert "    time = time [s]\n" in text and "    position = position [m]\n" in text
    assert "[s] [s]" not in text and "[m] [m]" not in text


def test_info_on_a_bag_says_its_splits():
    text = runner.invoke(app, ["logs", "info", str(BAGS / "talker")]).stdout
    assert "  splits: 1 file (talker.mcap)\n" in text


def test_a_bags_metadata_yaml_points_at_its_folder():
    with pytest.raises(LogError, match=r"is the metadata of a rosbag2 bag; give the bag's folder, .*talker$"):
        read_log(BAGS / "talker" / "metadata.yaml")


def test_convert_names_the_sidecar_it_writes(tmp_path):
    src = write_log(
        {"time_ns": np.arange(3) * 1_000_000, "position": np.zeros(3)}, tmp_path / "a.mcap", {"plant": {"x": 1}}
    )
    result = runner.invoke(app, ["logs", "convert", str(src), str(tmp_path / "b.csv")])
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines() == [
        f"wrote {tmp_path / 'b.csv'}",
        f"wrote {tmp_path / 'b.params.toml'} (the log's parameters, read back with the CSV)",
    ]

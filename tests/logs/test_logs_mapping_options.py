"""--map and --unit as the command line gives them: bad usage exits 2, a repeated signal is an
error naming both, a unit alone applies to the channel of that name, and an unknown topic is
the error reported (not a signal missing because of it)."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool.cli import app
from lugretool.errors import LogError, UsageError
from lugretool.logs import mapping_from_options, read_log


@pytest.fixture(scope="module")
def ros_log(tmp_path_factory):
    """Three std_msgs/Float64 topics, 100 samples at 1 kHz: /position [m], /force [kN] and
    /reference [m]."""
    from mcap_ros2.writer import Writer

    path = tmp_path_factory.mktemp("ros") / "rig.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        scalar = writer.register_msgdef("std_msgs/msg/Float64", "float64 data\n")
        for i in range(100):
            t = 1_000_000 * i
            for topic, value in (("/position", 0.001 * i), ("/force", 0.5), ("/reference", 0.002 * i)):
                writer.write_message(topic, scalar, {"data": value}, log_time=t, publish_time=t)
        writer.finish()
    return path


def test_map_without_equals_is_bad_usage(ros_log):
    result = CliRunner().invoke(app, ["replay", str(ros_log), "--map", "position"])
    assert result.exit_code == 2
    assert "--map 'position' must look like name=channel" in result.stderr


def test_a_signal_mapped_twice_names_both():
    with pytest.raises(UsageError, match=r"--map position is given twice: 'position=/a.x' and 'position=/b.y'"):
        mapping_from_options(["position=/a.x", "position=/b.y"])
    with pytest.raises(UsageError, match=r"--unit force is given twice: 'force=N' and 'force=kN'"):
        mapping_from_options([], ["force=N", "force=kN"])


def test_a_channel_and_its_unit_by_map_are_not_a_repeat():
    """--map pressure_1=bar states a unit (the option's help says so), beside its channel."""
    entries = mapping_from_options(["pressure_1=/p1.data", "pressure_1=bar"])
    assert entries == ["pressure_1=/p1.data", "pressure_1=bar"]


def test_unit_of_an_unmapped_signal_applies_to_the_channel_of_its_name(ros_log):
    """/force holds 0.5 in kN: --unit force=kN alone maps /force.data and converts, 500 N."""
    log = read_log(ros_log, mapping_from_options(["position=/position.data"], ["force=kN"]))
    np.testing.assert_array_equal(log["force"], np.full(100, 500.0))
    assert log.channel_map["force"] == "/force.data" and log.units["force"] == "kN"


def test_unit_of_a_signal_the_log_has_no_channel_for_is_an_error(ros_log):
    with pytest.raises(LogError, match=r"a unit is given for pressure_1 \('bar'\), but no channel is mapped to it"):
        read_log(ros_log, mapping_from_options(["position=/position.data"], ["pressure_1=bar"]))


def test_an_unknown_topic_is_the_error_not_a_signal_missing_because_of_it(ros_log):
    """position_ref is required and not mapped, position is mapped to a typo: the typo is what
    the error names (it was "channel 'position_ref' is required")."""
    with pytest.raises(LogError, match=r"position is mapped to '/postion.data', but no channel \(topic\)"):
        read_log(ros_log, mapping_from_options(["position=/postion.data"]), required=("position", "position_ref"))

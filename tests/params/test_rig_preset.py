"""The rig-like preset sobczyk2016-rig: the preset's bench with the valve spool and sensors of
the paper's rig class (issue 26, item 7), every changed value with its reason as its source."""

from __future__ import annotations

import dataclasses

import pytest

from lugretool.params.presets import get, sources
from lugretool.params.records import flatten

#: the values of the research note's rig.toml (each changed line), by hand
RIG = {
    "valve.spool_frequency": 100.0,  # [Hz]
    "valve.spool_damping": 0.7,
    "valve.spool_rate_limit": 200.0,  # [1/s]
    "sensors.position_noise": 1e-4,  # [m]
    "sensors.position_resolution": 3.0517578125e-05,  # [m] 1/32768
    "sensors.pressure_noise": 1000.0,  # [Pa]
    "sensors.cutoff_frequency": 40.0,  # [Hz]
    "sensors.pressure_resolution": 488.28125,  # [Pa] 1e6/2048
    "sensors.loop_delay": 1,
}


def test_rig_changes_only_the_spool_and_the_sensors():
    base = {key: value for key, value, _ in flatten(get("sobczyk2016"))}
    rig = {key: value for key, value, _ in flatten(get("sobczyk2016-rig"))}
    changed = {key for key in base if base[key] != rig[key]}
    # the preset's damping is already 0.7: the only value of the list it does not change
    assert changed == set(RIG) - {"valve.spool_damping"}
    for key, value in RIG.items():
        assert rig[key] == value, key
    rig_setup = get("sobczyk2016-rig")
    assert rig_setup.controller == get("sobczyk2016").controller
    assert (
        dataclasses.replace(
            rig_setup.plant, valve=get("sobczyk2016").plant.valve, sensors=get("sobczyk2016").plant.sensors
        )
        == get("sobczyk2016").plant
    )


def test_every_rig_value_says_why():
    base, rig = sources("sobczyk2016"), sources("sobczyk2016-rig")
    assert set(base) == set(rig)
    for key in rig:
        if key in RIG:
            assert rig[key].startswith("rig-like: ") and len(rig[key]) > 30, key
        else:
            assert rig[key] == base[key] and rig[key] in ("paper", "assumed"), key
    assert "MPYE-5" in rig["valve.spool_frequency"] and "16-bit" in rig["sensors.position_resolution"]


@pytest.mark.parametrize("name", ["sobczyk2016", "sobczyk2016-rig"])
def test_params_show_prints_the_sources(name):
    from lugretool.params.show import describe_parameters

    text = describe_parameters(preset_name=name)
    line = next(row for row in text.splitlines() if row.startswith("valve.spool_frequency"))
    assert line.endswith("rig-like: " + sources("sobczyk2016-rig")["valve.spool_frequency"][10:]) == (
        name != "sobczyk2016"
    )

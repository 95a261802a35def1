"""Force-driven plant files and position-controller files: round trips and refusals."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from lugretool.errors import ParameterError
from lugretool.params import load_setup
from lugretool.params.axis import (
    ForcePlant,
    Identification,
    Mechanics,
    PositionController,
    StaticFriction,
    force_plant_to_toml,
    is_force_plant_file,
    is_position_controller_file,
    load_force_plant,
    load_position_controller,
    save_force_plant,
)

SYMMETRIC = ForcePlant(
    Mechanics(95.1059, -3.16481),
    StaticFriction(coulomb_friction=20.3935, static_friction=20.3935, sigma2=203.5),
    Identification("idim", 100.0016, 4, 50, 10, 4.0834),
)
ASYMMETRIC = ForcePlant(
    Mechanics(95.154),
    StaticFriction(
        coulomb_friction=20.144,
        static_friction=20.144,
        sigma2=166.71,
        coulomb_friction_negative=20.628,
        static_friction_negative=20.628,
        sigma2_negative=240.42,
    ),
)


@pytest.mark.parametrize("plant", [SYMMETRIC, ASYMMETRIC], ids=["symmetric", "asymmetric"])
def test_a_force_driven_plant_file_round_trips_without_pneumatic_groups(plant, tmp_path):
    path = save_force_plant(plant, tmp_path / "axis.toml", header="test axis")
    assert is_force_plant_file(path)
    assert load_force_plant(path) == plant  # floats are written with repr: exact
    groups = set(tomllib.loads(path.read_text()))
    assert groups == (
        {"drive", "mechanics", "friction", "identification"}
        - ({"identification"} if plant.identification is None else set())
    )
    keys = {key for table in tomllib.loads(path.read_text()).values() for key in table}
    for pneumatic in ("area", "sigma0", "sigma1", "stribeck_velocity", "kv", "supply_pressure"):
        assert pneumatic not in keys  # Fs = Fc: no Stribeck velocity; no bristles, no cylinder
    assert ASYMMETRIC.friction.asymmetric and not SYMMETRIC.friction.asymmetric
    assert ASYMMETRIC.friction.negative == (20.628, 20.628, 240.42)
    assert SYMMETRIC.friction.negative == SYMMETRIC.friction.positive == (20.3935, 20.3935, 203.5)


def test_a_force_driven_plant_file_refuses_pneumatic_groups_and_a_missing_stribeck_velocity(tmp_path):
    text = force_plant_to_toml(SYMMETRIC)
    bad = tmp_path / "bad.toml"
    bad.write_text(text + "\n[cylinder]\narea = 1e-4\n")
    with pytest.raises(ParameterError, match=r"bad.toml: a force-driven plant has no \[cylinder\] group"):
        load_force_plant(bad)
    peak = tmp_path / "peak.toml"
    peak.write_text(text.replace("static_friction = 20.3935", "static_friction = 25.0"))
    with pytest.raises(ParameterError, match="stribeck_velocity is missing"):
        load_force_plant(peak)
    # a pneumatic loader given a force-driven file names the group it does not know
    good = save_force_plant(SYMMETRIC, tmp_path / "good.toml")
    with pytest.raises(ParameterError, match=r"unknown group \[drive\]"):
        load_setup(good)


def test_the_emps_controller_file_holds_the_rig_gains_and_is_checked():
    """datasets/emps/controller.toml: kp, kv and gtau as DATA_EMPS.mat stores them, the 10 V of
    Simulation_EMPS.m and the FIR of section 2.2 (Janot, Gautier, Brunot 2019)."""
    path = Path(__file__).resolve().parents[2] / "datasets" / "emps" / "controller.toml"
    assert is_position_controller_file(path)
    data = scipy.io.loadmat(Path(__file__).resolve().parents[1] / "data" / "emps" / "DATA_EMPS.mat")
    stored = {k: float(np.asarray(data[k]).ravel()[0]) for k in ("kp", "kv", "gtau")}
    expected = PositionController(
        "position_pd", stored["kp"], stored["kv"], stored["gtau"], 10.0, 1e-3, (0.5, 0.5), loop_delay=1
    )
    assert load_position_controller(path) == expected
    with pytest.raises(ParameterError, match="velocity_filter .* sum to 1"):
        PositionController("position_pd", 1.0, 1.0, 1.0, 10.0, 1e-3, (0.5, 0.6))
    with pytest.raises(ParameterError, match="command_limit"):
        PositionController("position_pd", 1.0, 1.0, 1.0, math.nan, 1e-3)

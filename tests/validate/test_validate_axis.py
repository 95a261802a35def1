"""The EMPS chain: a force-driven plant identified from the estimation set, then validated on it
at the inverse level and in closed loop with the rig's own position controller.

Published figures: A. Janot, M. Gautier, M. Brunot, "Data set and reference models of EMPS",
Workshop on Nonlinear System Identification Benchmarks, 2019 (EMPS_Description.pdf):

- section 3.4, IDIM-LS on DATA_EMPS: relative error 4.0834 % (symmetric, with offset) and
  3.1117 % (separate directions, no offset);
- section 3.5, the identified model simulated in its loop (Simulation_EMPS.m): force relative
  error 5.848 %, position 0.013752 % (on Simulink's own time grid; the same model on the log's
  1 ms grid gives 0.0016 %, hence the bound of 0.05 %).

The log is ``datasets/emps/log.parquet`` (DATA_EMPS.mat, see its README), the controller
``datasets/emps/controller.toml``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from lugretool.commands.validate import validate_command
from lugretool.identify.friction import identify_friction
from lugretool.identify.options import IdimOptions
from lugretool.logs import read_log
from lugretool.params.axis import load_force_plant, load_position_controller
from lugretool.validate.axis import validate_axis

EMPS = Path(__file__).resolve().parents[2] / "datasets" / "emps"
LOG, CONTROLLER = EMPS / "log.parquet", EMPS / "controller.toml"


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    """identify friction --method idim --drive force --offset on the estimation set."""
    out = tmp_path_factory.mktemp("emps") / "emps.toml"
    result = identify_friction([LOG], method="idim", drive="force", options=IdimOptions(offset=True), out=out)
    return result, out


@pytest.fixture(scope="module")
def log():
    return read_log(LOG)


def test_inverse_level_reproduces_identify_relative_error(identified, log):
    result, out = identified
    plant = load_force_plant(out)
    assert plant.identification is not None and plant.identification.decimation == 10
    scores = validate_axis(log, plant, levels=("inverse",)).levels["inverse"].scores["force"]
    # the same model on the same derivatives, decimated as the fit decimated: identify's number
    assert scores.relative_error == pytest.approx(result.fit.relative_error, rel=1e-9)
    assert scores.relative_error == pytest.approx(4.0834, abs=0.005)  # EMPS description, section 3.4


def test_asymmetric_fit_writes_both_directions_and_validates_to_its_error(log, tmp_path):
    out = tmp_path / "asym.toml"
    result = identify_friction([LOG], method="idim", drive="force", options=IdimOptions(asymmetric=True), out=out)
    plant = load_force_plant(out)
    assert plant.friction.asymmetric and plant.mechanics.force_offset == 0.0
    assert plant.friction.sigma2 == pytest.approx(166.71, rel=0.01)  # Fv+, published
    assert plant.friction.negative[2] == pytest.approx(240.42, rel=0.01)  # Fv-, published
    error = validate_axis(log, plant, levels=("inverse",)).levels["inverse"].scores["force"].relative_error
    assert error == pytest.approx(result.fit.relative_error, rel=1e-9)
    assert error == pytest.approx(3.1117, abs=0.005)  # EMPS description, separate directions


def test_closed_loop_reproduces_the_published_simulation_errors(identified, log):
    plant = load_force_plant(identified[1])
    controller = load_position_controller(CONTROLLER)
    level = validate_axis(log, plant, controller, levels=("closed_loop",)).levels["closed_loop"]
    # EMPS description, section 3.5: force 5.848 %; our RK4 (10 steps per period) on the log's
    # grid gives 5.848-5.855 % for the published and the lugretool-identified values
    assert level.scores["force"].relative_error == pytest.approx(5.848, abs=0.05)
    assert level.scores["position"].relative_error <= 0.05  # published 0.013752 %
    # the tracking error has an RMSE only (its mean is about zero)
    tracking = level.scores["tracking_error"]
    assert tracking.rmse > 0 and math.isnan(tracking.fit_percent) and math.isnan(tracking.relative_error)
    # the unit loop delay of the published model is active: without it the same re-simulation
    # gives 4.57 % (our exact piecewise solution of that loop, not a published figure)
    undelayed = dataclasses.replace(controller, loop_delay=0)
    level = validate_axis(log, plant, undelayed, levels=("closed_loop",)).levels["closed_loop"]
    assert level.scores["force"].relative_error == pytest.approx(4.570, abs=0.05)


def test_validate_command_names_the_controller_and_writes_the_report(identified, tmp_path):
    outcome = validate_command([LOG], plant_file=identified[1], controller_file=CONTROLLER, out=tmp_path / "v")
    assert outcome.sources[0].endswith("(force-driven)")
    assert outcome.sources[1].startswith(f"controller: {CONTROLLER}, linear position law (kp 160.18 1/s")
    data = json.loads((tmp_path / "v" / "validation.json").read_text())
    assert any(line.startswith("controller: ") for line in data["sources"])
    rows = {(r["level"], r["channel"]): r for r in data["channels"]}
    assert rows[("inverse", "force")]["relative_error"] == pytest.approx(4.0834, abs=0.005)
    assert rows[("closed_loop", "tracking_error")]["fit_percent"] is None  # no fit % where the mean is ~0
    # without a controller a force-driven plant has no closed loop, and says why
    alone = validate_command([LOG], plant_file=identified[1])
    level = next(iter(alone.results.values())).levels["closed_loop"]
    assert not level.ran and "position controller" in level.skipped

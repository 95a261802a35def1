"""Fits refuse to guess, and plant files compose.

- A parameter the data do not determine (95 % interval NaN, containing 0 or wider than the
  value; condition number above CONDITION_LIMIT; R^2 below R2_LIMIT_REGRESSION) is not written: the
  command exits 1 naming it, why, and what data would determine it; ``--keep-undetermined``
  writes the rest with the base values of those.
- A channel the reader judges to be in another unit is an error unless its unit is stated.
- Base precedence: ``--plant``, then the log's own parameters, then the preset; a friction step
  followed by a valve step into the same file keeps both marked identified.

The sweep at 0.02 and 0.2 m/s is the case of the issue: two speeds for four map parameters
gave a condition number of about 1e13 (Fc = 5.8e-7 N with a NaN interval before this check)
while the +-v plateaus counted as four speeds; counted as two (within 5 %), the Stribeck hump
(Fs, vs) is held at the base and only Fc and sigma2 are fitted.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from lugretool.cli.identify import identify_app
from lugretool.commands.simulate import simulate_command
from lugretool.errors import LogError, UsageError
from lugretool.identify.determinacy import CONDITION_LIMIT, R2_LIMIT_REGRESSION, interval_reason
from lugretool.identify.friction import identify_friction
from lugretool.identify.results import Estimate, FitResult, judged
from lugretool.params import load_setup, preset

DATASETS = Path(__file__).resolve().parents[2] / "datasets"
SWEEP = DATASETS / "friction-sweep" / "log.mcap"
VALVE = DATASETS / "valve-test" / "log.mcap"
TRUTH = preset("sobczyk2016").plant

app = typer.Typer()
app.add_typer(identify_app, name="identify")


@pytest.fixture(scope="module")
def two_speeds(tmp_path_factory):
    out = tmp_path_factory.mktemp("two") / "sim"
    simulate_command(out, scenario="friction-sweep", speeds="0.02,0.2", seed=4)
    return out / "log.mcap"


# ------------------------------------------------------------------------------ refusals


def test_ill_conditioned_fit_exits_1_naming_the_parameters(two_speeds, tmp_path):
    out = tmp_path / "p.toml"
    report = tmp_path / "report"
    res = CliRunner().invoke(app, ["identify", "friction", str(two_speeds), "--out", str(out), "--report", str(report)])
    assert res.exit_code == 1, res.output
    assert "static_friction" in res.output and "stribeck_velocity" in res.output
    assert "only 2 distinct plateau speeds" in res.output
    assert "add plateaus between 0.5 vs and 3 vs" in res.output
    assert "--keep-undetermined" in res.output and "Traceback" not in res.output
    assert not out.exists()
    # the report, which says why, is written
    assert f"report in {report}" in res.output
    assert "why not / what data would" in (report / "report.md").read_text()


def test_keep_undetermined_writes_the_rest_with_the_base_values(two_speeds, tmp_path):
    out = tmp_path / "p.toml"
    res = CliRunner().invoke(app, ["identify", "friction", str(two_speeds), "--out", str(out), "--keep-undetermined"])
    assert res.exit_code == 0, res.output
    assert "kept the base value" in res.output
    written = load_setup(out).plant.friction
    # the hump undetermined: the log's own (the bench's) values of Fs and vs are written; Fc and
    # sigma2 come from the two speeds (within 0.5 % of the truth 64.3 N and 89.9 N s/m)
    assert written.static_friction == TRUTH.friction.static_friction
    assert written.stribeck_velocity == TRUTH.friction.stribeck_velocity
    assert written.coulomb_friction == pytest.approx(TRUTH.friction.coulomb_friction, rel=5e-3)
    assert written.sigma2 == pytest.approx(TRUTH.friction.sigma2, rel=5e-3)
    text = out.read_text()
    assert "Not determined by the data (base value kept): static_friction, stribeck_velocity" in text


def _fit(estimates, r2=0.99, cond=10.0):
    return FitResult(
        friction=TRUTH.friction, estimates=tuple(estimates), r_squared=r2, rms_residual=0.1, condition_number=cond
    )


def test_interval_rules_by_hand():
    e = Estimate("sigma2", 90.0, "N s/m", 1.0, (88.0, 92.0))
    assert interval_reason(e.value, e.ci95) is None
    assert "contains 0" in interval_reason(e.value, (-1.0, 181.0), e.unit)
    assert "wider than the value" in interval_reason(e.value, (10.0, 110.0))
    assert "NaN" in interval_reason(e.value, (math.nan, math.nan))
    names = ("sigma2",)
    assert judged(_fit([e]), names, {})[0].identified
    low = judged(_fit([e], r2=R2_LIMIT_REGRESSION - 0.01), names, {"sigma2": "hint"})[0]
    assert not low.identified and f"below the limit {R2_LIMIT_REGRESSION:g}" in low.reason and low.hint == "hint"
    bad = judged(_fit([e], cond=2 * CONDITION_LIMIT), names, {})[0]
    assert not bad.identified and "condition number" in bad.reason
    # the offset is no model parameter: not judged
    off = Estimate("offset", 0.01, "N", 1.0, (-2.0, 2.0))
    assert judged(_fit([off]), names, {})[0].identified


def test_channel_in_a_guessed_unit_is_an_error_unless_stated(tmp_path):
    t = np.arange(0.0, 3.0, 1e-3)
    y = 300.0 + 100.0 * np.sin(2 * np.pi * 0.5 * t)  # mm, under a header without a unit
    csv = tmp_path / "mm.csv"
    np.savetxt(
        csv,
        np.column_stack([t, y, 3e5 + 0 * t, 2e5 + 0 * t]),
        delimiter=",",
        header="time,position,pressure_1,pressure_2",
        comments="",
    )
    with pytest.raises(LogError, match=r"looks like mm.*will not guess"):
        identify_friction([csv], out=tmp_path / "p.toml")
    res = CliRunner().invoke(app, ["identify", "friction", str(csv), "--out", str(tmp_path / "p.toml")])
    assert res.exit_code == 1 and "--unit position=mm" in res.output
    # with the unit stated, the reader converts and the identification goes on (and finds
    # what this record lacks: plateaus in steady motion)
    res = CliRunner().invoke(
        app, ["identify", "friction", str(csv), "--unit", "position=mm", "--out", str(tmp_path / "p.toml")]
    )
    assert "looks like mm" not in res.output
    assert not (tmp_path / "p.toml").exists()


def test_options_name_flags_and_library_names_parameters(tmp_path):
    res = CliRunner().invoke(app, ["identify", "friction", str(SWEEP), "--mass", "-1", "--out", str(tmp_path / "p")])
    assert res.exit_code == 2 and "--mass -1 kg must be a positive number" in res.output
    with pytest.raises(UsageError, match=r"^mass -1 kg must be a positive number"):
        identify_friction([SWEEP], mass=-1.0)


# ------------------------------------------------------------------------------ composition


def test_friction_then_valve_keeps_both_marked_identified(tmp_path):
    plant = tmp_path / "plant.toml"
    runner = CliRunner()
    res = runner.invoke(app, ["identify", "friction", str(SWEEP), "--out", str(plant)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["identify", "valve", str(VALVE), "--plant", str(plant), "--out", str(plant)])
    assert res.exit_code == 0, res.output
    # one terminal line says which base; a note (not a warning) says where the log's own
    # parameters differ from it: the identified friction
    assert "base: plant file plant.toml" in res.output
    assert (
        "note: the base is the plant file plant.toml; where it differs from the parameters stored in log.mcap "
        "(friction.sigma2, friction.coulomb_friction, friction.static_friction, friction.stribeck_velocity and "
        "1 more), its values are used"
    ) in res.stderr
    assert "warning: the base" not in res.output
    text = plant.read_text()
    lines = {line.split(" = ")[0]: line for line in text.splitlines() if " = " in line}
    assert "(identified, plateau, 95 % CI" in lines["coulomb_friction"]
    assert "(identified, plateau, 95 % CI" in lines["stribeck_velocity"]
    assert "(identified, valve, qmax 95 % CI" in lines["max_flow"] and "from log.mcap)" in lines["max_flow"]
    assert "From the base: Identified: coulomb_friction, static_friction, stribeck_velocity, sigma2" in text
    assert "Base (every other value): plant file plant.toml." in text
    written = load_setup(plant)
    assert written.plant.friction.coulomb_friction == pytest.approx(64.28, rel=5e-3)
    assert written.plant.valve.fill_1.max_flow == pytest.approx(6.874e-3, rel=5e-3)


def test_plant_file_is_the_base_before_the_log_parameters(tmp_path):
    other = dataclasses.replace(TRUTH.cylinder, moving_mass=5.0)
    base = tmp_path / "base.toml"
    from lugretool.params import PLANT_GROUPS, save_setup

    save_setup(preset("sobczyk2016").replace(plant=dataclasses.replace(TRUTH, cylinder=other)), base, PLANT_GROUPS)
    r = identify_friction([SWEEP], plant=base, out=tmp_path / "p.toml", keep_undetermined=True)
    assert r.mass == 5.0 and r.base == "plant file base.toml"
    assert load_setup(tmp_path / "p.toml").plant.cylinder.moving_mass == 5.0


def test_geometry_from_the_preset_is_said(tmp_path):
    z = DATASETS / "zillen-oring"
    r = identify_friction([z / "O-ring257_1bar.csv"], z / "mapping.toml", method="levels", out=tmp_path / "z.toml")
    # one quantity: "the piston area comes from" (it read "come from")
    assert any("the piston area comes from the preset sobczyk2016" in w for w in r.warnings)
    r = identify_friction(
        [z / "O-ring257_1bar.csv"],
        z / "mapping.toml",
        method="levels",
        area=math.pi * (25.7e-3 / 2) ** 2,
        mass=0.2,
        out=tmp_path / "z.toml",
    )
    assert not any("from the preset sobczyk2016 (M =" in w for w in r.warnings)
    written = load_setup(tmp_path / "z.toml").plant.cylinder
    assert (written.area, written.moving_mass) == (math.pi * (25.7e-3 / 2) ** 2, 0.2)


def test_wrong_drive_sign_suggests_force_plus_pneumatic(tmp_path):
    # Zillen's bench: the load cell measures friction + p A; the force alone is not a friction
    z = DATASETS / "zillen-oring"
    args = ["identify", "friction", str(z / "O-ring257_7bar.csv"), "--mapping", str(z / "mapping.toml")]
    args += ["--method", "idim", "--mass", "0.1", "--area", repr(math.pi * (25.7e-3 / 2) ** 2)]
    res = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "z.toml")])
    assert res.exit_code == 1
    assert "not a friction" in res.output and "try --drive force+pneumatic" in res.output
    res = CliRunner().invoke(app, [*args, "--drive", "force+pneumatic", "--offset", "--out", str(tmp_path / "z.toml")])
    assert res.exit_code == 0, res.output


def test_a_plant_file_equal_to_the_logs_parameters_gets_no_note(tmp_path):
    """The plant file holds exactly what the log carries: nothing to say about the choice."""
    from lugretool.logs import read_log
    from lugretool.params import checked_log_parameters, preset, save_setup, setup_from_dict

    base = preset("sobczyk2016")
    own = {k: v for k, v in checked_log_parameters(read_log(VALVE), base).items() if k != "run"}
    save_setup(setup_from_dict(own, base, "log"), tmp_path / "same.toml")
    res = CliRunner().invoke(
        app,
        ["identify", "valve", str(VALVE), "--plant", str(tmp_path / "same.toml"), "--out", str(tmp_path / "p.toml")],
    )
    assert res.exit_code == 0, res.output
    assert "base: plant file same.toml" in res.output and "the base is the plant file" not in res.output

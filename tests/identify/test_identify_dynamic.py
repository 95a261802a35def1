"""The presliding scenario, identify dynamic (sigma0, sigma1) and identify greybox.

Acceptance numbers are those of the dynamic-friction issue: from a presliding log of the
simulated bench (noise on, default sensors) sigma0 within 5 % and sigma1 within 20 % of the
truth with 95 % intervals that contain it, on three seeds and on a bench whose truth is not the
preset's; greybox recovers a valve process's qmax within 3 % and sigma0 within 10 % from a
60 s tracking log, started 30 % off; logs without pre-sliding content are "not determined".
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from lugretool.cli import app
from lugretool.commands.simulate import simulate_command
from lugretool.control import plant_vector
from lugretool.errors import IdentificationError, UsageError
from lugretool.identify import determinacy
from lugretool.identify.dynamic import identify_dynamic
from lugretool.identify.greybox import identify_greybox, resolve_names, with_values
from lugretool.logs import read_log
from lugretool.params import PLANT_GROUPS, load_setup, preset, save_setup
from lugretool.params.presets import with_gain_set
from lugretool.sim import scenarios
from lugretool.sim.kernel import PRESSURE_LOOP, VELOCITY_PI
from lugretool.sim.mechanics import pressure_driven_motion
from lugretool.sim.protocol import run_scenario

DATASETS = Path(__file__).resolve().parents[2] / "datasets"


def bench(sigma0: float = 5e4, sigma1: float = 150.0):
    setup = preset("sobczyk2016")
    friction = dataclasses.replace(setup.plant.friction, sigma0=sigma0, sigma1=sigma1)
    return setup.replace(plant=dataclasses.replace(setup.plant, friction=friction))


def presliding_log(directory: Path, setup, seed: int) -> Path:
    program = scenarios.presliding(setup.plant.friction.static_friction, setup.plant.cylinder.area)
    run_scenario(setup, program, directory, seed=seed)
    return directory / "log.mcap"


# ------------------------------------------------------------------------------ scenario


def test_presliding_programme():
    setup = preset("sobczyk2016")
    fs, area = setup.plant.friction.static_friction, setup.plant.cylinder.area
    program = scenarios.presliding(fs, area)
    assert program.kind == PRESSURE_LOOP
    force = program.references[:, 0] * area
    # peaks: +-0.9 Fs below break-away, +-1.1 Fs through it (the defaults)
    assert force.max() == pytest.approx(1.1 * fs, rel=1e-9)
    assert force.min() == pytest.approx(-1.1 * fs, rel=1e-9)
    # ramps of Fs per 0.5 s: the slope column is +-2 Fs/s (or 0 on holds), and it is the force's slope
    slopes = np.unique(np.round(program.references[:, 1] * area / fs, 6))
    assert set(slopes) <= {-2.0, 0.0, 2.0}
    np.testing.assert_allclose(np.diff(force) / 1e-3, program.references[1:, 1] * area, atol=1e-6 * fs)
    with pytest.raises(UsageError):
        scenarios.presliding(fs, area, levels=(0.5, 1.2))


def test_presliding_log_holds_presliding_displacement_and_breakaway(tmp_path):
    setup = preset("sobczyk2016")
    summary = simulate_command(tmp_path, scenario="presliding", noise=False)
    result = summary.result
    fs, sigma0, area = setup.plant.friction.static_friction, setup.plant.friction.sigma0, setup.plant.cylinder.area
    force = area * (result["true_pressure_1"] - result["true_pressure_2"])
    reference = result["differential_pressure_ref"] * area
    # the loop makes A (p1 - p2) follow the programme within a newton
    assert np.sqrt(np.mean((force - reference) ** 2)) < 0.5
    # before the first break-away ramp (the three levels, three cycles each, 0.5 s per Fs, after
    # a 0.5 s hold), the bristles stay within Fs/sigma0 = 1.5 mm and the piston within 2 Fs/sigma0
    stuck = result.time < 0.5 + 3 * 4 * (0.3 + 0.6 + 0.9) * 0.5
    assert np.max(np.abs(result["true_z"][stuck])) < fs / sigma0
    assert np.ptp(result["true_position"][stuck]) < 2 * fs / sigma0 + 5e-3
    # the 1.1 Fs ramps break it away: it slides tens of millimetres
    assert np.ptp(result["true_position"]) > 0.01
    log = read_log(tmp_path / "log.mcap")
    assert log.parameters["run"]["scenario"] == "presliding"
    assert log.parameters["run"]["kind"] == PRESSURE_LOOP
    np.testing.assert_allclose(log["differential_pressure_ref"], result["differential_pressure_ref"])


def test_pressure_driven_motion_matches_solve_ivp():
    """The kernel against scipy's RK45 at rtol 1e-10 on the same piecewise-linear pressures,
    with the original LuGre model written out from docs/model.md, eqs. (1), (7)-(9)."""
    setup = preset("sobczyk2016")
    f, c = setup.plant.friction, setup.plant.cylinder
    period, n = 1e-3, 600
    t = np.arange(n) * period
    p1 = 4e5 + 1.2e5 * np.sin(2 * np.pi * 1.5 * t)
    p2 = np.full(n, 4e5)

    def rates(time, x):
        y, v, z = x
        dp = np.interp(time, t, p1) - np.interp(time, t, p2)
        g = f.coulomb_friction + (f.static_friction - f.coulomb_friction) * np.exp(-((v / f.stribeck_velocity) ** 2))
        zd = v - abs(v) * z / (g / f.sigma0)
        friction = f.sigma0 * z + f.sigma1 * zd + f.sigma2 * v
        return [v, (c.area * dp - friction) / c.moving_mass, zd]

    ref = solve_ivp(rates, (0, t[-1]), [0.5, 0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-13, max_step=period / 4)
    out = np.empty((3, n))
    pressure_driven_motion(plant_vector(setup.plant), period, 8, p1, p2, np.array([0.5, 0.0, 0.0]), out)
    # the force reaches 50 N, 0.67 Fs: a pre-sliding displacement of about 1 mm
    assert np.ptp(out[0]) > 5e-4
    np.testing.assert_allclose(out[0], ref.y[0], atol=2e-8)
    np.testing.assert_allclose(out[2], ref.y[2], atol=2e-8)


# ------------------------------------------------------------------------------ identify dynamic


@pytest.mark.parametrize(
    ("sigma0", "sigma1", "seed"),
    [(5e4, 150.0, 1), (5e4, 150.0, 2), (5e4, 150.0, 3), (3e4, 300.0, 0)],
    ids=["preset-seed1", "preset-seed2", "preset-seed3", "alt-truth"],
)
def test_dynamic_recovers_sigma0_and_sigma1(tmp_path, sigma0, sigma1, seed):
    log = presliding_log(tmp_path / "run", bench(sigma0, sigma1), seed)
    # the base plant (static map, mass, area) is the preset, whose sigma0 / sigma1 are 5e4 / 150
    base = tmp_path / "base.toml"
    save_setup(preset("sobczyk2016"), base, groups=PLANT_GROUPS, sources={"friction.coulomb_friction": "plateau fit"})
    out = tmp_path / "plant.toml"
    result = identify_dynamic([log], plant=base, out=out)
    s0, s1 = result.parameters
    assert s0.identified and s1.identified
    assert s0.value == pytest.approx(sigma0, rel=0.05)
    assert s1.value == pytest.approx(sigma1, rel=0.20)
    assert s0.ci95[0] <= sigma0 <= s0.ci95[1]
    assert s1.ci95[0] <= sigma1 <= s1.ci95[1]
    written = load_setup(out)
    assert written.plant.friction.sigma0 == s0.value
    assert written.plant.friction.coulomb_friction == 64.3  # the base's, unchanged
    text = out.read_text()
    assert "bristle stiffness (identified, dynamic, 95 % CI" in text
    assert "Coulomb friction Fc (plateau fit)" in text  # the base file's source is kept


def test_friction_sweep_is_not_determined(tmp_path):
    """The sweep's stops between plateaus load the bristles (the force swings through +-Fc while
    the piston sticks): sigma0 comes out (truth 5e4, the preset), but nothing there is fast enough
    to ring the bristles, so sigma1 is not determined."""
    sweep = DATASETS / "friction-sweep" / "log.mcap"
    with pytest.raises(IdentificationError, match="not determined: sigma1: its 95 % interval") as caught:
        identify_dynamic([sweep], out=tmp_path / "plant.toml")
    assert not (tmp_path / "plant.toml").exists()
    sigma0, sigma1 = caught.value.result.parameters
    assert sigma0.identified and sigma0.ci95[0] <= 5e4 <= sigma0.ci95[1]
    assert not sigma1.identified
    runner = CliRunner()
    res = runner.invoke(app, ["identify", "dynamic", str(sweep), "--out", str(tmp_path / "p.toml")])
    assert res.exit_code == 1
    assert "not determined" in res.output
    assert not (tmp_path / "p.toml").exists()
    # --keep-undetermined writes the priors and says so
    res = runner.invoke(
        app, ["identify", "dynamic", str(sweep), "--out", str(tmp_path / "p.toml"), "--keep-undetermined"]
    )
    assert res.exit_code == 0, res.output
    assert "not determined, prior kept" in res.output
    assert load_setup(tmp_path / "p.toml").plant.friction.sigma1 == 150.0
    assert "bristle damping (not determined by log.mcap: kept from the base)" in (tmp_path / "p.toml").read_text()


def test_constant_velocity_run_is_not_determined(tmp_path):
    setup = preset("sobczyk2016")
    n = 6000
    references = np.zeros((n, 4))
    references[:, 1] = 0.05
    references[:, 0] = 0.2 + 0.05 * np.arange(n) * 1e-3
    program = scenarios.Scenario("friction-sweep", np.arange(n) * 1e-3, references, VELOCITY_PI, 0.2, (550.0, 15000.0))
    run_scenario(setup, program, tmp_path, seed=0)
    with pytest.raises(IdentificationError, match="no pre-sliding content"):
        identify_dynamic([tmp_path / "log.mcap"])


def test_cli_dynamic_writes_plant_and_report(tmp_path):
    log = presliding_log(tmp_path / "run", preset("sobczyk2016"), 4)
    res = CliRunner().invoke(
        app,
        ["identify", "dynamic", str(log), "--out", str(tmp_path / "p.toml"), "--report", str(tmp_path / "rep")]
        + ["--figures", "png"],
    )
    assert res.exit_code == 0, res.output
    assert "sigma0 = " in res.output and "95 % CI" in res.output
    for name in ("report.html", "report.md", "dynamic.json", "dynamic_fit.png", "dynamic_trace.png"):
        assert (tmp_path / "rep" / name).stat().st_size > 0


def test_dynamic_needs_a_force(tmp_path):
    from lugretool.logs import write_log

    n = 100
    write_log({"time": np.arange(n) * 1e-3, "position": np.full(n, 0.5)}, tmp_path / "only.csv")
    with pytest.raises(Exception, match="needs the force on the piston"):
        identify_dynamic([tmp_path / "only.csv"])


# ------------------------------------------------------------------------------ determinacy


def test_undetermined_reason_rules():
    assert determinacy.undetermined_reason(5.0, (4.0, 6.0)) is None
    assert "NaN" in determinacy.undetermined_reason(5.0, (math.nan, math.nan))
    assert "contains 0" in determinacy.undetermined_reason(5.0, (-1.0, 11.0))
    assert "wider than the value" in determinacy.undetermined_reason(5.0, (0.5, 6.0))
    assert "condition number" in determinacy.undetermined_reason(5.0, (4.0, 6.0), condition_number=1e7)
    assert "condition number" in determinacy.undetermined_reason(5.0, (4.0, 6.0), condition_number=math.inf)
    assert "R^2" in determinacy.undetermined_reason(5.0, (4.0, 6.0), r_squared=0.5)
    assert "R^2" in determinacy.undetermined_reason(5.0, (4.0, 6.0), r_squared=math.nan)
    assert determinacy.undetermined_reason(5.0, (4.0, 6.0), condition_number=10.0, r_squared=0.99) is None
    # one limit per kind of fit: R^2 = 0.85 passes a regression (0.8), not a simulation fit (0.9)
    r2 = {"condition_number": 10.0, "r_squared": 0.85}
    assert determinacy.undetermined_reason(5.0, (4.0, 6.0), r2_limit=determinacy.R2_LIMIT_REGRESSION, **r2) is None
    assert "below the limit 0.9" in determinacy.undetermined_reason(5.0, (4.0, 6.0), **r2)
    # the whole fit is judged before the interval
    assert "condition number" in determinacy.undetermined_reason(5.0, (math.nan, math.nan), condition_number=1e7)


# ------------------------------------------------------------------------------ greybox


def test_resolve_names():
    setup = preset("sobczyk2016")
    assert resolve_names(setup, ["sigma0", "valve.fill_1.max_flow"]) == [
        ("friction.sigma0", "N/m"),
        ("valve.fill_1.max_flow", "kg/s"),
    ]
    with pytest.raises(UsageError, match="ambiguous"):
        resolve_names(setup, ["max_flow"])
    with pytest.raises(UsageError, match="no plant parameter"):
        resolve_names(setup, ["bogus"])
    with pytest.raises(UsageError, match="not a number"):
        resolve_names(setup, ["friction.model"])


def test_greybox_recovers_qmax_and_sigma0_from_a_tracking_log(tmp_path):
    truth = with_gain_set(preset("sobczyk2016"), 1)
    run_scenario(truth, scenarios.tracking(duration=60.0), tmp_path / "run", seed=1)
    start = with_values(truth, ["friction.sigma0", "valve.fill_1.max_flow"], [5e4 * 1.3, 7e-3 * 0.7])
    save_setup(start, tmp_path / "start.toml", groups=PLANT_GROUPS)
    out = tmp_path / "plant.toml"
    result = identify_greybox(
        [tmp_path / "run" / "log.mcap"],
        ["sigma0", "valve.fill_1.max_flow"],
        plant=tmp_path / "start.toml",
        out=out,
        keep_undetermined=True,
    )
    sigma0, qmax = result.parameters
    assert qmax.fitted == pytest.approx(7e-3, rel=0.03)
    assert sigma0.fitted == pytest.approx(5e4, rel=0.10)
    written = load_setup(out)
    assert written.plant.valve.fill_1.max_flow == qmax.value
    assert written.plant.valve.exhaust_1.max_flow == 7e-3  # not fitted: the base's
    assert "largest mass flow qmax (identified, greybox, 95 % CI" in out.read_text()


def test_cli_greybox_smoke(tmp_path):
    setup = with_gain_set(preset("sobczyk2016"), 1)
    run_scenario(setup, scenarios.tracking(duration=4.0), tmp_path / "run", seed=0)
    res = CliRunner().invoke(
        app,
        [
            "identify",
            "greybox",
            str(tmp_path / "run" / "log.mcap"),
            "--fit",
            "valve.exhaust_2.max_flow",
            "--out",
            str(tmp_path / "p.toml"),
            "--report",
            str(tmp_path / "rep"),
            "--keep-undetermined",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "valve.exhaust_2.max_flow = " in res.output
    assert (tmp_path / "rep" / "report.html").stat().st_size > 0
    res = CliRunner().invoke(
        app, ["identify", "greybox", str(tmp_path / "run" / "log.mcap"), "--fit", "max_flow", "--out", "x.toml"]
    )
    assert res.exit_code == 2
    assert "ambiguous" in res.output


def test_fit_holds_an_undetermined_parameter_and_refits_the_rest():
    from lugretool.identify.lsqfit import fit_determined

    rng = np.random.default_rng(3)
    x = np.linspace(1.0, 2.0, 400)
    data = 2.5 * x + 0.01 * rng.standard_normal(x.size)

    def residual(values):  # the second parameter does not enter the model at all
        return values[0] * x - data

    fit = fit_determined(residual, ["a", "b"], [2.0, 7.0], ["-", "-"], float(np.var(data)), starts=[[2.2, 5.0]])
    a, b = fit.parameters
    assert not b.identified and b.value == 7.0 and "NaN" in b.reason
    # a alone: linear least squares, slope within its interval (0.01 noise over 400 samples)
    assert a.identified
    assert a.ci95[0] <= 2.5 <= a.ci95[1]
    assert a.value == pytest.approx(np.dot(x, data) / np.dot(x, x), rel=1e-6)

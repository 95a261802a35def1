"""Friction identification: the plateau fit, inverse dynamics and Coulomb levels.

Where the numbers come from:

- bench truth: ``preset("sobczyk2016").plant.friction`` = the paper's static map (docs/model.md
  section 3): Fc 64.3 N, Fs 75 N, vs 0.02 m/s, sigma2 89.9 N s/m. The reference log
  ``datasets/friction-sweep/log.mcap`` is the simulated bench (LuGre, sensor noise) running the
  friction-sweep scenario; see its README.
- Zillen upstream values (friction = F - p A, A = pi (25.7e-3/2)^2, first 15 samples dropped,
  mean of the samples above and below the mean): 1 bar +5.813 N / -3.358 N, 7 bar +9.737 N /
  -5.526 N (github.com/EvaZillen/3D-printed-pneumatic-actuator, commit 6e0bcb46).
- inverse dynamics: the EMPS benchmark data (Janot, Gautier, Brunot) is not available offline;
  its published IDIM-LS model (M 95.1089 kg, Fv 203.5034 N s/m, Fc 20.3935 N, offset
  -3.1648 N) is used as the known truth of a synthetic axis instead.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from lugretool.errors import IdentificationError, UsageError
from lugretool.identify.friction import (
    IdimOptions,
    PlateauOptions,
    UndeterminedError,
    coulomb_levels,
    detect_plateaus,
    fit_inverse_dynamics,
    fit_static_friction,
    identify_friction,
    static_map,
)
from lugretool.logs import read_log
from lugretool.params import load_setup, preset, setup_from_dict
from lugretool.report.identifyreport import write_friction_report

DATASETS = Path(__file__).resolve().parents[2] / "datasets"
SWEEP = DATASETS / "friction-sweep" / "log.mcap"
VALVE = DATASETS / "valve-test" / "log.mcap"
ZILLEN = DATASETS / "zillen-oring"
ZILLEN_AREA = math.pi * (25.7e-3 / 2) ** 2
TRUTH = preset("sobczyk2016").plant.friction


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("friction") / "plant.toml"
    report = out.parent / "report"
    result = identify_friction([SWEEP], out=out)
    result.files += write_friction_report(result, report)
    return result


# ------------------------------------------------------------------------------ acceptance


def test_plateau_fit_recovers_the_bench_truth(sweep):
    f = sweep.friction
    assert f.coulomb_friction == pytest.approx(TRUTH.coulomb_friction, rel=0.02)
    assert f.static_friction == pytest.approx(TRUTH.static_friction, rel=0.02)
    assert f.sigma2 == pytest.approx(TRUTH.sigma2, rel=0.02)
    assert f.stribeck_velocity == pytest.approx(TRUTH.stribeck_velocity, rel=0.10)
    # what a static map does not contain stays the log's own (the bench's) value
    assert (f.sigma0, f.sigma1, f.kv, f.model) == (TRUTH.sigma0, TRUTH.sigma1, TRUTH.kv, TRUTH.model)
    assert all(e.identified for e in sweep.fit.estimates)
    assert sweep.fit.r_squared > 0.999
    assert math.isfinite(sweep.fit.condition_number)
    # 4 speeds x 2 directions (README), none at stick-slip speeds
    assert len(sweep.plateaus) == 8
    assert sweep.warnings == []


def test_confidence_intervals_bracket_the_estimates(sweep):
    for e in sweep.fit.estimates:
        lo, hi = e.ci95
        assert lo < e.value < hi
        assert e.std_error > 0


def test_written_plant_file_keeps_the_rest_of_the_log_parameters(sweep):
    text = sweep.out.read_text()
    assert "Identified: coulomb_friction, static_friction, stribeck_velocity, sigma2" in text
    assert "log.mcap" in text.splitlines()[1]
    assert "[controller]" not in text and "[simulation]" not in text
    written = load_setup(sweep.out)
    assert written.plant.friction == sweep.friction
    log = read_log(SWEEP)
    own = setup_from_dict({k: v for k, v in log.parameters.items() if k != "run"}, preset("sobczyk2016"), "log")
    assert written.plant.valve == own.plant.valve
    assert written.plant.cylinder == own.plant.cylinder
    assert written.plant.sensors == own.plant.sensors


def test_report_files(sweep):
    names = {p.name for p in sweep.files}
    assert names >= {"report.html", "report.md", "friction.json"}
    assert not any(n.endswith((".png", ".svg")) for n in names)  # static figures only with --figures
    md = (sweep.out.parent / "report" / "report.md").read_text()
    assert "95 % CI" in md and "Interactive figure in the HTML report: static friction map (Fig. 2)" in md
    # the friction map, its residuals and the velocity of the one log
    assert (sweep.out.parent / "report" / "report.html").read_text().count("data-figure=") == 3


def test_identified_plant_simulates(sweep, tmp_path):
    from lugretool.commands.simulate import simulate_command

    summary = simulate_command(tmp_path / "sim", scenario="friction-sweep", plant_file=sweep.out, duration=2.0)
    result = summary.result
    # the whole 2 s at the 1 ms control period, on the identified friction
    assert result.time[-1] == pytest.approx(2.0, abs=1.5e-3)
    assert np.all(np.isfinite(result["position"]))
    assert result.setup.plant.friction == sweep.friction


# ------------------------------------------------------------------------------ the fit itself


def _points(speeds, friction=TRUTH, offset=0.0, noise=0.0, seed=1):
    v = np.concatenate([np.asarray(speeds), -np.asarray(speeds)])
    f = (
        static_map(v, friction.coulomb_friction, friction.static_friction, friction.stribeck_velocity, friction.sigma2)
        + offset
    )
    return v, f + np.random.default_rng(seed).normal(0.0, noise, v.size)


def test_static_map_is_the_model_function():
    # hand value: v = vs gives Fc + (Fs - Fc)/e + sigma2 vs = 64.3 + 10.7/e + 1.798
    assert static_map(np.array([0.02]), 64.3, 75.0, 0.02, 89.9)[0] == pytest.approx(
        64.3 + 10.7 / math.e + 89.9 * 0.02, rel=1e-12
    )


def test_exact_points_give_the_truth_back():
    prior = dataclasses.replace(TRUTH, coulomb_friction=50.0, static_friction=90.0, stribeck_velocity=0.05, sigma2=20.0)
    v, f = _points([0.005, 0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 0.4])
    fit = fit_static_friction(v, f, prior=prior)
    assert fit.friction.coulomb_friction == pytest.approx(64.3, rel=1e-6)
    assert fit.friction.static_friction == pytest.approx(75.0, rel=1e-6)
    assert fit.friction.stribeck_velocity == pytest.approx(0.02, rel=1e-6)
    assert fit.friction.sigma2 == pytest.approx(89.9, rel=1e-6)
    assert fit.friction.sigma0 == prior.sigma0  # not in a static map: the prior's
    assert fit.r_squared == pytest.approx(1.0)


def test_separate_branches_and_offset():
    neg = dataclasses.replace(TRUTH, coulomb_friction=50.0, static_friction=60.0, sigma2=70.0)
    speeds = [0.005, 0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 0.4]
    vp, fp = _points(speeds)
    vn, fn = _points(speeds, neg)
    v = np.concatenate([vp[:8], vn[8:]])
    f = np.concatenate([fp[:8], fn[8:]])
    fit = fit_static_friction(v, f, prior=TRUTH, asymmetric=True)
    assert fit.estimate("coulomb_friction", "positive").value == pytest.approx(64.3, rel=1e-6)
    assert fit.estimate("coulomb_friction", "negative").value == pytest.approx(50.0, rel=1e-6)
    assert fit.estimate("sigma2", "negative").value == pytest.approx(70.0, rel=1e-6)
    assert fit.friction.coulomb_friction == pytest.approx(0.5 * (64.3 + 50.0), rel=1e-6)
    # a symmetric map plus a 3 N bias: the offset term takes the bias
    v, f = _points(speeds, offset=3.0)
    fit = fit_static_friction(v, f, prior=TRUTH, offset=True)
    assert fit.offset == pytest.approx(3.0, abs=1e-6)
    assert fit.friction.coulomb_friction == pytest.approx(64.3, rel=1e-6)
    with pytest.raises(UsageError, match="offset"):
        fit_static_friction(v, f, prior=TRUTH, offset=True, asymmetric=True)


def test_robust_loss_resists_an_outlier_plateau():
    v, f = _points([0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.1, 0.2, 0.3, 0.4], noise=0.05)
    f[3] += 15.0  # one plateau spoiled by a disturbance
    plain = fit_static_friction(v, f, prior=TRUTH)
    robust = fit_static_friction(v, f, prior=TRUTH, loss="soft_l1", f_scale=0.2)
    err = lambda fit: abs(fit.friction.static_friction - 75.0)  # noqa: E731
    assert err(robust) < err(plain)
    assert robust.friction.static_friction == pytest.approx(75.0, rel=0.02)


def test_no_slow_plateau_keeps_the_prior_stribeck_part():
    prior = dataclasses.replace(TRUTH, static_friction=80.0, stribeck_velocity=0.03)
    v, f = _points([0.1, 0.2, 0.3, 0.4])  # all above 2 vs: exp(-(0.1/0.02)^2) = 1e-11
    fit = fit_static_friction(v, f, prior=prior)
    assert fit.friction.stribeck_velocity == 0.03
    assert fit.friction.static_friction == 80.0
    assert not fit.estimate("stribeck_velocity").identified
    assert not fit.estimate("static_friction").identified
    assert any("cannot determine the Stribeck velocity" in w for w in fit.warnings)
    # Fc and sigma2 are still determined; the kept prior hump adds at most
    # (80 - 64.3) exp(-(0.1/0.03)^2) = 2.4e-4 N at the slowest plateau
    assert fit.friction.coulomb_friction == pytest.approx(64.3, abs=3e-4)
    assert fit.friction.sigma2 == pytest.approx(89.9, abs=3e-3)


def test_single_direction_and_single_speed_are_errors():
    v, f = _points([0.01, 0.05, 0.1])
    with pytest.raises(IdentificationError, match="positive direction"):
        fit_static_friction(v[:3], f[:3], prior=TRUTH)
    with pytest.raises(IdentificationError, match="distinct plateau speed"):
        fit_static_friction([0.1, -0.1], [70.0, -70.0], prior=TRUTH)


# ------------------------------------------------------------------------------ plateaus


def test_plateau_detection_on_a_staircase():
    # 1 kHz; 0 for 1 s, +0.05 m/s for 2 s, +0.1 for 2 s, 0 for 1 s, -0.05 for 2 s
    t = np.arange(8000) * 1e-3
    v = np.zeros_like(t)
    v[1000:3000], v[3000:5000], v[6000:8000] = 0.05, 0.1, -0.05
    spans = detect_plateaus(t, v, settle=0.3, min_duration=0.5)
    assert len(spans) == 3
    means = sorted(float(v[s:e].mean()) for s, e in spans)
    assert means == pytest.approx([-0.05, 0.05, 0.1])
    for s, e in spans:  # the settling time is dropped, and the steps are left out
        assert np.ptp(v[s:e]) == 0.0


def test_bad_input_errors(tmp_path):
    with pytest.raises(IdentificationError, match="no constant-velocity plateaus"):
        identify_friction([VALVE], out=tmp_path / "p.toml")
    segments = tmp_path / "segments.csv"
    segments.write_text("start,stop\n25.0,28.0\n")  # one plateau only: one direction
    with pytest.raises(IdentificationError, match="direction"):
        identify_friction([SWEEP], out=tmp_path / "p.toml", options=PlateauOptions(segments=segments))
    assert not (tmp_path / "p.toml").exists()
    with pytest.raises(UsageError, match="method"):
        identify_friction([SWEEP], method="magic", out=tmp_path / "p.toml")


def test_explicit_segments(tmp_path):
    # the friction-sweep scenario's plateaus at 0.2 and 0.35 m/s (its segments, settled part)
    segments = tmp_path / "segments.csv"
    segments.write_text("start [s],stop [s],log\n21.6,23.8,log.mcap\n25.6,27.8,0\n29.7,30.5,0\n32.3,33.2,0\n")
    # all above 2 vs: the plateaus cannot determine Fs and vs, so nothing is written ...
    with pytest.raises(UndeterminedError, match=r"static_friction, stribeck_velocity .*add plateaus between 0.5 vs"):
        identify_friction([SWEEP], out=tmp_path / "p.toml", options=PlateauOptions(segments=segments))
    assert not (tmp_path / "p.toml").exists()
    # ... unless asked to keep the base values of those: Coulomb and viscous from four plateaus
    r = identify_friction(
        [SWEEP], out=tmp_path / "p.toml", options=PlateauOptions(segments=segments), keep_undetermined=True
    )
    assert len(r.plateaus) == 4
    assert r.friction.stribeck_velocity == TRUTH.stribeck_velocity
    assert r.friction.coulomb_friction == pytest.approx(64.3, rel=0.02)
    assert any("Stribeck" in w for w in r.warnings)
    assert any(w.startswith("stribeck_velocity is not determined") and "kept the base value" in w for w in r.warnings)
    assert "Not determined by the data (base value kept): static_friction, stribeck_velocity" in r.out.read_text()


# ------------------------------------------------------------------------------ inverse dynamics

EMPS = {"mass": 95.1089, "viscous": 203.5034, "coulomb": 20.3935, "offset": -3.1648}


def test_inverse_dynamics_on_an_emps_like_axis():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 20.0, 1e-3)
    w = 2 * np.pi * np.array([0.2, 0.45, 0.9])
    amp = np.array([0.1, 0.03, 0.01])
    y = (amp[:, None] * np.sin(w[:, None] * t)).sum(0)
    v = (amp[:, None] * w[:, None] * np.cos(w[:, None] * t)).sum(0)
    a = (-amp[:, None] * w[:, None] ** 2 * np.sin(w[:, None] * t)).sum(0)
    drive = EMPS["mass"] * a + EMPS["viscous"] * v + EMPS["coulomb"] * np.sign(v) + EMPS["offset"]
    drive += rng.normal(0.0, 2.0, t.size)
    y_measured = np.round(y / 5e-8) * 5e-8  # the EMPS encoder step
    fit = fit_inverse_dynamics(t, y_measured, drive, prior=TRUTH, cutoff=10.0)
    assert fit.mass == pytest.approx(EMPS["mass"], rel=0.02)
    assert fit.friction.sigma2 == pytest.approx(EMPS["viscous"], rel=0.02)
    assert fit.friction.coulomb_friction == pytest.approx(EMPS["coulomb"], rel=0.02)
    assert fit.offset == pytest.approx(EMPS["offset"], abs=0.1)
    for e in fit.estimates:
        assert e.ci95[0] < e.value < e.ci95[1]
    assert fit.r_squared > 0.99
    # Fs and vs are not in this model: kept, and said so
    assert fit.friction.stribeck_velocity == TRUTH.stribeck_velocity
    assert any("Coulomb and viscous friction only" in w for w in fit.warnings)


def test_inverse_dynamics_on_zillen_agrees_with_the_levels(tmp_path):
    r = identify_friction(
        [ZILLEN / "O-ring257_1bar.csv"],
        ZILLEN / "mapping.toml",
        method="idim",
        drive="force+pneumatic",
        area=ZILLEN_AREA,
        mass=0.1,
        options=IdimOptions(offset=True),
        out=tmp_path / "z.toml",
    )
    # the levels are the whole friction at the test speed: Fc + Fv |v| at the median speed
    # (14 mm/s) is the mean of the upstream levels, (5.813 + 3.358) / 2 = 4.5855 N
    speed = float(np.median(np.abs(r.fit.velocity)))
    assert r.friction.coulomb_friction + r.friction.sigma2 * speed == pytest.approx(4.5855, rel=0.05)
    # and the offset takes the asymmetry (5.813 - 3.358) / 2 = 1.2275 N
    assert r.fit.offset == pytest.approx(1.2275, rel=0.10)
    # area and mass given for this identification are written to the plant file
    written = load_setup(r.out)
    assert (written.plant.cylinder.area, written.plant.cylinder.moving_mass) == (ZILLEN_AREA, 0.1)
    assert "Geometry: cylinder.moving_mass given" in r.out.read_text()


def test_inverse_dynamics_needs_both_directions():
    t = np.arange(0.0, 5.0, 1e-3)
    with pytest.raises(IdentificationError, match="one direction"):
        fit_inverse_dynamics(t, 0.05 * t, 10.0 + 0 * t, prior=TRUTH)


# ------------------------------------------------------------------------------ Zillen levels

UPSTREAM = {"O-ring257_1bar.csv": (5.813, -3.358), "O-ring257_7bar.csv": (9.737, -5.526)}


def test_coulomb_levels_match_upstream_on_the_raw_rows():
    for name, (up, down) in UPSTREAM.items():
        rows = np.loadtxt(ZILLEN / name)
        friction = rows[:, 6] - rows[:, 5] * 1e5 * ZILLEN_AREA
        lv = coulomb_levels(friction, drop=15)
        assert lv.positive == pytest.approx(up, abs=1e-3)
        assert lv.negative == pytest.approx(down, abs=1e-3)


def test_levels_method_through_the_reader(tmp_path):
    r = identify_friction(
        [ZILLEN / "O-ring257_1bar.csv", ZILLEN / "O-ring257_7bar.csv"],
        ZILLEN / "mapping.toml",
        method="levels",
        area=ZILLEN_AREA,
        out=tmp_path / "z.toml",
    )
    write_friction_report(r, tmp_path / "report", figures="png")
    for lv in r.levels:
        up, down = UPSTREAM[Path(lv.source).name]
        assert lv.positive == pytest.approx(up, rel=0.05)
        assert lv.negative == pytest.approx(down, rel=0.05)
    one, seven = sorted(r.levels, key=lambda lv: lv.pressure)
    assert one.pressure == pytest.approx(1e5, rel=0.01)
    assert seven.pressure == pytest.approx(7e5, rel=0.01)
    assert seven.coulomb > one.coulomb  # friction rises with pressure
    assert "friction rises with pressure" in r.summary()
    assert (tmp_path / "report" / "levels.png").exists()

"""Unsteady plateaus are left out, and the default sweep gives the bench truth back.

Truth: ``preset("sobczyk2016").plant.friction``, the paper's static map (docs/model.md
section 3): Fc 64.3 N, Fs 75 N, vs 0.02 m/s, sigma2 89.9 N s/m. The logs are the simulated
bench (LuGre friction, sensor noise) running ``lugretool simulate --scenario friction-sweep``;
at the slowest speeds (a few mm/s) the velocity loop does not hold the speed against the
Stribeck hump (stick-slip), which the identification must leave out. Acceptance (issue "the
identified plant"): Fc, Fs and sigma2 within 2 %, vs within 10 %.
"""

from __future__ import annotations

import numpy as np
import pytest

from lugretool.commands.simulate import simulate_command
from lugretool.identify.friction import identify_friction
from lugretool.identify.mapfit import static_map
from lugretool.identify.plateau import Plateau, friction_outliers
from lugretool.params import preset
from lugretool.report.identifyreport import write_friction_report

TRUTH = preset("sobczyk2016").plant.friction


def _sweep(tmp_path_factory, speeds, seed):
    out = tmp_path_factory.mktemp(f"sweep{seed}")
    simulate_command(out / "sim", scenario="friction-sweep", speeds=speeds, seed=seed)
    result = identify_friction([out / "sim" / "log.mcap"], out=out / "plant.toml")
    result.files += write_friction_report(result, out / "report", figures="svg")
    return result


def _within_acceptance(friction):
    assert friction.coulomb_friction == pytest.approx(TRUTH.coulomb_friction, rel=0.02)
    assert friction.static_friction == pytest.approx(TRUTH.static_friction, rel=0.02)
    assert friction.sigma2 == pytest.approx(TRUTH.sigma2, rel=0.02)
    assert friction.stribeck_velocity == pytest.approx(TRUTH.stribeck_velocity, rel=0.10)


@pytest.fixture(scope="module")
def default_sweep(tmp_path_factory):
    return _sweep(tmp_path_factory, None, 0)


def test_default_sweep_recovers_the_truth(default_sweep):
    r = default_sweep
    _within_acceptance(r.friction)
    assert all(e.identified for e in r.fit.estimates)
    # the plateaus at 4 mm/s and below have stick-slip: their velocity ripple (7-22 % of the
    # mean) is above the 6 % limit; those at 8 mm/s (0.4 vs) are steady but slower than 0.5 vs,
    # where the ripple-averaged map leaves a bias (docs/model.md, "plateau map"); every one left
    # out says why
    stick = [p for p in r.rejected if "velocity ripple" in p.reason]
    slow = [p for p in r.rejected if "slower than 0.5 vs" in p.reason]
    assert len(stick) >= 2 and len(stick) + len(slow) == len(r.rejected)
    assert all(abs(p.velocity) < 0.005 and "limit 6 %" in p.reason for p in stick)
    assert sorted(round(p.velocity, 3) for p in slow) == [-0.008, 0.008]
    assert all(abs(p.velocity) > 0.01 for p in r.plateaus)


def test_report_lists_and_plots_what_was_left_out(default_sweep):
    names = {p.name for p in default_sweep.files}
    assert "sweep.svg" in names
    report = next(p for p in default_sweep.files if p.name == "report.md").read_text()
    assert "Plateaus left out" in report and "velocity ripple" in report and "](sweep.svg)" in report


@pytest.mark.parametrize(
    ("speeds", "seed"),
    [("0.003,0.01,0.02,0.06,0.3", 1), ("0.004,0.008,0.015,0.04,0.25", 2)],
)
def test_other_sweeps_recover_the_truth(tmp_path_factory, speeds, seed):
    r = _sweep(tmp_path_factory, speeds, seed)
    _within_acceptance(r.friction)
    assert r.rejected  # 3 and 4 mm/s stick-slip
    assert all(abs(p.velocity) < 0.005 for p in r.rejected)
    if "0.008" in speeds:  # 0.4 vs, but without it three speeds would be left for the hump
        assert any(w.startswith("kept 2 plateau(s) slower than 0.5 vs") for w in r.warnings), r.warnings


def _plateau(v, f):
    return Plateau(0, 10, 0.0, 1.0, v, 0.0, f, 0.0, 0.0, "synthetic")


def test_outlier_friction_against_its_neighbours_is_left_out():
    speeds = np.array([0.008, 0.015, 0.025, 0.04, 0.12, 0.35])
    v = np.concatenate([speeds, -speeds])
    f = static_map(v, TRUTH.coulomb_friction, TRUTH.static_friction, TRUTH.stribeck_velocity, TRUTH.sigma2)
    f[2] -= 8.0  # 0.025 m/s: 68.8 N measured as 60.8 N (12 % low)
    kept, out = friction_outliers([_plateau(a, b) for a, b in zip(v, f, strict=True)], TRUTH)
    assert [p.velocity for p in out] == [0.025]
    assert "off the map through the other plateaus (limit 5 %)" in out[0].reason
    assert len(kept) == 11
    # consistent plateaus: none is an outlier
    f[2] += 8.0
    kept, out = friction_outliers([_plateau(a, b) for a, b in zip(v, f, strict=True)], TRUTH)
    assert out == [] and len(kept) == 12

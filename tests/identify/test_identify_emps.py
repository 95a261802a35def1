"""IDIM-LS on EMPS, a real electro-mechanical axis, against its published identification.

Reference values: A. Janot, M. Gautier, M. Brunot, "Data set and reference models of EMPS",
Workshop on Nonlinear System Identification Benchmarks, 2019 (EMPS_Description.pdf, the
IDIM-LS results of ``Script_IDIM_LS.m`` and ``Script_IDIM_LS_Asym_Fric.m``):

- symmetric: M = 95.1089 kg, Fv = 203.5034 N s/m, Fc = 20.3935 N, offset = -3.1648 N,
  relative error 100 ||y - X b|| / ||y|| = 4.0834 %;
- separate directions: Fv+ = 166.71 N s/m, Fc+ = 20.14 N, Fv- = 240.42 N s/m, Fc- = 20.63 N,
  relative error 3.1117 %.

The data are in ``tests/data/emps`` (see its README for provenance and license).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.io
import typer
from typer.testing import CliRunner

from lugretool.cli.identify import identify_app
from lugretool.filters.zero_phase import central_difference, matlab_decimate
from lugretool.identify.idim import fit_inverse_dynamics
from lugretool.params import preset
from lugretool.params.axis import load_force_plant
from lugretool.scores import relative_error

DATA = Path(__file__).resolve().parents[1] / "data" / "emps" / "DATA_EMPS.mat"
PRIOR = preset("sobczyk2016").plant.friction
PUBLISHED = {"mass": 95.1089, "sigma2": 203.5034, "coulomb_friction": 20.3935, "offset": -3.1648}
ASYMMETRIC = {
    ("sigma2", "positive"): 166.71,
    ("coulomb_friction", "positive"): 20.14,
    ("sigma2", "negative"): 240.42,
    ("coulomb_friction", "negative"): 20.63,
}


@pytest.fixture(scope="module")
def emps():
    d = scipy.io.loadmat(DATA)
    return d["t"].ravel(), d["qm"].ravel(), (d["gtau"] * d["vir"]).ravel()


def test_published_idim_ls(emps):
    fit = fit_inverse_dynamics(*emps, prior=PRIOR, offset=True)
    assert fit.mass == pytest.approx(PUBLISHED["mass"], rel=0.005)
    assert fit.friction.sigma2 == pytest.approx(PUBLISHED["sigma2"], rel=0.005)
    assert fit.friction.coulomb_friction == pytest.approx(PUBLISHED["coulomb_friction"], rel=0.005)
    assert fit.offset == pytest.approx(PUBLISHED["offset"], rel=0.005)
    assert fit.relative_error == pytest.approx(4.0834, abs=0.1)
    # the published figure is lugretool.scores' relative error of the decimated force (the mass
    # is fitted, so drive is that force and fitted its model X b)
    assert relative_error(fit.drive, fit.fitted) == pytest.approx(fit.relative_error, rel=1e-12)
    assert fit.decimation == 10 and fit.cutoff == pytest.approx(100.0, rel=1e-4)
    assert all(e.identified for e in fit.estimates)


def test_published_idim_ls_asymmetric(emps):
    fit = fit_inverse_dynamics(*emps, prior=PRIOR, offset=False, asymmetric=True)
    for (name, branch), value in ASYMMETRIC.items():
        assert fit.estimate(name, branch).value == pytest.approx(value, rel=0.01), (name, branch)
    assert fit.relative_error == pytest.approx(3.1117, rel=0.01)
    # the record is symmetric: it holds the mean of both directions
    assert fit.friction.sigma2 == pytest.approx(0.5 * (166.71 + 240.42), rel=0.01)


def test_central_difference_and_decimation_by_hand():
    # diffcent.m: [(y1 - y0), (y2 - y0)/2, ..., (y[n-1] - y[n-2])] / step
    np.testing.assert_allclose(central_difference(np.array([0.0, 1.0, 4.0, 9.0]), 0.5), [2.0, 4.0, 8.0, 10.0])
    # MATLAB keeps the samples that end on the last one: n = 25, r = 10 keeps 4, 14, 24 (0-based)
    ramp = np.ones(25)
    kept = matlab_decimate(ramp, 10)
    assert kept.size == 3
    # the 8th-order Chebyshev I (0.05 dB ripple) has its ripple minimum at 0 Hz: run twice,
    # a constant comes out times 10**(-0.05/10) = 0.98855
    np.testing.assert_allclose(kept, 10 ** (-0.05 / 10), rtol=1e-6)


def test_cli_reads_an_emps_csv_with_the_force_driving(emps, tmp_path):
    t, qm, force = emps
    csv = tmp_path / "emps.csv"
    np.savetxt(csv, np.column_stack([t, qm, force]), delimiter=",", header="time,position,force", comments="")
    app = typer.Typer()
    app.add_typer(identify_app, name="identify")
    out = tmp_path / "emps.toml"
    args = ["identify", "friction", str(csv), "--method", "idim", "--drive", "force", "--offset", "--out", str(out)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "moving mass 95.10" in res.output, res.output
    # a force-driven axis: the file holds the model idim fitted, and nothing pneumatic
    written = load_force_plant(out)
    assert written.mechanics.moving_mass == pytest.approx(PUBLISHED["mass"], rel=0.005)
    assert written.mechanics.force_offset == pytest.approx(PUBLISHED["offset"], rel=0.005)
    assert written.friction.coulomb_friction == pytest.approx(PUBLISHED["coulomb_friction"], rel=0.005)
    assert written.friction.static_friction == written.friction.coulomb_friction  # Coulomb + viscous: no peak
    assert written.friction.sigma2 == pytest.approx(PUBLISHED["sigma2"], rel=0.005)
    assert written.identification.relative_error == pytest.approx(4.0834, abs=0.005)
    text = out.read_text()
    assert "identified, idim, 95 % CI" in text.split("moving_mass = ")[1].splitlines()[0]
    assert "[cylinder]" not in text and "sigma0" not in text and "stribeck_velocity" not in text
    # a force-driven base supplies what the fit does not determine (here the offset), and says so
    again = tmp_path / "again.toml"
    res = CliRunner().invoke(app, [*args[:-3], "--plant", str(out), "--out", str(again)])
    assert res.exit_code == 0, res.output
    rewritten = load_force_plant(again)
    assert rewritten.mechanics.force_offset == written.mechanics.force_offset
    assert f"not fitted: from plant file {out.name}" in again.read_text()

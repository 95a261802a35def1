"""Valve flow identification from blocked-piston logs.

Truth: ``preset("sobczyk2016").plant.valve``, the paper's cubics (A.4)-(A.11) with
qmax = 7e-3 kg/s (docs/model.md section 2). ``datasets/valve-test/log.mcap`` is the simulated bench
(blocked piston at 0.5 m, pressure noise 300 Pa rms) running the valve-test scenario; see its
README.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lugretool.errors import IdentificationError
from lugretool.identify.valve import (
    fit_separable_cubics,
    fit_valve_flows,
    flow_error_against,
    flow_samples,
    identify_valve,
    real_roots,
)
from lugretool.identify.valvefit import _fit_process, max_flow_interval
from lugretool.logs import read_log
from lugretool.model.valve import PROCESSES
from lugretool.params import load_setup, preset
from lugretool.report.valvereport import write_valve_report

DATASETS = Path(__file__).resolve().parents[2] / "datasets"
VALVE = DATASETS / "valve-test" / "log.mcap"
SWEEP = DATASETS / "friction-sweep" / "log.mcap"
TRUTH = preset("sobczyk2016").plant


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    out = tmp_path_factory.mktemp("valve") / "plant.toml"
    result = identify_valve([VALVE], out=out)
    result.files += write_valve_report(result, out.parent / "report")
    return result


def test_flows_reproduce_the_truth_within_3_percent(identified):
    for name in PROCESSES:
        p = identified.fit.processes[name]
        error = flow_error_against(TRUTH.valve, identified.valve, name, p.pressure, p.command, TRUTH.air)
        assert error < 0.03, name


def test_each_fu_has_one_root_near_the_truth(identified):
    for name in PROCESSES:
        p = identified.fit.processes[name]
        assert p.one_root, name
        (truth_root,) = real_roots(getattr(TRUTH.valve, name).command_cubic)
        assert p.command_roots[0] == pytest.approx(truth_root, abs=0.01)


def test_fit_statistics_and_normalization(identified):
    for name in PROCESSES:
        p = identified.fit.processes[name]
        assert p.samples >= 1000
        assert p.commands == (0.12, 0.18, 0.25, 0.35, 0.5, 0.7, 1.0)  # the scenario's levels
        # normalized as in Appendix A: fu(1) = 1 and qmax the largest fitted flow seen
        assert np.polyval(p.process.command_cubic, 1.0) == pytest.approx(1.0)
        assert p.process.max_flow == pytest.approx(p.fitted.max(), rel=1e-9)
        # measured flow about the fit: noise of the differentiated pressure only
        assert p.rms_relative < 0.01
        assert p.worst_relative < 0.05


def test_written_plant_file_and_simulation(identified, tmp_path):
    from lugretool.commands.simulate import simulate_command

    text = identified.out.read_text()
    assert "identify valve from log.mcap" in text
    written = load_setup(identified.out)
    assert written.plant.valve == identified.valve
    assert written.plant.friction == TRUTH.friction  # from the log's own parameters
    summary = simulate_command(tmp_path / "sim", scenario="valve-test", plant_file=identified.out, duration=2.0)
    assert summary.result.setup.plant.valve == identified.valve
    report = identified.out.parent / "report"
    assert not (report / "valve_flows.png").exists()  # static figures only with --figures
    # per process: the flows against pb per command, and fu against |ub|
    assert (report / "report.html").read_text().count("data-figure=") == 2 * 4


def test_alternating_least_squares_is_exact_on_a_separable_flow():
    rng = np.random.default_rng(0)
    proc = TRUTH.valve.fill_1
    pb, u = rng.uniform(0.05, 0.95, 4000), rng.choice([0.2, 0.4, 0.6, 0.8, 1.0], 4000)
    q = proc.max_flow * np.polyval(proc.pressure_cubic, pb) * np.polyval(proc.command_cubic, u)
    cp, cu, _ = fit_separable_cubics(pb, u, q)
    np.testing.assert_allclose(np.polyval(cp, pb) * np.polyval(cu, u), q, rtol=1e-8)


def test_max_flow_interval_covers_qmax_and_shrinks_as_one_over_sqrt_n():
    # white noise of 1 % of qmax on an exact separable flow: the delta-method interval of the
    # fitted qmax contains the true largest flow over the samples, and 4x the samples halve it
    proc = TRUTH.valve.fill_1
    widths = []
    for n in (4000, 16000):
        rng = np.random.default_rng(1)
        pb, u = rng.uniform(0.05, 0.95, n), rng.choice([0.2, 0.4, 0.6, 0.8, 1.0], n)
        exact = proc.max_flow * np.polyval(proc.pressure_cubic, pb) * np.polyval(proc.command_cubic, u)
        q = exact + 0.01 * proc.max_flow * rng.standard_normal(n)
        cp, cu, _ = fit_separable_cubics(pb, u, q)
        lo, hi = max_flow_interval(pb, u, q, cp, cu)
        assert lo < exact.max() < hi
        assert lo < float(np.max(np.polyval(cp, pb) * np.polyval(cu, u))) < hi
        widths.append(hi - lo)
    assert widths[1] / widths[0] == pytest.approx(0.5, rel=0.15)


def test_valve_process_the_data_do_not_determine_is_marked():
    # flow that is mostly noise: R^2 of the separable fit far below the regression limit 0.8
    rng = np.random.default_rng(2)
    n = 3000
    pb, u = rng.uniform(0.05, 0.95, n), rng.choice([0.2, 0.4, 0.6, 0.8, 1.0], n)
    q = 1e-3 + 5e-3 * np.abs(rng.standard_normal(n))
    fit = _fit_process("fill_1", pb, u, q, 1e5 + 5e5 * pb, 200, [], 6e5, 1e5)
    assert not fit.identified and "below the limit 0.8" in fit.reason
    assert fit.r_squared < 0.1


def test_shipped_valve_test_is_determined_with_narrow_intervals(identified):
    for name in PROCESSES:
        p = identified.fit.processes[name]
        assert p.identified, (name, p.reason)
        lo, hi = p.max_flow_ci95
        assert lo < p.process.max_flow < hi
        # a few thousand samples of well-excited flow: qmax within +-1 % (statistical only: the
        # fitted cubics differ from the truth's by up to 3 % in flow, see the first test)
        assert (hi - lo) / p.process.max_flow < 0.02


def test_undetermined_process_exits_1_unless_kept(monkeypatch, tmp_path):
    # the shipped valve test fits with R^2 0.99980..0.99986: a limit above that refuses every
    # process, which exercises the refusal end to end (exit 1, nothing written; or kept)
    from typer.testing import CliRunner

    from lugretool.cli import app
    from lugretool.identify import valvefit

    monkeypatch.setattr(valvefit, "R2_LIMIT_REGRESSION", 0.99995)
    out = tmp_path / "p.toml"
    res = CliRunner().invoke(app, ["identify", "valve", str(VALVE), "--out", str(out)])
    assert res.exit_code == 1, res.output
    assert "valve.fill_1: R^2 = 0.9999 is below the limit 0.99995" in res.output
    assert "--keep-undetermined writes the rest" in res.output and not out.exists()
    res = CliRunner().invoke(app, ["identify", "valve", str(VALVE), "--out", str(out), "--keep-undetermined"])
    assert res.exit_code == 0, res.output
    assert "valve.exhaust_2 is not determined" in res.output
    assert load_setup(out).plant.valve == TRUTH.valve  # the log's own (the bench's) values kept
    text = out.read_text()
    assert "identified, valve" not in text and "(not determined by log.mcap: kept from the base)" in text


def test_real_roots_by_hand():
    # (x - 0.5)(x^2 + 1) = x^3 - 0.5 x^2 + x - 0.5: one real root, 0.5
    assert real_roots([1.0, -0.5, 1.0, -0.5]) == pytest.approx((0.5,))
    # (x - 0.2)(x - 0.4)(x - 3): two roots in [0, 1]
    assert real_roots(np.poly([0.2, 0.4, 3.0])) == pytest.approx((0.2, 0.4))


def test_moving_piston_is_an_error(tmp_path):
    with pytest.raises(IdentificationError, match="piston moves by .* mm"):
        identify_valve([SWEEP], out=tmp_path / "p.toml")
    assert not (tmp_path / "p.toml").exists()


def test_too_few_samples_per_process():
    log = read_log(VALVE)
    keep = log.time_s < 3.0  # only the +-0.12 step and the start of +0.18
    args = dict(cylinder=TRUTH.cylinder, air=TRUTH.air, position=log["position"][keep])
    samples = flow_samples(
        log.time_s[keep], log["pressure_1"][keep], log["pressure_2"][keep], log["valve_command"][keep], **args
    )
    with pytest.raises(IdentificationError, match="distinct command magnitude"):
        fit_valve_flows(samples, base=TRUTH.valve)
    with pytest.raises(IdentificationError, match=r"fill_1: \d+ usable samples \(need 100000\)"):
        fit_valve_flows(samples, base=TRUTH.valve, min_samples=100_000)


def test_missing_channel_is_named(tmp_path):
    from lugretool.errors import LogError

    csv = tmp_path / "blocked.csv"
    csv.write_text("time,pressure_1,valve_command\n0,1e5,0\n0.001,1e5,0\n")
    with pytest.raises(LogError, match="pressure_2"):
        identify_valve([csv], out=tmp_path / "p.toml")

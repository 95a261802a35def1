"""identify dynamic on any pre-sliding programme (triangles, fast force steps, sines, break-aways).

The bench is simulated with a truth that is not the base's (sigma0 4e4 N/m, sigma1 120 N s/m
against the preset's 5e4 and 150, which the fit starts from). Targets: sigma0 within 5 % and
sigma1 within 20 % with 95 % intervals that contain the truth, on every programme shape that
loads the bristles; "not determined" only where nothing excites them. Programmes are in units of
the static friction Fs and built here with :func:`lugretool.sim.scenarios.force_programme`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool.cli import app
from lugretool.errors import IdentificationError
from lugretool.identify.dynamic import fit_dynamic_friction, prepare_record
from lugretool.identify.lsqfit import fit_determined
from lugretool.identify.presliding import DynamicRecord
from lugretool.identify.stretches import stick_stretches
from lugretool.logs import read_log
from lugretool.params import PLANT_GROUPS, preset, save_setup
from lugretool.sim import scenarios
from lugretool.sim.protocol import write_run_log
from lugretool.sim.run import simulate

PERIOD = 1e-3
SIGMA0, SIGMA1 = 4e4, 120.0


def truth():
    setup = preset("sobczyk2016")
    friction = dataclasses.replace(setup.plant.friction, sigma0=SIGMA0, sigma1=SIGMA1)
    return setup.replace(plant=dataclasses.replace(setup.plant, friction=friction))


def ramps(corners, rate):
    """Piecewise linear through ``corners`` [Fs] at ``rate`` [Fs/s]."""
    out = [np.array([corners[0]], float)]
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        out.append(np.linspace(a, b, max(1, int(round(abs(b - a) / rate / PERIOD))) + 1)[1:])
    return np.concatenate(out)


def hold(value, seconds):
    return np.full(int(round(seconds / PERIOD)), float(value))


def steps(levels, held, rise):
    """Fast steps between ``levels`` [Fs], each held ``held`` [s], rising in ``rise`` [s]."""
    out = [hold(levels[0], held)]
    for a, b in zip(levels[:-1], levels[1:], strict=True):
        out += [ramps([a, b], abs(b - a) / rise)[1:], hold(b, held)]
    return np.concatenate(out)


def sines(amplitudes, frequencies, cycles):
    t = [np.arange(int(round(cycles / f / PERIOD))) * PERIOD for f in frequencies]
    return np.concatenate([a * np.sin(2 * np.pi * f * ti) for a, f, ti in zip(amplitudes, frequencies, t, strict=True)])


PROGRAMMES = {
    # triangles to 0.9 Fs, fast steps of +-0.5 Fs in 20 ms, break-aways at +-1.15 Fs, a last triangle
    "triangles-steps-breakaway": lambda: np.concatenate(
        [
            hold(0, 0.5),
            ramps([0, 0.9, -0.9, 0], 1.0),
            hold(0, 0.3),
            steps([0, 0.5, -0.5, 0.5, 0.0], 0.4, 0.02),
            ramps([0, 1.15, 0], 2.0),
            hold(0, 0.8),
            ramps([0, -1.15, 0], 2.0),
            hold(0, 0.8),
            ramps([0, 0.6, -0.6, 0], 2.0),
            hold(0, 0.5),
        ]
    ),
    # sines below Fs, a break-away, sines again
    "sines": lambda: np.concatenate(
        [
            hold(0, 0.5),
            sines([0.4, 0.7], [1.0, 2.0], 3),
            hold(0, 0.3),
            ramps([0, 1.15, 0], 2.0),
            hold(0, 0.8),
            sines([0.6], [1.5], 3),
            hold(0, 0.5),
        ]
    ),
    # fast force steps only, below Fs
    "steps": lambda: np.concatenate(
        [hold(0, 0.5), steps([0, 0.6, 0.2, -0.4, 0.3, -0.7, 0.0, 0.8, -0.6, 0.0], 0.5, 0.015), hold(0, 0.3)]
    ),
    # a slow triangle at 0.4 Fs, 4 s per Fs: loads the bristles, never rings them
    "slow": lambda: np.concatenate([hold(0, 0.5), ramps([0, 0.4, -0.4, 0], 1 / 4.0), hold(0, 0.5)]),
    # break-aways back to back: the piston never sticks
    "slide": lambda: np.concatenate([hold(0, 0.3), ramps([0, 1.6, -1.6, 1.6, -1.6, 0], 5.0)]),
}


def run(name, seed=0):
    """The simulated run (noise on) of a programme on the bench with the test's truth."""
    setup = truth()
    fs, area = setup.plant.friction.static_friction, setup.plant.cylinder.area
    return simulate(setup, scenarios.force_programme(PROGRAMMES[name]() * fs, area, PERIOD), seed=seed, noise=True)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """Each programme's log, and the base plant file (the preset: sigma0 5e4, sigma1 150)."""
    root = tmp_path_factory.mktemp("programmes")
    paths = {}
    for name in PROGRAMMES:
        paths[name] = root / name / "log.mcap"
        paths[name].parent.mkdir()
        write_run_log(run(name), paths[name])
    paths["base"] = root / "base.toml"
    save_setup(preset("sobczyk2016"), paths["base"], groups=PLANT_GROUPS)
    return paths


def record_of(result):
    """The dynamic fit's record of a simulated run: measured position and pressures."""
    area = preset("sobczyk2016").plant.cylinder.area
    p1, p2 = np.asarray(result["pressure_1"], float), np.asarray(result["pressure_2"], float)
    position = np.asarray(result["position"], float)
    return DynamicRecord("run", PERIOD, result.time, position, p1, p2, area * (p1 - p2), "A (p1 - p2)", area)


def test_force_programme_is_the_pressure_reference():
    area = preset("sobczyk2016").plant.cylinder.area
    force = np.array([0.0, 10.0, 30.0, 30.0])
    program = scenarios.force_programme(force, area, 0.01)
    np.testing.assert_allclose(program.references[:, 0] * area, force)
    # numpy.gradient by hand: one-sided at the ends, central inside [N/s]
    np.testing.assert_allclose(program.references[:, 1] * area, [1000.0, 1500.0, 1000.0, 0.0])
    np.testing.assert_allclose(program.times, [0.0, 0.01, 0.02, 0.03])


@pytest.mark.parametrize("name", ["triangles-steps-breakaway", "sines", "steps"])
def test_dynamic_on_programme_shapes(logs, name):
    from lugretool.identify.dynamic import identify_dynamic

    result = identify_dynamic([logs[name]], plant=logs["base"])
    s0, s1 = result.parameters
    assert s0.identified and s1.identified
    assert abs(s0.value / SIGMA0 - 1) < 0.05
    assert abs(s1.value / SIGMA1 - 1) < 0.20
    assert s0.ci95[0] <= SIGMA0 <= s0.ci95[1]
    assert s1.ci95[0] <= SIGMA1 <= s1.ci95[1]


def test_stretches_are_cut_at_breakaways_only(logs):
    """Creep near 0.9 Fs and the ringing after a 20 ms step move the piston (speed above 0.5 vs)
    by about a millimetre: pieces, not cuts. The two break-aways are the only cuts."""
    area = preset("sobczyk2016").plant.cylinder.area
    record = prepare_record(read_log(logs["triangles-steps-breakaway"]), area)
    found = stick_stretches(record, 0, preset("sobczyk2016").plant.friction)
    assert len(found) == 3 and all(s.content for s in found)
    t = [(s.start * PERIOD, s.stop * PERIOD) for s in found]
    # the peaks of the break-away ramps: after the hold, the triangle (3.6 s), a hold, the steps
    # (5 holds of 0.4 s, 4 rises of 20 ms) and a 0.575 s ramp; the second 1.95 s later
    first = 0.5 + 3.6 + 0.3 + 2.08 + 0.575
    second = first + 0.575 + 0.8 + 0.575
    assert t[0][1] < first < t[1][0]
    assert t[1][1] < second < t[2][0]
    assert len(found[0].pieces(PERIOD)) > 1  # the steps' ringing begins new pieces


def test_slow_triangles_determine_sigma0_only(logs, tmp_path):
    """Also the report of a refusal with sigma1 held (the trace of the refit has both columns)."""
    res = CliRunner().invoke(
        app,
        [
            "identify",
            "dynamic",
            str(logs["slow"]),
            "--plant",
            str(logs["base"]),
            "--out",
            str(tmp_path / "p.toml"),
            "--report",
            str(tmp_path / "rep"),
            "--figures",
            "png",
        ],
    )
    assert res.exit_code == 1, res.output
    assert "not determined: sigma1" in res.output and "sigma0:" not in res.output
    assert "Traceback" not in res.output
    assert not (tmp_path / "p.toml").exists()
    for name in ("report.html", "report.md", "dynamic.json", "dynamic_fit.png", "dynamic_trace.png"):
        assert (tmp_path / "rep" / name).stat().st_size > 0


def test_sliding_only_is_not_determined(logs):
    from lugretool.identify.dynamic import identify_dynamic

    with pytest.raises(IdentificationError, match="sigma0: the logs hold no pre-sliding content"):
        identify_dynamic([logs["slide"]], plant=logs["base"])


def test_refit_trace_has_every_parameter():
    x = np.linspace(0.0, 1.0, 50)

    def residual(values):  # b does not enter: held at its prior in the second round
        return values[0] * x - 2.0 * x + 0.01 * np.sin(40 * x)

    fit = fit_determined(residual, ["a", "b"], [1.0, 3.0], ["-", "-"], 1.0)
    assert fit.trace.shape[1] == 3 + 2
    assert not fit.parameters[1].identified
    rounds = np.unique(fit.trace[:, 0])
    assert rounds.size == 6  # three starts per round, numbered on
    held = fit.trace[fit.trace[:, 0] >= 3]
    assert np.all(held[:, 4] == 3.0)  # the second round holds b at its prior


@pytest.mark.slow
def test_dynamic_interval_coverage():
    """95 % intervals of sigma0 and sigma1 over 20 noise seeds of the fast-step programme contain
    the truth in at least 18 (a true 95 % interval passes with probability 0.92). Seeds 100-119."""
    setup = preset("sobczyk2016")
    hits = np.zeros(2, int)
    for seed in range(100, 120):
        record = record_of(run("steps", seed))
        found = stick_stretches(record, 0, setup.plant.friction)
        _, parameters = fit_dynamic_friction([record], setup, found)
        for j, (p, true) in enumerate(zip(parameters, (SIGMA0, SIGMA1), strict=True)):
            hits[j] += bool(p.identified and p.ci95[0] <= true <= p.ci95[1])
    assert hits[0] >= 18 and hits[1] >= 18, hits

"""The README's "A lab's workflow", chained on the shipped datasets (the identified-plant issue's
acceptance, and item 4 of the dynamic-friction issue: ``validate`` scores the dynamic result).

``identify friction`` on ``datasets/friction-sweep``, ``identify valve`` on
``datasets/valve-test``, ``identify dynamic`` on a short presliding log simulated here, each with
``--plant p.toml --out p.toml``, then ``validate datasets/tracking/log.mcap --plant p.toml``. All
four logs come from the ``sobczyk2016`` bench (each dataset's README), so the identified plant
must predict the tracking run: the thresholds below are the README's validate gate
(``--min-fit 90``) on position and on both pressures.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool.cli import app
from lugretool.identify.valve import flow_error_against
from lugretool.model.valve import PROCESSES
from lugretool.params import PLANT_GROUPS, flatten, load_setup, preset, save_setup
from lugretool.sim import scenarios
from lugretool.sim.protocol import run_scenario

DATASETS = Path(__file__).resolve().parents[1] / "datasets"
#: fit % the identified plant must reach on the tracking run: position (closed loop) and the
#: pressures (pressure model), where the true plant scores 100 % and 99.8 % (README), 99 %;
#: the force (inverse model, true plant 96.9 %) 95 %; the closed-loop pressures, which
#: integrate every plant error over the run, the README gate's 80 %
MIN_FIT = {
    ("closed_loop", "position"): 99.0,
    ("pressure", "pressure_1"): 99.0,
    ("pressure", "pressure_2"): 99.0,
    ("inverse", "force"): 95.0,
    ("closed_loop", "pressure_1"): 80.0,
    ("closed_loop", "pressure_2"): 80.0,
}
#: what each step identifies, by plant-file key
FRICTION = ("coulomb_friction", "static_friction", "stribeck_velocity", "sigma2")
VALVE = tuple(f"valve.{p}.max_flow" for p in ("fill_1", "exhaust_1", "fill_2", "exhaust_2"))
DYNAMIC = ("friction.sigma0", "friction.sigma1")


def _run(*args: str):
    res = CliRunner().invoke(app, [str(a) for a in args])
    assert res.exit_code == 0, res.output
    return res


def _sources(path: Path) -> dict[str, str]:
    """The source comment ``(...)`` after each value of a plant file, by dotted key."""
    table, out = "", {}
    for line in path.read_text(encoding="utf-8").splitlines():
        m = re.match(r"^\[(.+)\]\s*$", line)
        if m:
            table = m.group(1)
            continue
        m = re.match(r"^(\w+) = .*\((?P<source>[^()]*)\)\s*$", line)
        if m and table:
            out[f"{table}.{m.group(1)}"] = m.group("source")
    return out


@pytest.fixture(scope="module")
def chained(tmp_path_factory):
    d = tmp_path_factory.mktemp("workflow")
    plant = d / "p.toml"
    _run("identify", "friction", DATASETS / "friction-sweep" / "log.mcap", "--out", plant)
    _run("identify", "valve", DATASETS / "valve-test" / "log.mcap", "--plant", plant, "--out", plant)
    # a short presliding test (one triangle level, one cycle) on the same bench
    setup = preset("sobczyk2016")
    program = scenarios.presliding(setup.plant.friction.static_friction, setup.plant.cylinder.area, cycles=1)
    run_scenario(setup, program, d / "presliding", seed=1)
    dynamic = _run("identify", "dynamic", d / "presliding" / "log.mcap", "--plant", plant, "--out", plant)
    validation = _run("validate", DATASETS / "tracking" / "log.mcap", "--plant", plant, "--out", d / "validation")
    return plant, dynamic.output, validation.output, json.loads((d / "validation" / "validation.json").read_text())


def test_every_identified_value_is_marked_with_its_interval_and_source(chained):
    plant, output, _, _ = chained
    sources = _sources(plant)
    identified = [f"friction.{n}" for n in FRICTION] + list(VALVE) + list(DYNAMIC)
    for key in identified:
        text = sources[key]
        assert text.startswith("identified"), (key, text)
        assert re.search(r"95 % CI [-+0-9.e]+\.\.[-+0-9.e]+", text), (key, text)
    assert "from log.mcap" in sources["friction.sigma0"]
    # the friction map's values come from the sweep, the bristles from the presliding log, so
    # each step kept what the one before identified
    assert ", plateau, " in sources["friction.coulomb_friction"]
    assert ", dynamic, " in sources["friction.sigma0"]
    # what no step identified stays the base's
    assert sources["cylinder.area"] == "kept from the base"
    header = plant.read_text(encoding="utf-8").split("\n[", 1)[0]
    for step in ("identify friction", "identify valve", "identify dynamic"):
        assert step in header, header
    assert "base: plant file p.toml" in output


def test_identified_values_are_the_bench_truth(chained):
    plant, _, _, _ = chained
    written = dict((k, v) for k, v, _ in flatten(load_setup(plant), PLANT_GROUPS))
    truth = dict((k, v) for k, v, _ in flatten(preset("sobczyk2016"), PLANT_GROUPS))
    # the acceptance bounds of each step: plateau map within 2 % (vs 10 %), qmax within 3 %,
    # sigma0 within 5 % and sigma1 within 20 % (identified-plant and dynamic-friction issues)
    bounds = {f"friction.{n}": 0.02 for n in ("coulomb_friction", "static_friction", "sigma2")}
    bounds |= {"friction.stribeck_velocity": 0.10, "friction.sigma0": 0.05, "friction.sigma1": 0.20}
    for key, rel in bounds.items():
        assert written[key] == pytest.approx(truth[key], rel=rel), key
    # the valve flows within 3 % of the truth's (rms over a grid of chamber pressures at three
    # command magnitudes; the bound of tests/identify/test_identify_valve.py)
    fitted, bench = load_setup(plant).plant, preset("sobczyk2016").plant
    grid_p = np.linspace(1.2e5, 5.5e5, 40)
    for name in PROCESSES:
        for level in (0.25, 0.5, 1.0):
            error = flow_error_against(bench.valve, fitted.valve, name, grid_p, np.full(40, level), bench.air)
            assert error < 0.03, (name, level)


def test_validate_scores_the_identified_plant(chained):
    _, _, output, data = chained
    fits = {(r["level"], r["channel"]): r["fit_percent"] for r in data["channels"]}
    for key, limit in MIN_FIT.items():
        assert fits[key] >= limit, (key, fits[key])
    assert "p.toml" in output


def test_validate_scores_the_identified_bristles(chained, tmp_path):
    # the inverse model drives LuGre with the measured velocity, so sigma0 and sigma1 enter its
    # score: the identified bristles reach the 95 % above, a tenth of them (the same plant
    # otherwise) fall below 90 % (measured 82 %)
    plant, _, _, data = chained
    setup = load_setup(plant)
    friction = setup.plant.friction
    soft = dataclasses.replace(friction, sigma0=0.1 * friction.sigma0, sigma1=0.1 * friction.sigma1)
    wrong = tmp_path / "soft.toml"
    save_setup(setup.replace(plant=dataclasses.replace(setup.plant, friction=soft)), wrong, groups=PLANT_GROUPS)
    out = tmp_path / "v"
    _run("validate", DATASETS / "tracking" / "log.mcap", "--plant", wrong, "--levels", "inverse", "--out", out)
    fit = {
        (r["level"], r["channel"]): r["fit_percent"]
        for r in json.loads((out / "validation.json").read_text())["channels"]
    }
    identified = {(r["level"], r["channel"]): r["fit_percent"] for r in data["channels"]}
    assert identified[("inverse", "force")] >= MIN_FIT[("inverse", "force")]
    assert fit[("inverse", "force")] < 90.0

"""Parameter records, their TOML files and the sobczyk2016 preset (docs/model.md tables)."""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib

import pytest

from lugretool.errors import ParameterError, UsageError
from lugretool.params import (
    ALL_GROUPS,
    flatten,
    load_setup,
    preset,
    preset_names,
    preset_sources,
    save_setup,
    setup_from_dict,
    setup_to_toml,
)


def _with_awkward_floats(setup):
    """Floats whose shortest repr has 17 digits, to check that files are exact."""
    plant = setup.plant
    cylinder = dataclasses.replace(plant.cylinder, area=0.1 + 0.2, moving_mass=3.66 * (1 + 2**-52))
    air = dataclasses.replace(plant.air, temperature=293.15 + 1.0 / 3.0)
    friction = dataclasses.replace(plant.friction, sigma1=150.0 / 7.0)
    return setup.replace(plant=dataclasses.replace(plant, cylinder=cylinder, air=air, friction=friction))


@pytest.mark.parametrize("awkward", (False, True), ids=("preset", "awkward-floats"))
def test_toml_text_round_trip_is_exact(setup, awkward):
    original = _with_awkward_floats(setup) if awkward else setup
    text = setup_to_toml(original, sources=preset_sources("sobczyk2016"), header="a\n\nb")
    data = tomllib.loads(text)
    assert set(data) == set(ALL_GROUPS)  # every group is in the file: nothing comes from base
    back = setup_from_dict(data, preset("sobczyk2016"), "<text>")
    assert back == original
    assert back.controller.upper_bounds == (math.inf, math.inf, math.inf)
    assert type(back.simulation.substeps) is int
    assert type(back.controller.adaptation_rate_terms) is bool
    for (key, value, _), (key2, value2, _) in zip(flatten(back), flatten(original), strict=True):
        assert key == key2 and type(value) is type(value2), key


def test_saved_file_round_trip_is_exact(setup, tmp_path):
    original = _with_awkward_floats(setup)
    path = save_setup(original, tmp_path / "sub" / "bench.toml", sources=preset_sources("sobczyk2016"), header="bench")
    assert path.read_text(encoding="utf-8").startswith("# bench\n")
    assert load_setup(path) == original
    assert load_setup(path).controller.upper_bounds == (math.inf,) * 3


def test_partial_file_takes_other_groups_from_base(setup, tmp_path):
    friction = dataclasses.replace(setup.plant.friction, sigma0=1.25e5)
    changed = setup.replace(plant=dataclasses.replace(setup.plant, friction=friction))
    path = save_setup(changed, tmp_path / "friction.toml", groups=("friction",))
    assert set(tomllib.loads(path.read_text(encoding="utf-8"))) == {"friction"}
    assert load_setup(path) == changed
    assert load_setup(path, base=setup) == changed


def test_preset_values_are_model_md(setup):
    """The tables of docs/model.md sections 1, 3 and 4."""
    cyl, air, fr = setup.plant.cylinder, setup.plant.air, setup.plant.friction
    assert (cyl.area, cyl.stroke, cyl.dead_volume_1, cyl.dead_volume_2, cyl.moving_mass) == (
        4.19e-4,
        1.0,
        1.96e-6,
        4.91e-6,
        3.66,
    )
    assert (air.heat_ratio, air.gas_constant, air.temperature) == (1.4, 286.9, 293.15)
    assert (air.supply_pressure, air.atmospheric_pressure) == (7.0e5, 1.013e5)
    assert (fr.coulomb_friction, fr.static_friction, fr.stribeck_velocity, fr.sigma2) == (64.3, 75.0, 0.02, 89.9)
    assert (fr.sigma0, fr.sigma1, fr.kv) == (5.0e4, 150.0, 1000.0)
    nominal = setup.controller.friction
    assert (nominal.model, nominal.sigma0, nominal.sigma1) == ("continuous", 4500.0, 93.1)
    c = setup.controller
    assert (c.pressure_gain, c.sliding_gain, c.damping_gain) == (150.0, 50.0, 10.0)
    assert (c.observer_gain, c.adaptation_gain_sigma0, c.adaptation_gain_sigma1, c.adaptation_gain_sigma2) == (
        10.0,
        1000.0,
        20.0,
        1.0,
    )
    assert (c.compensation_start, c.adaptation_start, c.control_period) == (15.0, 30.0, 1e-3)


def test_unknown_preset_is_a_usage_error():
    assert "sobczyk2016" in preset_names()
    with pytest.raises(UsageError, match=r"unknown preset 'nope'.*sobczyk2016"):
        preset("nope")


def test_preset_sources():
    sources = preset_sources("sobczyk2016")
    assert sources["cylinder.area"] == "paper"
    assert sources["air.supply_pressure"] == "assumed"  # docs/model.md: Ps assumed
    assert sources["friction.sigma0"] == "assumed"  # bench truth: assumed
    assert sources["controller.friction.sigma0"] == "paper"  # initial estimate: paper
    assert sources["valve.fill_1.max_flow"] == "assumed"  # qmax: assumed
    assert sources["valve.fill_1.command_cubic"] == "paper"
    assert set(sources) == {key for key, _, _ in flatten(preset("sobczyk2016"))}
    assert set(sources.values()) == {"paper", "assumed"}


# ---------------------------------------------------------------------------------------------
# validation: each error once, through a file; the message names the file, field and value


def _group_text(setup, group):
    return setup_to_toml(setup, groups=(group,))


def _set(text, table, key, value):
    """Set (or, with value None, delete; or add) ``key`` in ``[table]`` of a TOML text."""
    lines = text.splitlines()
    start = lines.index(f"[{table}]") + 1
    end = next((i for i in range(start, len(lines)) if lines[i].startswith("[")), len(lines))
    for i in range(start, end):
        if re.match(rf"{re.escape(key)} = ", lines[i]):
            if value is None:
                del lines[i]
            else:
                lines[i] = f"{key} = {value}"
            break
    else:
        lines.insert(start, f"{key} = {value}")
    return "\n".join(lines) + "\n"


def _load_error(tmp_path, text):
    path = tmp_path / "params.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ParameterError) as info:
        load_setup(path)
    message = str(info.value)
    assert str(path) in message
    return message


CASES = {
    # (group, key, new value text) -> parts the message must contain
    "negative area": (("cylinder", "area", "-1.0"), ["[cylinder]", "cylinder.area -1 m^2 must be a finite number > 0"]),
    "static below coulomb": (
        ("friction", "static_friction", "50.0"),
        ["static_friction 50 N must be >= coulomb_friction 64.3 N"],
    ),
    "unknown key": (("air", "colour", '"blue"'), ["unknown key 'colour'", "[air]"]),
    "missing key": (("cylinder", "stroke", None), ["missing key 'stroke'", "[cylinder]"]),
    "wrong type": (("cylinder", "area", '"big"'), ["area must be a number, got 'big'"]),
    "bool for integer": (("simulation", "substeps", "true"), ["substeps must be an integer, got True"]),
    "unknown model": (("friction", "model", '"dahl"'), ["friction.model dahl must be one of lugre, continuous"]),
    "initial estimate outside bounds": (
        ("controller", "upper_bounds", "[100.0, inf, inf]"),
        ["controller.friction.sigma0 4500 must lie within the bounds [0, 100]"],
    ),
    "initial estimate below lower bound": (
        ("controller", "lower_bounds", "[0.0, 200.0, 0.0]"),
        ["controller.friction.sigma1 93.1 must lie within the bounds [200, inf]"],
    ),
    "substeps 0": (("simulation", "substeps", "0"), ["simulation.substeps 0 must be an integer in 1..10000"]),
    "negative supply": (
        ("air", "supply_pressure", "-7e5"),
        ["air.supply_pressure -700000 Pa must be a finite number > 0"],
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_validation_error(setup, tmp_path, case):
    (group, key, value), parts = CASES[case]
    text = _set(_group_text(setup, group), group, key, value)
    message = _load_error(tmp_path, text)
    for part in parts:
        assert part in message, (part, message)


def test_upper_bound_above_lower_is_checked(setup, tmp_path):
    text = _set(_group_text(setup, "controller"), "controller", "lower_bounds", "[0.0, 0.0, 5.0]")
    text = _set(text, "controller", "upper_bounds", "[inf, inf, 1.0]")
    message = _load_error(tmp_path, text)
    assert "controller.lower_bounds sigma2 5 must be <= upper_bounds 1" in message


def test_unknown_group(setup, tmp_path):
    text = _group_text(setup, "air") + "\n[motor]\npower = 1.0\n"
    message = _load_error(tmp_path, text)
    assert "unknown group [motor]" in message


def test_invalid_toml(tmp_path):
    message = _load_error(tmp_path, "[cylinder\narea = 1\n")
    assert "is not valid TOML" in message


def test_empty_file(tmp_path):
    assert "holds no parameters" in _load_error(tmp_path, "# nothing\n")


def test_unreadable_file(tmp_path):
    path = tmp_path / "missing.toml"
    with pytest.raises(ParameterError) as info:
        load_setup(path)
    assert "cannot read parameter file" in str(info.value) and str(path) in str(info.value)


def test_nan_cannot_be_written(setup):
    friction = dataclasses.replace(setup.plant.friction)
    object.__setattr__(friction, "sigma2", math.nan)  # bypass validation on purpose
    bad = setup.replace(plant=dataclasses.replace(setup.plant, friction=friction))
    with pytest.raises(ParameterError, match="NaN"):
        setup_to_toml(bad, groups=("friction",))

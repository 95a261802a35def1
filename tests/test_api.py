"""The public API (``lugretool.__all__``, docs/api.md): what it holds, and the guardrails of
python-control's ``kwargs_test.py`` and ``docstrings_test.py``: an unknown keyword raises, every
parameter is documented, and every result has ``summary()``, ``to_dict()`` and ``to_pandas()``."""

from __future__ import annotations

import inspect
import json
import re
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import lugretool

DATASETS = Path(__file__).resolve().parents[1] / "datasets"
PUBLIC = {name: getattr(lugretool, name) for name in lugretool.__all__ if name != "__version__"}
FUNCTIONS = {name: value for name, value in PUBLIC.items() if inspect.isfunction(value)}
RESULTS = [
    "FrictionIdentification",
    "ValveIdentification",
    "DynamicIdentification",
    "GreyboxIdentification",
    "SimulationResult",
    "ProtocolOutcome",
    "ReplayOutcome",
    "ReplayResult",
    "MonitorOutcome",
    "ValidationResult",
    "ValidationOutcome",
    "SweepOutcome",
    "CheckOutcome",
]


def test_the_api_has_the_entry_points_and_results():
    expected = {
        "identify_friction",
        "identify_valve",
        "identify_dynamic",
        "identify_greybox",
        "validate_logs",
        "replay_logs",
        "monitor_log",
        "simulate",
        "run_protocol",
        "run_sweep",
        "check_manifest",
        "read_log",
        "write_log",
        "load_setup",
        "save_setup",
        "preset",
        "LugretoolError",
        *RESULTS,
    }
    assert expected <= set(PUBLIC)
    assert set(lugretool.__all__) == {
        "__version__",
        *lugretool._LAZY,
        *(n for n in dir(lugretool.errors) if n.endswith("Error") and n != "_rebuilt"),
    }
    assert sorted(dir(lugretool)) == sorted(set(dir(lugretool)))  # __dir__ lists them once
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        lugretool.not_a_name  # noqa: B018


def test_import_lugretool_loads_nothing_heavy():
    """``import lugretool`` imports its errors only: the names load when first used."""
    code = "import sys, lugretool; print(sorted(m for m in sys.modules if m.startswith(('lugretool', 'numpy'))))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "['lugretool', 'lugretool.errors']"


def _required_positionals(function) -> list:
    params = inspect.signature(function).parameters.values()
    return [
        None
        for p in params
        if p.default is inspect.Parameter.empty and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
    ]


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_an_unknown_keyword_raises(name):
    """python-control's kwargs test: a misspelt keyword is an error, never silently ignored."""
    function = FUNCTIONS[name]
    kinds = {p.kind for p in inspect.signature(function).parameters.values()}
    assert inspect.Parameter.VAR_KEYWORD not in kinds, f"{name} takes **kwargs"
    with pytest.raises(TypeError, match="unexpected keyword argument 'not_a_keyword'"):
        function(*_required_positionals(function), not_a_keyword=1)


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_every_parameter_is_documented(name):
    """python-control's docstring test: each parameter of a public function is named in its
    docstring (in its Parameters section, or as ``name`` in the text)."""
    function = FUNCTIONS[name]
    doc = inspect.getdoc(function) or ""
    for parameter in inspect.signature(function).parameters:
        assert re.search(rf"(^|[\s`(,]){re.escape(parameter)}([\s`,:)]|$)", doc), f"{name}: {parameter!r} undocumented"


def test_entry_points_take_keywords_after_their_first_arguments():
    """Keyword-only after the positional ones (the logs or setup, and what every call needs)."""
    positional = {
        "identify_friction": 2,
        "identify_valve": 2,
        "identify_dynamic": 2,
        "identify_greybox": 3,
        "replay_logs": 2,
        "validate_logs": 2,
        "validate_log": 2,
        "simulate": 2,
        "run_protocol": 2,
        "run_scenario": 3,
        "run_sweep": 2,
        "check_manifest": 1,
        "read_log": 2,
    }
    for name, count in positional.items():
        params = list(inspect.signature(FUNCTIONS[name]).parameters.values())
        kinds = [p.kind for p in params]
        assert kinds[:count] == [inspect.Parameter.POSITIONAL_OR_KEYWORD] * count, name
        assert all(k == inspect.Parameter.KEYWORD_ONLY for k in kinds[count:]), name


@pytest.mark.parametrize("name", RESULTS)
def test_every_result_has_summary_to_dict_and_to_pandas(name):
    cls = PUBLIC[name]
    for method in ("summary", "to_dict", "to_pandas"):
        assert callable(getattr(cls, method, None)), f"{name}.{method}"


def test_results_give_text_json_and_a_table(tmp_path):
    """On real results: summary() is text, to_dict() goes through json.dumps, to_pandas() is a
    table with the rows of what was found."""
    friction = lugretool.identify_friction([DATASETS / "friction-sweep" / "log.mcap"], keep_undetermined=True)
    setup = lugretool.preset("sobczyk2016")
    from lugretool.sim.scenarios import tracking

    run = lugretool.simulate(setup, tracking(duration=0.5, period=setup.controller.control_period), seed=0)
    replay = lugretool.replay_logs([DATASETS / "tracking" / "log.mcap"], setup)
    validation = lugretool.validate_logs([DATASETS / "tracking" / "log.mcap"], setup, levels=("pressure",))
    for result in (friction, run, replay, next(iter(next(iter(replay.results.values())).values())), validation):
        assert isinstance(result.summary(), str) and result.summary()
        json.dumps(result.to_dict(), allow_nan=False)
        assert len(result.to_pandas()) > 0
    table = friction.to_pandas()
    assert set(table["name"]) >= {"coulomb_friction", "static_friction", "stribeck_velocity", "sigma2"}
    assert list(validation.to_pandas()["channel"]) == ["pressure_1", "pressure_2"]


def test_a_renamed_keyword_of_the_readme_still_works_with_a_warning(tmp_path):
    """``plant_file`` (the README's until 0.1.0) is ``plant`` now."""
    log = DATASETS / "valve-test" / "log.mcap"
    with pytest.warns(DeprecationWarning, match="'plant_file' is now 'plant'"):
        old = lugretool.identify_valve([log], plant_file=None, keep_undetermined=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        new = lugretool.identify_valve([log], plant=None, keep_undetermined=True)
    assert old.valve == new.valve
    with pytest.raises(TypeError, match="both 'plant_file' and its new name 'plant'"):
        lugretool.identify_valve([log], plant_file=None, plant=None)

"""Fuzzing what files say rather than how they are encoded: the values of plant files that
``validate`` scores, the parameters a log carries, the paths a rosbag2 ``metadata.yaml`` and a
check manifest name.

About 450 inputs a run (seeded mutations and hypothesis examples): 150 plant files (values out of
range, of the wrong type, missing or extra keys, or numbers scaled by up to 1e6 either way; the 50
scaled ones validated on a short log) and 12 through ``lugretool validate``; 150 stored-parameter
tables (in MCAP metadata and in CSV sidecars) through every consumer (validate, replay, identify,
grey box); 60 rosbag2 path lists, 60 manifests and 12 through ``lugretool check``. Each must work
or raise ``LugretoolError`` (on the command line: exit 0, 1 or 2 and one line, never a
traceback); a manifest broken by its paths exits 2; a fit that is undefined or below the gate
fails it. pytest turns every warning into an error, so no numpy or matplotlib warning may reach
the terminal either. Each input has a time limit (no hang); the inputs are a few kB, so memory
stays bounded."""

from __future__ import annotations

import contextlib
import copy
import json
import math
import signal
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from lugretool.check import load_manifest
from lugretool.check.manifest import ManifestError
from lugretool.cli import app
from lugretool.commands.check import manifest_inputs
from lugretool.errors import LugretoolError
from lugretool.identify.greybox import prepare_run
from lugretool.identify.plantfile import base_setup
from lugretool.logs import log_info, read_log, write_log
from lugretool.params import checked_log_parameters, load_setup, preset, setup_to_dict
from lugretool.replay.inputs import prepare_inputs
from lugretool.validate import ZERO_MEAN_CHANNELS
from lugretool.validate.runs import validate_logs, validation_setup

ROOT = Path(__file__).resolve().parents[1]
TRACKING = ROOT / "datasets" / "tracking" / "log.mcap"
#: seconds one input may take before it counts as a hang
PER_INPUT = 10.0
FUZZ = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
RUNNER = CliRunner()

#: values a hostile or careless file holds where a number is expected
HOSTILE = [0, -1, -3.0, 1e300, -1e300, 1e-300, 5e-324, math.nan, math.inf, -math.inf, "x", "", True, [], {}, [1.0]]
HOSTILE += [2**70, -(2**63), 1e9, 1e6 + 1, "inf", "nan", [math.nan] * 4, [1.0, 2.0, 3.0, 4.0, 5.0]]


class Hang(Exception):
    pass


@contextlib.contextmanager
def _time_limit(seconds: float = PER_INPUT):
    def alarm(signum, frame):
        raise Hang(f"no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@pytest.fixture(autouse=True)
def _no_stray_alarm():
    yield
    signal.setitimer(signal.ITIMER_REAL, 0)


def _answers(call) -> object:
    """``call()``'s result, or None for a LugretoolError with a message; anything else fails."""
    with _time_limit():
        try:
            return call()
        except LugretoolError as err:
            assert str(err).strip(), "an error without a message"
            return None


def _cli_ok(result, codes=(0, 1, 2)) -> None:
    assert result.exit_code in codes, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in result.output


def _leaves(data: dict, prefix: tuple = ()) -> list[tuple]:
    out = []
    for key, value in data.items():
        if isinstance(value, dict):
            out.extend(_leaves(value, (*prefix, key)))
        else:
            out.append((*prefix, key))
    return out


def _mutated(data: dict, rng: np.random.Generator, extra_groups=()) -> dict:
    """One to three edits: a leaf set to a hostile value, a key deleted, an unknown key or
    group added, a group replaced by a scalar."""
    out = copy.deepcopy(data)
    leaves = _leaves(out)
    for _ in range(int(rng.integers(1, 4))):
        kind = int(rng.integers(0, 10))
        path = leaves[int(rng.integers(0, len(leaves)))]
        node = out
        for part in path[:-1]:
            node = node.get(part, {}) if isinstance(node, dict) else {}
        if not isinstance(node, dict):
            continue
        if kind <= 6:
            node[path[-1]] = HOSTILE[int(rng.integers(0, len(HOSTILE)))]
        elif kind == 7:
            node.pop(path[-1], None)
        elif kind == 8:
            node["bogus_" + str(int(rng.integers(0, 9)))] = 1.0
        else:
            group = [*out, *extra_groups][int(rng.integers(0, len(out) + len(extra_groups)))]
            out[group] = HOSTILE[int(rng.integers(0, len(HOSTILE)))]
    return out


def _toml(data: dict) -> str:
    """TOML of ``data`` (what tomli_w cannot write, such as an empty list in a table of
    numbers, is still valid TOML; a value it refuses becomes a string)."""
    try:
        return tomli_w.dumps(data)
    except (TypeError, ValueError):
        return tomli_w.dumps(json.loads(json.dumps(data, default=str)))


@pytest.fixture(scope="module")
def short_log(tmp_path_factory) -> Path:
    """The first 1.5 s of the tracking log, with its parameters: every level of validate runs."""
    source = read_log(TRACKING)
    n = 1500
    columns = {k: np.asarray(v[:n]) for k, v in source.columns.items()}
    path = tmp_path_factory.mktemp("short") / "log.mcap"
    return write_log({"time_ns": source.time_ns[:n], **columns}, path, parameters=source.parameters)


# ------------------------------------------------------------------- validate's plants


def _scaled(data: dict, rng: np.random.Generator) -> dict:
    """One to three numbers scaled by up to 1e6 either way: plants that load, some far from any
    bench, that validate must score (or refuse) cleanly."""
    out = copy.deepcopy(data)
    numbers = [p for p in _leaves(out) if isinstance(_get(out, p), float)]
    for _ in range(int(rng.integers(1, 4))):
        path = numbers[int(rng.integers(0, len(numbers)))]
        node = out
        for part in path[:-1]:
            node = node[part]
        node[path[-1]] *= float(10.0 ** rng.uniform(-6, 6))
    return out


def _get(data: dict, path: tuple):
    for part in path:
        data = data[part]
    return data


def test_plant_files_for_validate(tmp_path, short_log):
    rng = np.random.default_rng(2212)
    base = setup_to_dict(preset("sobczyk2016"))
    plant_groups = {k: base[k] for k in ("cylinder", "air", "valve", "friction")}
    path = tmp_path / "plant.toml"
    validated = 0
    for k in range(150):
        scaled = k % 3 == 0
        data = _scaled(plant_groups, rng) if scaled else _mutated(plant_groups, rng, extra_groups=("plant", "sensors"))
        path.write_text(_toml(data))
        setup = _answers(lambda: load_setup(path))
        if setup is None or not scaled:
            continue
        validated += 1
        levels = None if validated % 4 == 0 else ("inverse", "pressure")
        outcome = _answers(
            lambda setup=setup, levels=levels: validate_logs([short_log], setup, levels=levels, min_fit=0.0)
        )
        if outcome is None:
            continue
        for result in outcome.results.values():
            for row in result.rows():
                fit = row["fit_percent"]
                assert not math.isinf(row["rmse"]) or math.isinf(fit), row  # an infinite error is never a fit
                # the tracking error has no fit (its mean is about zero) and is not gated by default
                failed = (math.isnan(fit) or fit < 0.0) and row["channel"] not in ZERO_MEAN_CHANNELS
                assert failed == any(f"{row['level']} {row['channel']} fit" in line for line in outcome.failures)
    assert validated >= 25  # enough valid plants were scored
    for k in range(12):  # and the command line: one line, exit 0, 1 or 2, no warning printed
        data = _scaled(plant_groups, rng) if k % 3 == 0 else _mutated(plant_groups, rng)
        path.write_text(_toml(data))
        with _time_limit():
            args = ["validate", str(short_log), "--plant", str(path), "--levels", "inverse,pressure"]
            _cli_ok(RUNNER.invoke(app, [*args, "--min-fit", "50"] if k % 2 else args))


# --------------------------------------------------------------- the parameters a log carries


def _consumers(log, base):
    """Every use of a log's parameters: validate, replay, identify's base and the grey box."""
    return [
        lambda: checked_log_parameters(log, base),
        lambda: validation_setup(log, base, "preset"),
        lambda: prepare_inputs(log, base),
        lambda: base_setup([log]),
        lambda: prepare_run(log, base),
    ]


def test_stored_parameters(tmp_path, short_log):
    rng = np.random.default_rng(9)
    source = read_log(short_log)
    base = preset("sobczyk2016")
    refused = 0
    for k in range(150):
        parameters = _mutated(source.parameters, rng, extra_groups=("run", "plant"))
        if k % 2:  # a CSV log: the parameters travel in a TOML sidecar (where NaN and inf can be)
            path = tmp_path / "log.csv"
            write_log(source, path)
            (tmp_path / "log.params.toml").write_text(_toml(parameters))
        else:  # an MCAP log: JSON metadata (NaN as the JSON extension Python reads)
            path = tmp_path / f"log{k}.mcap"
            try:
                write_log(source, path, parameters=json.loads(json.dumps(parameters, default=str)))
            except LugretoolError:  # (NaN and inf: not JSON; the sidecars carry them)
                continue
        log = _answers(lambda path=path: read_log(path))
        if log is None:
            continue
        answers = [_answers(call) for call in _consumers(log, base)]
        checked = answers[0] is not None
        refused += not checked
        if not checked:  # refused once, refused by every consumer: they all check first
            assert answers[1:] == [None] * 4, parameters
        if k % 25 == 0:
            with _time_limit():
                _cli_ok(RUNNER.invoke(app, ["validate", str(path), "--levels", "inverse"]))
    assert refused >= 50  # the mutations reach the checks


# ------------------------------------------------------------------- paths inside files

_NAME = st.one_of(
    st.text(alphabet=st.characters(codec="utf-8"), min_size=0, max_size=40),
    st.text(alphabet="ab/.\x00\\ \t'\"é", min_size=1, max_size=12),
    st.integers(250, 5000).map(lambda n: "x" * n + ".mcap"),
    st.integers(1, 2100).map(lambda n: "d/" * n + "f.mcap"),
    st.sampled_from(["run_0.mcap", "../run_0.mcap", "/etc/passwd", "run_0.mcap/", ".", "", "~", "*.mcap"]),
)


@pytest.fixture(scope="module")
def bag_log(tmp_path_factory) -> bytes:
    n = 50
    columns = {"time_ns": np.arange(n, dtype=np.int64) * 1_000_000, "position": np.linspace(0, 0.1, n)}
    path = tmp_path_factory.mktemp("bag") / "run_0.mcap"
    write_log(columns, path)
    return path.read_bytes()


@FUZZ
@given(names=st.lists(_NAME, min_size=1, max_size=3), quote=st.sampled_from(["", "'", '"']))
def test_rosbag2_metadata_paths(tmp_path_factory, bag_log, names, quote):
    bag = tmp_path_factory.mktemp("b") / "bag"
    bag.mkdir()
    (bag / "run_0.mcap").write_bytes(bag_log)
    lines = "".join(f"    - {quote}{name}{quote}\n" for name in names)
    (bag / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  relative_file_paths:\n" + lines, encoding="utf-8", errors="surrogateescape"
    )
    _answers(lambda: read_log(bag))
    _answers(lambda: log_info(bag))


@FUZZ
@given(
    names=st.lists(_NAME, min_size=1, max_size=3),
    option=st.sampled_from(["logs", "mapping", "plant", "controller"]),
    outside=st.booleans(),
)
def test_manifest_paths(tmp_path_factory, names, option, outside):
    d = tmp_path_factory.mktemp("m")
    (d / "run_0.mcap").write_bytes(b"")
    logs = names if option == "logs" else ["run_0.mcap"]
    options = {} if option == "logs" else {option: names[0]}
    manifest = d / "m.toml"
    entry = {"name": "e", "operation": "validate", "logs": logs, "options": options, "expect": {"x": 1.0}}
    try:
        manifest.write_text(tomli_w.dumps({"entry": [entry]}), encoding="utf-8")
    except (UnicodeEncodeError, ValueError):
        return  # (a name TOML cannot hold as text)
    entries = _answers(lambda: load_manifest(manifest, allow_outside=outside))
    if entries is not None:
        _answers(lambda: manifest_inputs(manifest, outside))
    else:
        with pytest.raises(ManifestError):  # a broken manifest, not a bad input (exit 2)
            load_manifest(manifest, allow_outside=outside)


def test_manifest_paths_on_the_command_line(tmp_path):
    """Through ``lugretool check``: a manifest broken by a path exits 2, in one line."""
    (tmp_path / "run_0.mcap").write_bytes(b"")
    rng = np.random.default_rng(4)
    names = ["a\x00b.mcap", "x" * 256, "d/" * 2100 + "f", "../../etc/passwd", "/etc/passwd", ""]
    for k in range(12):
        name = names[k % len(names)]
        key = ("logs", "mapping", "plant", "controller")[int(rng.integers(0, 4))]
        entry = {"name": "e", "operation": "validate", "logs": ["run_0.mcap"], "expect": {"x": 1.0}}
        if key == "logs":
            entry["logs"] = [name]
        else:
            entry["options"] = {key: name}
        (tmp_path / "m.toml").write_text(tomli_w.dumps({"entry": [entry]}))
        with _time_limit():
            result = RUNNER.invoke(app, ["check", str(tmp_path / "m.toml")])
        _cli_ok(result, codes=(2,))
        assert result.output.count("error:") == 1, result.output

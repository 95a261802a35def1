"""Fuzzing sweep files and scheduler addresses (issue 22, part 3).

About 960 inputs a run: 250 seeded mutations of three sweep files (values swapped for hostile
ones, keys renamed, lines deleted, duplicated or cut, bytes flipped), 150 hypothesis-built sweep
files, 40 more mutated files through the command line, 300 hypothesis addresses and 200 seeded
mutations of well-formed ones (100 of them through the command line), 8 throwaway peers on
127.0.0.1 sending mutated Dask handshakes, and 7 hostile files under a memory limit. Every sweep
file must load or raise a one-line SpecError naming it; one that loads must also give its tasks
and survive what comes after the runs (the table written to Parquet and CSV, the sensitivities,
the answer) on made-up metrics. Every address must parse or be a usage error; the command line
must exit 0, 1 or 2 with one line, no traceback. Each input has a time limit (no hang), and a
subprocess with its address space limited to what it uses after a warm-up plus
:data:`MEMORY_BOUND` loads the files that ask for a billion runs and more (the values of a
billion would need 7.45 GiB).
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import msgpack
import numpy as np
import pytest
import typer
from click.testing import CliRunner
from hostile_peers import server, time_limit
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lugretool.executor as executor_module
from lugretool.cli import app
from lugretool.commands._scheduler import scheduler_options
from lugretool.errors import LugretoolError, UsageError
from lugretool.executor import check_scheduler, executor
from lugretool.sweep.run import estimate_line, sweep_table, sweep_tasks, write_table
from lugretool.sweep.runs import Runs
from lugretool.sweep.sensitivity import answer, answer_json, sensitivity_table
from lugretool.sweep.spec import SpecError, load_spec

#: the command line as click runs it, built once (typer's test runner builds it at every call:
#: 0.2 s, most of a call that fails at once)
CLI = typer.main.get_command(app)
#: seconds one input may take before it counts as a hang
PER_INPUT = 10.0
#: most runs a fuzzed sweep file may ask for (the limit is what is fuzzed, not the machine)
RUNS = 2000
#: address space the loader may use beyond its warmed-up self [bytes]
MEMORY_BOUND = 256 << 20


def fuzz(examples: int) -> settings:
    return settings(
        max_examples=examples,
        deadline=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


@pytest.fixture(autouse=True)
def _no_stray_alarm():
    yield
    signal.setitimer(signal.ITIMER_REAL, 0)


# ------------------------------------------------------------------------------ sweep files

SEEDS = [
    """question = "tiny"
[run]
duration = 0.5
gain_set = 2
seed = 3
[grid]
gain_set = [1, 5]
sensors.cutoff_frequency = { start = 15.0, stop = 60.0, num = 3 }
"sensors.position_noise" = { start = 1e-6, stop = 1e-4, num = 2, scale = "log" }
[monte_carlo]
samples = 2
seed = 7
friction.sigma1 = { distribution = "uniform", low = 100.0, high = 200.0 }
plant.sensors.pressure_noise = { distribution = "lognormal", median = 500.0, sigma = 0.5 }
[[target]]
name = "small error"
metric = "peak_error"
max = 1.0
""",
    """[run]
scenario = "valve-test"
duration = 0.2
noise = false
[grid]
seed = [0, 1, 2]
valve.fill_1.max_flow = [0.005, 0.007]
controller.lower_bounds = [[0.0, 0.0, 0.0]]
simulation.substeps = [2, 3]
sensors.loop_delay = [0, 1]
[[target]]
name = "t"
metric = "duration"
min = 0.1
""",
    """[run]
scenario = "friction-sweep"
duration = 1.0
preset = "sobczyk2016"
[monte_carlo]
samples = 5
seed = 2016
friction.coulomb_friction = { distribution = "normal", mean = 64.3, std = 3.0 }
controller.friction.sigma1 = { distribution = "uniform", low = 90.0, high = 95.0 }
""",
]
HOSTILE_VALUES = [
    "0", "-1", "1e308", "-1e308", "inf", "-inf", "nan", "1e-320", "18446744073709551616", "9223372036854775807",
    "1_000_000_000_000", "true", '"x"', '"\\u0000"', "[]", "[[]]", "{}", "{ start = 1.0 }", "1979-05-27",
    '{ distribution = "uniform", low = -1e308, high = 1e308 }',
    '{ start = 1e-300, stop = 1e300, num = 7, scale = "log" }',
]  # fmt: skip
HOSTILE_KEYS = [
    "sensors.cutoff", "sensors", "controller.friction", "plant.plant.x", "gain_set", "seed", "samples", "\"a\\u0000b\"",
    "\"\"", "a.b.c.d.e.f.g.h.i.j", "controller.upper_bounds", "sensors.differentiator", "friction.model", "status",
]  # fmt: skip


def _mutate_spec(text: str, rng: np.random.Generator) -> bytes:
    """One to three edits of the kinds a wrong or hostile sweep file shows."""
    lines = text.splitlines()
    for _ in range(int(rng.integers(1, 4))):
        if not lines:
            break
        at = int(rng.integers(0, len(lines)))
        kind = int(rng.integers(0, 7))
        line = lines[at]
        if kind == 0 and "=" in line:  # a hostile value
            lines[at] = line.split("=", 1)[0] + "= " + HOSTILE_VALUES[int(rng.integers(0, len(HOSTILE_VALUES)))]
        elif kind == 1 and "=" in line:  # another key
            lines[at] = HOSTILE_KEYS[int(rng.integers(0, len(HOSTILE_KEYS)))] + " =" + line.split("=", 1)[1]
        elif kind == 2:  # a number inside the line replaced
            numbers = list(re.finditer(r"-?[0-9][0-9._e+-]*", line))
            if numbers:
                m = numbers[int(rng.integers(0, len(numbers)))]
                value = HOSTILE_VALUES[int(rng.integers(0, 12))]
                lines[at] = line[: m.start()] + value + line[m.end() :]
        elif kind == 3:
            del lines[at]
        elif kind == 4:
            lines.insert(at, line)
        elif kind == 5:
            lines[at] = line[: int(rng.integers(0, len(line) + 1))]
        else:  # a flipped byte
            data = bytearray("\n".join(lines).encode())
            if data:
                data[int(rng.integers(0, len(data)))] ^= 1 << int(rng.integers(0, 8))
            return bytes(data)
    return ("\n".join(lines) + "\n").encode()


def _after_the_runs(spec, out: Path) -> None:
    """What a sweep does once its runs are done, on made-up metrics: no error may come here."""
    tasks, settings = sweep_tasks(spec)
    assert len(tasks) == len(settings) == spec.runs
    estimate_line(spec.runs, Runs.of(spec).simulated, 2, "local")
    if spec.runs > 200:
        return
    rows = [
        {"status": "ok" if i % 5 else "diverged", "message": "", "peak_error": 0.01 * i, "finding.x": i % 2 == 0}
        for i in range(spec.runs)
    ]
    table = sweep_table(settings, rows)
    write_table(table, out)
    parameters = list(spec.swept)
    sensitivity_table(table, parameters, spec)
    json.loads(answer_json(spec, answer(table, parameters, spec)))


def _load(path: Path, out: Path) -> str:
    """``"ok"`` or the one-line error of a sweep file."""
    with time_limit(PER_INPUT):
        try:
            spec = load_spec(path, max_runs=RUNS)
        except SpecError as err:
            text = str(err)
            assert text.strip() and "\n" not in text and str(path) in text, text
            return text
        _after_the_runs(spec, out)
    return "ok"


def test_seeded_spec_mutations(tmp_path):
    rng = np.random.default_rng(2022)
    path = tmp_path / "spec.toml"
    outcomes = []
    for k in range(250):
        path.write_bytes(_mutate_spec(SEEDS[k % len(SEEDS)], rng))
        outcomes.append(_load(path, tmp_path / "out"))
    loaded = outcomes.count("ok")
    assert 20 <= loaded <= 230  # both kinds of outcome are exercised


_number = st.one_of(
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, 2, 5, 6, 10**6, 10**9, 2**63, 2**64, 0.5, 1e-300, 1e308]),
)
_scalar = st.one_of(_number, st.booleans(), st.text(max_size=6))
_names = st.sampled_from(
    [
        "sensors.cutoff_frequency", "sensors.position_noise", "friction.sigma1", "friction.static_friction",
        "friction.coulomb_friction", "valve.fill_1.max_flow", "valve.spool_frequency", "controller.lower_bounds",
        "controller.damping_gain", "controller.friction.sigma1", "simulation.substeps", "sensors.loop_delay",
        "sensors.differentiator", "plant.cylinder.moving_mass", "gain_set", "seed", "nope", "sensors", "a\x00b", "",
    ]
)  # fmt: skip
_range = st.fixed_dictionaries(
    {"start": _number, "stop": _number, "num": _number},
    optional={"scale": st.sampled_from(["linear", "log", "cubic"])},
)
_distribution = st.one_of(
    st.fixed_dictionaries({"distribution": st.just("uniform"), "low": _number, "high": _number}),
    st.fixed_dictionaries({"distribution": st.just("normal"), "mean": _number, "std": _number}),
    st.fixed_dictionaries(
        {"distribution": st.sampled_from(["lognormal", "beta"]), "median": _number, "sigma": _number}
    ),
)
_target = st.fixed_dictionaries(
    {"name": st.text(max_size=5), "metric": st.sampled_from(["peak_error", "status", "finding.x", "seed", "sensors"])},
    optional={"min": _number, "max": _number},
)
_spec = st.fixed_dictionaries(
    {},
    optional={
        "run": st.fixed_dictionaries(
            {"duration": st.sampled_from([0.2, 0.5, 0.001, -1.0, 1e300])},
            optional={
                "scenario": st.sampled_from(["tracking", "valve-test", "walk"]),
                "seed": _number,
                "gain_set": _number,
                "noise": st.booleans(),
                "parameters": st.sampled_from(["nope.toml", "a\x00b", "p" * 300, "../../etc/passwd"]),
            },
        ),
        "grid": st.dictionaries(_names, st.one_of(st.lists(_scalar, max_size=4), _range, _scalar), max_size=3),
        "monte_carlo": st.one_of(
            st.fixed_dictionaries({"samples": _number, "seed": _number}),
            st.fixed_dictionaries({"samples": st.integers(0, 4)}).map(lambda d: {**d, "seed": 1}),
        ).flatmap(lambda head: st.dictionaries(_names, _distribution, max_size=2).map(lambda d: {**head, **d})),
        "target": st.lists(_target, max_size=2),
    },
)


def _value(value) -> str:
    """A TOML value (inline tables and arrays, floats as TOML spells inf and nan)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON's escapes are TOML's (a lone surrogate is invalid in both)
    if isinstance(value, list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    return "{ " + ", ".join(f"{json.dumps(k)} = {_value(v)}" for k, v in value.items()) + " }"


def _toml(data: dict) -> str:
    """``data`` as a sweep file, dotted names as dotted keys."""
    lines = []
    for key, value in data.items():
        if key == "target":
            for entry in value:
                lines.append("[[target]]")
                lines.extend(f"{json.dumps(k)} = {_value(v)}" for k, v in entry.items())
            continue
        lines.append(f"[{key}]")
        for name, item in value.items():
            dotted = ".".join(json.dumps(part) for part in name.split("."))
            lines.append(f"{dotted} = {_value(item)}")
    return "\n".join(lines) + "\n"


@fuzz(150)
@given(data=_spec)
def test_random_specs(tmp_path_factory, data):
    d = tmp_path_factory.mktemp("s")
    path = d / "spec.toml"
    path.write_text(_toml(data), encoding="utf-8", errors="surrogatepass")
    _load(path, d / "out")


def _cli_ok(result, exit_codes=(0, 1, 2)) -> str:
    assert result.exit_code in exit_codes, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in result.output
    errors = [line for line in result.output.splitlines() if line.startswith("error: ")]
    assert len(errors) == (result.exit_code != 0), result.output
    return errors[0] if errors else ""


def test_cli_on_mutated_specs(tmp_path):
    """The command line on files that do not load (each gives exit 1 and one line)."""
    rng = np.random.default_rng(11)
    runner = CliRunner()
    path = tmp_path / "spec.toml"
    tried = 0
    while tried < 40:
        path.write_bytes(_mutate_spec(SEEDS[tried % len(SEEDS)], rng))
        try:
            load_spec(path, max_runs=RUNS)
            continue  # a file that loads would run its simulations: tested above on made-up metrics
        except SpecError:
            pass
        tried += 1
        with time_limit(PER_INPUT):
            args = ["sweep", str(path), "--out", str(tmp_path / "out"), "--scheduler", "serial", "--max-runs", "2000"]
            _cli_ok(runner.invoke(CLI, args), exit_codes=(1,))
        assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- memory bound

_BOUNDED = textwrap.dedent(
    """
    import json, resource, sys
    from lugretool.sweep.spec import SpecError, load_spec

    warm, bound, paths = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
    load_spec(warm)  # every code path loaded (numpy, the presets, the scenarios) before the limit
    for line in open("/proc/self/status"):
        if line.startswith("VmSize:"):
            size = int(line.split()[1]) * 1024
    resource.setrlimit(resource.RLIMIT_AS, (size + bound, size + bound))
    out = {}
    for p in paths:
        try:
            load_spec(p)
            out[p] = "loaded"
        except SpecError as err:
            out[p] = "error: " + str(err)
        except MemoryError:
            out[p] = "MemoryError"
    print(json.dumps(out))
    """
)


def test_memory_stays_bounded(tmp_path):
    files = {
        "grid-1e9": "[grid]\nsensors.cutoff_frequency = { start = 10.0, stop = 60.0, num = 1_000_000_000 }",
        "grid-1e18": "[grid]\nsensors.cutoff_frequency = { start = 1.0, stop = 2.0, num = 1_000_000_000_000_000_000 }",
        "samples-1e9": "[monte_carlo]\nsamples = 1_000_000_000\n"
        "friction.sigma1 = { distribution = 'normal', mean = 100.0, std = 1.0 }",
        "product-1e10": "[grid]\nsensors.cutoff_frequency = { start = 10.0, stop = 60.0, num = 100_000 }\n"
        "friction.sigma1 = { start = 100.0, stop = 200.0, num = 100_000 }",
        "both-1e12": "[grid]\nseed = { start = 0, stop = 1, num = 1_000_000 }\n[monte_carlo]\nsamples = 1_000_000\n"
        "friction.sigma1 = { distribution = 'uniform', low = 1.0, high = 2.0 }",
        "nested": "a = " + "[" * 100_000 + "]" * 100_000,
    }
    paths = []
    for name, text in files.items():
        p = tmp_path / f"{name}.toml"
        p.write_text(text)
        paths.append(str(p))
    paths.append("/dev/zero")
    warm = tmp_path / "warm.toml"
    warm.write_text("[run]\nduration = 0.5\n[grid]\nseed = [0, 1]\n")
    env = {**os.environ, "MALLOC_ARENA_MAX": "2"}
    r = subprocess.run(
        [sys.executable, "-c", _BOUNDED, str(warm), str(MEMORY_BOUND), *paths],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    assert all(v.startswith("error: ") for v in out.values()), out
    for name in ("grid-1e9", "grid-1e18", "samples-1e9", "product-1e10", "both-1e12"):
        assert "more than the limit of 1000000" in out[str(tmp_path / f"{name}.toml")]
    assert "not valid TOML: tables or arrays nested too deeply" in out[str(tmp_path / "nested.toml")]
    assert "/dev/zero: sweep file is a device" in out["/dev/zero"]


# ------------------------------------------------------------------------ scheduler addresses

ADDRESSES = [
    "tcp://127.0.0.1:8786", "tcp://[::1]:8786", "tcp://node-1.example:1", "local", "serial", "tcp://127.0.0.1",
    "tcp://[::1", "tcp://h:abc",
]  # fmt: skip
_address = st.one_of(
    st.text(max_size=40),
    st.text(max_size=30).map(lambda s: "tcp://" + s),
    st.builds(lambda h, p: f"tcp://{h}:{p}", st.text(max_size=12), st.integers(-5, 70000)),
    st.sampled_from(ADDRESSES),
)


def _check_address(address: str) -> bool:
    """Whether ``address`` parses; an error must be a one-line UsageError."""
    try:
        check_scheduler(address, None)
        scheduler_options(address, None)
    except UsageError as err:
        text = str(err)
        assert text and "\n" not in text and len(text) < 400 and err.exit_code == 2
        return False
    return True


@fuzz(300)
@given(address=_address)
def test_random_addresses(address):
    _check_address(address)


def _mutate_address(text: str, rng: np.random.Generator) -> str:
    chars = list(text)
    for _ in range(int(rng.integers(1, 3))):
        at = int(rng.integers(0, len(chars) + 1))
        kind = int(rng.integers(0, 3))
        pool = ":[]/.%-0123456789abc \x00\u0661"
        if kind == 0 and chars and at < len(chars):
            chars[at] = pool[int(rng.integers(0, len(pool)))]
        elif kind == 1:
            chars.insert(at, pool[int(rng.integers(0, len(pool)))])
        elif chars and at < len(chars):
            del chars[at]
    return "".join(chars)


def test_cli_on_mutated_addresses(tmp_path):
    """200 mutated addresses, 100 of them through ``sweep`` with a file that does not load: a
    malformed address is exit 2 before the file is read, a well-formed one reaches the file's
    error (exit 1); no connection is made either way."""
    spec = tmp_path / "bad.toml"
    spec.write_text("[grid]\nsensors.nope = [1.0]\n")
    rng = np.random.default_rng(8786)
    runner = CliRunner()
    codes = set()
    for k in range(200):
        address = _mutate_address(ADDRESSES[k % 3], rng)
        parses = _check_address(address)
        if k % 2:
            continue
        with time_limit(PER_INPUT):
            line = _cli_ok(runner.invoke(CLI, ["sweep", str(spec), "--scheduler", address]), exit_codes=(1, 2))
        expected = "sensors.nope is not a parameter" if parses or address in ("local", "serial") else "--scheduler"
        assert expected in line, (address, line)
        codes.add(1 if parses else 2)
    assert codes == {1, 2}


def _dask_handshake() -> bytes:
    """What a Dask server sends first: the handshake as one msgpack frame."""
    frame = msgpack.dumps({"compression": None, "python": (3, 11, 7), "pickle-protocol": 5}, use_bin_type=True)
    body = struct.pack("<QQ", 1, len(frame)) + frame
    return struct.pack("<Q", len(body)) + body


def test_peers_sending_mutated_handshakes(monkeypatch):
    """A peer that sends a damaged Dask handshake and then nothing is refused within the connect
    timeout (by the probe, or by the client's own timeout once the probe is satisfied)."""
    monkeypatch.setattr(executor_module, "CONNECT_TIMEOUT", 0.5)
    rng = np.random.default_rng(3)
    seed = _dask_handshake()
    for k in range(8):
        payload = bytearray(seed)
        for _ in range(int(rng.integers(1, 3))):
            payload[int(rng.integers(0, len(payload)))] ^= 1 << int(rng.integers(0, 8))
        if k % 4 == 0:
            payload = payload[: int(rng.integers(0, len(payload)))]
        with server("send", bytes(payload)) as address, time_limit(PER_INPUT):
            with pytest.raises(LugretoolError) as info, executor(address, tasks=2):
                pass
        text = str(info.value)
        assert address in text and "\n" not in text, text

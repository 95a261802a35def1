"""The announced cold start, and the log formats of simulate.

``needs_compile`` is checked on a small jitted function in its own module: before its first
call in a process without a cache index it needs compiling, after the call it does not, and a
second process finds the cache index the first one wrote.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool import _jit
from lugretool.cli import app
from lugretool.cli.console import COMPILING
from lugretool.logs import cdr, read_log, scan_mcap
from lugretool.params import preset
from lugretool.sim import scenarios
from lugretool.sim.run import simulate

#: slow: the notebooks, the README walk and the cold start (pyproject.toml markers)
pytestmark = pytest.mark.slow

MODULE = textwrap.dedent(
    """
    from lugretool._jit import jit, needs_compile

    @jit
    def twice(x):
        return 2.0 * x
    """
)


def test_needs_compile_sees_memory_and_cache_index(tmp_path, monkeypatch):
    (tmp_path / "coldmod.py").write_text(MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "coldmod", raising=False)
    import coldmod

    cached = _jit.CACHE and not bool(coldmod.twice._cache._cache_file._load_index())
    if cached:  # a fresh cache: nothing for this function yet
        assert _jit.needs_compile(coldmod.twice) is True
    assert coldmod.twice(1.5) == 3.0
    assert _jit.needs_compile(coldmod.twice) is False  # compiled in this process
    code = "import coldmod, sys; print(coldmod.needs_compile(coldmod.twice))"
    # the module by path, not by the working directory: CI runs with PYTHONSAFEPATH set
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.strip() == ("False" if _jit.CACHE else "True")  # the index the first process wrote


def test_uncached_function_always_needs_compile():
    import numba

    f = numba.njit(cache=False)(lambda x: x + 1)
    assert _jit.needs_compile(f) is True
    f(1)
    assert _jit.needs_compile(f) is False


def test_cli_announces_compiling_once(tmp_path, monkeypatch):
    from lugretool.cli import console

    runner = CliRunner()
    monkeypatch.setattr(console, "needs_compile", lambda command: True)
    cold = runner.invoke(app, ["simulate", "--gain-set", "1", "--duration", "1", "--out", str(tmp_path / "a")])
    assert cold.exit_code == 0, cold.output
    assert cold.stderr.count(COMPILING) == 1 and COMPILING not in cold.stdout
    monkeypatch.setattr(console, "needs_compile", lambda command: False)
    warm = runner.invoke(app, ["simulate", "--gain-set", "1", "--duration", "1", "--out", str(tmp_path / "b")])
    assert warm.exit_code == 0 and COMPILING not in warm.stderr
    # the default log is binary MCAP (ROS 2 CDR); --log-format mcap-json keeps JSON messages
    (ch,) = scan_mcap(tmp_path / "b" / "gain_set_1" / "log.mcap").channels.values()
    assert ch.message_encoding == "cdr"
    js = runner.invoke(
        app,
        ["simulate", "--gain-set", "1", "--duration", "1", "--log-format", "mcap-json", "--out", str(tmp_path / "c")],
    )
    assert js.exit_code == 0, js.output
    (ch,) = scan_mcap(tmp_path / "c" / "gain_set_1" / "log.mcap").channels.values()
    assert ch.message_encoding == "json"
    binary, text = (
        read_log(tmp_path / "b" / "gain_set_1" / "log.mcap"),
        read_log(tmp_path / "c" / "gain_set_1" / "log.mcap"),
    )
    assert binary.parameters == text.parameters and binary.parameters["run"]["gain_set"] == 1
    for k in binary.columns:
        assert binary[k].tolist() == text[k].tolist()  # same run, same seed: same samples


def test_float32_log_holds_the_float32_rounding_of_the_default_log(tmp_path):
    """--log-format mcap-float32: the same run, channels and rate; each value is the float32
    rounding of the default log's, and the records are 4 + 4 k bytes of payload instead of
    4 + 8 k (derived by hand from the CDR layout)."""
    runner = CliRunner()
    for name, fmt in (("a", "mcap"), ("b", "mcap-float32")):
        args = ["simulate", "--gain-set", "2", "--duration", "1", "--log-format", fmt, "--out", str(tmp_path / name)]
        res = runner.invoke(app, args)
        assert res.exit_code == 0, res.output
    full, single = (read_log(tmp_path / n / "gain_set_2" / "log.mcap") for n in "ab")
    assert single.time_ns.tolist() == full.time_ns.tolist() and list(single.columns) == list(full.columns)
    assert single.parameters == full.parameters
    for k in full.columns:
        expected = full[k].astype(np.float32).astype(np.float64)
        assert single[k].view(np.int64).tolist() == expected.view(np.int64).tolist(), k
    scans = [scan_mcap(tmp_path / n / "gain_set_2" / "log.mcap") for n in "ab"]
    (s64, s32) = (next(iter(s.schemas.values())).data.decode() for s in scans)
    k = len(full.columns)
    assert cdr.fixed_layout(s64).itemsize == 4 + 8 * k and cdr.fixed_layout(s32).itemsize == 4 + 4 * k


COLD_RUN = textwrap.dedent(
    """
    import sys
    import numpy as np
    import lugretool.sim.compile as split
    from lugretool.control import controller_step
    from lugretool.executor import available_cores
    from lugretool.filters import differentiate_step
    from lugretool.params import preset
    from lugretool.sim import scenarios
    from lugretool.sim.kernel import _finite_state, _quantize, _true_friction, velocity_loop_command
    from lugretool.sim.plant import plant_step
    from lugretool.sim.pressure_loop import pressure_loop_command
    from lugretool.sim.run import simulate

    def broken(claims, spool=False):
        raise SystemExit(3)

    if sys.argv[1] == "broken":
        split._SECOND_CODE = "raise SystemExit(3)"
        split.compile_second = broken
    splits = split.worth_splitting()
    result = simulate(preset("sobczyk2016"), scenarios.tracking(duration=0.5), seed=4)
    np.save(sys.argv[2], result["true_position"])
    print(available_cores(), splits)
    for f in (controller_step, velocity_loop_command, pressure_loop_command,
              plant_step, _finite_state, _quantize, _true_friction, differentiate_step):
        print(f.py_func.__name__, sum(f.stats.cache_hits.values()), len(f.overloads))
    """
)
#: compiled by the second process and loaded from the cache by the closed loop
SECOND = ("controller_step",)
#: compiled by this process before the closed loop
FIRST = ("plant_step", "_quantize")
#: compiled by whichever process gets to them first (:func:`lugretool.sim.compile._walk`)
EITHER = ("_finite_state", "_true_friction", "differentiate_step", "velocity_loop_command", "pressure_loop_command")


@pytest.mark.parametrize("second_process", ["working", "broken"])
def test_cold_compile_hands_the_controllers_over_through_the_cache(tmp_path, second_process):
    """A fresh process with an empty numba cache: on two cores the controller is compiled by a
    second process (on Linux a fork of this one) and the closed loop loads it from the cache
    (one cache hit) while this one compiles the plant's step, the sensors' other functions and
    the velocity and pressure loops going to whichever is first, each once; with one core, or
    when the second process fails, the closed loop compiles them itself. Either way the run is
    the one a warm process makes."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    script = tmp_path / "cold.py"
    script.write_text(COLD_RUN)
    out = subprocess.run(
        [sys.executable, str(script), second_process, str(tmp_path / "y.npy")],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    first_line, *rows = out.stdout.splitlines()
    cores, splits = first_line.split()
    assert splits == str(int(cores) >= 2)
    handed_over = splits == "True" and second_process == "working"
    counts = {name: (int(hits), int(overloads)) for name, hits, overloads in (row.split() for row in rows)}
    assert sorted(counts) == sorted(SECOND + FIRST + EITHER)
    for name in SECOND:
        assert counts[name] == (1 if handed_over else 0, 1), name  # loaded or compiled, once
    for name in FIRST:
        assert counts[name] == (0, 1), name  # compiled once, for the closed loop's types
    for name in EITHER:
        assert counts[name] in ((0, 1), (1, 1)) if handed_over else counts[name] == (0, 1), name
    warm = simulate(preset("sobczyk2016"), scenarios.tracking(duration=0.5), seed=4)
    assert np.load(tmp_path / "y.npy").tolist() == warm["true_position"].tolist()


def test_a_fresh_second_process_compiles_the_parts_left_to_it(tmp_path):
    """Where it cannot fork, the second process is a fresh Python (:data:`_SECOND_CODE`): given
    a claims directory where every part but the small quantizer is taken, it compiles that one
    alone into the cache."""
    from lugretool.sim import compile as split

    claims = tmp_path / "claims"
    claims.mkdir()
    for name in split.ORDER[1:]:
        (claims / name).mkdir()
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    code = split._SECOND_CODE.format(parent=split._PACKAGE_PARENT)
    subprocess.run([sys.executable, "-c", code, str(claims), "instant"], env=env, timeout=120, check=True)
    indexes = sorted(path.name.split("-")[0] for path in (tmp_path / "cache").rglob("*.nbi"))
    assert split.ORDER[0] == "_quantize" and indexes == ["kernel._quantize"]
    assert (claims / "_quantize").is_dir()


def _share_out(claims: str, trigger: str | None) -> tuple[list[str], list[str], list[str]]:
    """Both walks of :mod:`lugretool.sim.compile` over ``claims`` with parts that only record
    their name: this process's whole share runs while the second process compiles its part
    ``trigger`` (its second process given as ended: it does not wait), or after the second
    one's whole walk (``trigger`` None). Returns the parts compiled, in order, and each share."""
    from lugretool.sim import compile as split

    compiled: list[str] = []
    mine: list[str] = []

    def part(name: str, second: bool):
        def compile_() -> None:
            compiled.append(name)
            if second and name == trigger:
                mine.extend(split.compile_first(claims, parts(False), lambda: False))

        return compile_

    def parts(second: bool):
        return {name: part(name, second) for name in split.ORDER}

    theirs = split._walk(split.ORDER[::-1], claims, parts(True))
    if trigger is None:
        mine.extend(split.compile_first(claims, parts(False), lambda: True))  # (all done: no wait)
    return compiled, mine, theirs


@pytest.mark.parametrize("trigger", ["controller_step", "velocity_loop_command", None])
def test_parts_are_shared_out_once_whatever_the_interleaving(tmp_path, trigger):
    """The two processes' walks over :data:`lugretool.sim.compile.ORDER` from either end compile
    every part once between them, however far one is ahead: this process's walk while the
    second one compiles the controller (it takes no loop: they call the controller's parts), or
    once the controller is done (it takes the loop the second one has not reached), or after the
    second one's whole walk (nothing left)."""
    from lugretool.sim import compile as split

    compiled, mine, theirs = _share_out(str(tmp_path), trigger)
    assert sorted(compiled) == sorted(split.ORDER)  # each once
    assert set(mine).isdisjoint(theirs) and set(mine) | set(theirs) == set(split.ORDER)
    front = [name for name in split.ORDER if name not in (*split.AFTER_CONTROLLER, split.CONTROLLER)]
    if trigger == "controller_step":
        assert mine == front and theirs == ["controller_step", "velocity_loop_command", "pressure_loop_command"]
    elif trigger == "velocity_loop_command":
        assert mine == [*front, "pressure_loop_command"] and theirs == ["controller_step", "velocity_loop_command"]
    else:
        assert mine == [] and theirs == list(split.ORDER[::-1])
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(
        [*split.ORDER, *(name + split.DONE for name in split.ORDER)]
    )


def test_no_second_process_without_the_jit(tmp_path):
    """With NUMBA_DISABLE_JIT nothing ever compiles: ``needs_compile`` stays true, but no run
    starts a second process for it."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", NUMBA_CACHE_DIR=str(tmp_path))
    code = "import lugretool.sim.compile as c, lugretool.sim.run as r; print(r.needs_compile(), c.worth_splitting())"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split() == ["True", "False"]


@pytest.mark.skipif(not hasattr(os, "fork"), reason="os.fork exists on POSIX only (the fork path is Linux's)")
def test_the_forked_second_process_ends_at_once_on_sigterm(tmp_path, monkeypatch):
    """The fork inherits this process's signal handlers (the command line's remove its partial
    outputs, then raise): the child resets them, so SIGTERM ends it with the default action
    (killed by the signal), never through a handler of this process (which would end it with
    status 1 by way of its ``finally``)."""
    import signal
    import time

    from lugretool.sim import compile as compile_module

    monkeypatch.setattr(compile_module, "compile_second", lambda claims, spool=False: time.sleep(30))
    previous = signal.signal(signal.SIGTERM, lambda number, frame: (_ for _ in ()).throw(RuntimeError("handler")))
    try:
        pid = compile_module._fork_second(str(tmp_path))
    finally:
        signal.signal(signal.SIGTERM, previous)
    time.sleep(0.2)  # the child has reset its handlers
    os.kill(pid, signal.SIGTERM)
    _, status = os.waitpid(pid, 0)
    assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGTERM


@pytest.mark.parametrize("spool", [False, True])
def test_the_split_compiles_the_plant_step_of_the_run_s_valve_model(spool):
    """A cold run with the spool's dynamics has the split compile the plant's step with the
    spool's path (the propagators' type the closed loop passes on), not the instant valve's,
    which that run would not use; and the other way round."""
    from numba import typeof

    from lugretool.control import plant_vector
    from lugretool.sim import compile as split
    from lugretool.sim.kernel import spool_factors
    from lugretool.sim.plant import plant_step

    split.compile_parts(spool)["plant_step"]()
    rig = preset("sobczyk2016-rig")  # a 100 Hz spool
    factors = spool_factors(plant_vector(rig.plant), rig.controller.control_period, rig.simulation.substeps)
    passed = typeof(factors[0]) if spool else typeof(None)  # what the closed loop hands the step
    assert any(tuple(signature[-2:]) == (passed, passed) for signature in plant_step.overloads)

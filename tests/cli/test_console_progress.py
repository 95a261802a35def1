"""The terminal's progress: percent lines on a pipe, one bar redrawn on a terminal, the compile
notice of every command that compiles numba code.

The clock is a counter advanced by hand, so that the lines are the same on every machine.
"""

from __future__ import annotations

import importlib
import pkgutil
import types

import pytest

import lugretool
from lugretool.cli import console
from lugretool.cli.console import COMPILING, INPUT_KERNELS, KERNELS, ConsoleProgress


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_pipe_prints_the_label_then_tenths_at_most_every_two_seconds(capsys):
    """100 s of simulated time in steps of 5 s, one second of wall time each: a tenth is crossed
    every 2 steps (2 s), so every tenth is said; the phase took 20 s: its end is said too."""
    clock = Clock()
    progress = ConsoleProgress(tty=False, clock=clock, every=2.0)
    with progress.phase("simulating", 100.0, "s") as advance:
        for _ in range(20):
            clock.now += 1.0
            advance(5.0)
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "simulating"
    assert lines[1] == "simulating: 10% (10/100 s)"
    assert lines[10] == "simulating: 100% (100/100 s)"
    assert lines[11:] == ["simulating: done in 20.0 s"]


def test_pipe_skips_tenths_that_come_faster_than_the_interval(capsys):
    """Ten runs each 0.5 s apart: a line at most every 2 s, i.e. every fourth run (40 %, 80 %)."""
    clock = Clock()
    progress = ConsoleProgress(tty=False, clock=clock, every=2.0)
    with progress.phase("runs", 10, "runs") as advance:
        for _ in range(10):
            clock.now += 0.5
            advance(1)
    assert capsys.readouterr().err.splitlines() == [
        "runs",
        "runs: 40% (4/10 runs)",
        "runs: 80% (8/10 runs)",
        "runs: done in 5.0 s",
    ]


def test_a_short_phase_on_a_pipe_is_its_label_alone(capsys):
    with ConsoleProgress(tty=False, clock=Clock()).phase("writing the report", 3, "figures") as advance:
        advance(3)
    assert capsys.readouterr().err == "writing the report\n"


def test_work_of_unknown_size_says_how_long_it_took(capsys):
    clock = Clock()
    with ConsoleProgress(tty=False, clock=clock).phase("identifying", 0):
        clock.now = 3.25
    assert capsys.readouterr().err.splitlines() == ["identifying", "identifying: done in 3.2 s"]


def test_terminal_bar_shows_done_of_total_with_its_unit(capsys):
    """The bar is redrawn in place (carriage return, clear to the end of the line) and ends on
    its own line; a sweep's count reads "88/88 runs", never a bare number before the label."""
    clock = Clock()
    progress = ConsoleProgress(tty=True, clock=clock)
    with progress.phase("runs", 88, "runs") as advance:
        for _ in range(88):
            clock.now += 1.0
            advance(1)
    err = capsys.readouterr().err
    frames = err.split("\r")[1:]
    assert frames[0] == "runs [------------------------]  0/88 runs   0%\x1b[K"
    assert frames[-1] == "runs [########################] 88/88 runs 100%\x1b[K\n"
    assert "runs [############------------] 44/88 runs  50%\x1b[K" in frames
    assert err.count("\n") == 1


def test_every_kernel_named_is_a_compiled_function():
    """Each command's kernels resolve to numba dispatchers (a renamed kernel fails here)."""
    for command, paths in [*KERNELS.items(), *INPUT_KERNELS.items()]:
        assert paths, command
        for path in paths:
            module, name = path.split(":")
            kernel = getattr(importlib.import_module(module), name)
            assert hasattr(kernel, "overloads") and hasattr(kernel, "py_func"), (command, path)


def _is_dispatcher(value: object) -> bool:
    return hasattr(value, "py_func") and hasattr(value, "overloads")


def _calls(function: types.FunctionType) -> set[str]:
    """The compiled functions (``module:name``) that ``function``'s code names, directly or
    through a module (``lugre.stribeck_curve``), nested functions included."""
    found, names, codes = set(), set(), [function.__code__]
    while codes:
        code = codes.pop()
        names.update(code.co_names)
        codes.extend(c for c in code.co_consts if isinstance(c, types.CodeType))
    scope = function.__globals__
    for name in names:
        value = scope.get(name)
        candidates = [getattr(value, n, None) for n in names] if isinstance(value, types.ModuleType) else [value]
        found.update(f"{c.py_func.__module__}:{c.py_func.__name__}" for c in candidates if _is_dispatcher(c))
    return found


def test_the_tables_name_every_top_level_compiled_function():
    """Every cached compiled function of the package that no compiled function calls (it is
    called from Python: a kernel) is named in KERNELS or INPUT_KERNELS, so that ``warmup`` and
    the compile notice know it: a new kernel without an entry fails here. Its callees compile
    with it."""
    compiled = {}
    for info in pkgutil.walk_packages(lugretool.__path__, "lugretool."):
        module = importlib.import_module(info.name)
        for value in vars(module).values():
            if _is_dispatcher(value) and value.py_func.__module__ == info.name:
                compiled[f"{info.name}:{value.py_func.__name__}"] = value
    assert len(compiled) > 50  # the walk found the model, the kernels and their parts
    called = set().union(*(_calls(d.py_func) for d in compiled.values()))
    assert "lugretool.model.lugre:stribeck_curve" in called and "lugretool.sim.plant:plant_step" in called
    named = {path for paths in [*KERNELS.values(), *INPUT_KERNELS.values()] for path in paths}
    # the cubic is evaluated from Python by numpy, through its plain version (cubic_values)
    python_only = {"lugretool.model.valve:cubic"}
    top_level = {key for key in compiled if key not in called} - python_only
    assert top_level - named == set()
    assert named <= set(compiled)
    assert all(compiled[key]._cache.__class__.__name__ == "FunctionCache" for key in top_level)  # cache=True


def test_every_command_that_compiles_is_in_the_table():
    assert set(KERNELS) == {
        "simulate",
        "sweep",
        "replay",
        "monitor",
        "validate",
        "check",
        "identify friction",
        "identify valve",
        "identify dynamic",
        "identify greybox",
    }
    assert set(INPUT_KERNELS) == set(KERNELS)


@pytest.mark.parametrize("stale", [True, False])
def test_announce_compile_says_it_exactly_when_a_kernel_would_compile(monkeypatch, capsys, stale):
    import lugretool._jit

    asked = []
    monkeypatch.setattr(lugretool._jit, "needs_compile", lambda *kernels: asked.append(len(kernels)) or stale)
    console.announce_compile("validate")
    assert asked == [len(KERNELS["validate"])]
    assert capsys.readouterr().err == (COMPILING + "\n" if stale else "")


def test_an_error_inside_a_phase_ends_the_bars_line(capsys):
    with pytest.raises(RuntimeError), ConsoleProgress(tty=True, clock=Clock()).phase("replaying", 2, "runs"):
        raise RuntimeError("bad log")
    assert capsys.readouterr().err == "\rreplaying [------------------------] 0/2 runs   0%\x1b[K\n"


def test_a_status_line_inside_a_phase_goes_above_the_bar(capsys):
    """A status said while a bar is drawn (a compile the simulator announces from inside its
    phase) clears the bar's line, is a line of its own, and the bar is drawn again below it;
    after the phase, status lines are plain lines."""
    clock = Clock()
    progress = ConsoleProgress(tty=True, clock=clock)
    with progress.phase("simulating", 4, "s") as advance:
        clock.now += 1.0
        advance(1)
        progress.status("compiling the model for the valve's spool dynamics (first run only)")
    progress.status("wrote 1 file")
    err = capsys.readouterr().err
    bar_0 = "\rsimulating [------------------------] 0/4 s   0%\x1b[K"
    bar_1 = "\rsimulating [######------------------] 1/4 s  25%\x1b[K"
    said = "\r\x1b[Kcompiling the model for the valve's spool dynamics (first run only)\n"
    final = "\rsimulating [########################] 4/4 s 100%\x1b[K\n"
    assert err == bar_0 + bar_1 + said + bar_1 + final + "wrote 1 file\n"

"""A kernel compiled for some argument types still compiles for others: the simulator says so
before a run with the spool's dynamics after runs of the instant valve (two signatures of the
closed loop), where the command line, which asks for any code of the closed loop, is silent."""

from __future__ import annotations

import numpy as np

from lugretool import _jit
from lugretool.params import preset
from lugretool.progress import Progress
from lugretool.sim import run
from lugretool.sim.kernel import _quantize
from lugretool.sim.scenarios import tracking


def test_code_for_some_types_is_not_code_for_others():
    _quantize(0.25, 0.1)  # float64, float64: compiled here or loaded from the cache
    assert not _jit.needs_compile(_quantize)
    assert not _jit.needs_compile_for(_quantize, 0.5, 0.2)
    # the same function for int64 arguments: no code yet (asked, not compiled)
    assert _jit.needs_compile_for(_quantize, 1, 2)
    assert (numba_types := _quantize.typeof_pyval(1)) not in {t for sig in _quantize.overloads for t in sig}, (
        numba_types
    )


class _Said(Progress):
    def __init__(self) -> None:
        self.lines: list[str] = []

    def status(self, message: str) -> None:
        self.lines.append(message)


def _short_run(setup, progress, monkeypatch, cold_for_these_types):
    asked = []

    def stale(kernel, *args):
        asked.append(args[10])  # the spool's propagator of a substep: None for the instant valve
        return cold_for_these_types

    monkeypatch.setattr(run, "needs_compile", lambda: False)
    monkeypatch.setattr(run, "needs_compile_for", stale)
    result = run.simulate(setup, tracking(duration=0.02), noise=False, progress=progress)
    assert np.all(np.isfinite(result.data["position"]))
    return asked


def test_the_simulator_says_it_compiles_a_variant(monkeypatch):
    setup = preset("sobczyk2016")
    said = _Said()
    assert _short_run(setup, said, monkeypatch, True) == [None]
    assert said.lines == ["compiling the model for an instant valve (first run only)"]
    said = _Said()
    (factors,) = _short_run(preset("sobczyk2016-rig"), said, monkeypatch, True)  # a 100 Hz spool
    assert factors is not None
    assert said.lines == ["compiling the model for the valve's spool dynamics (first run only)"]
    said = _Said()
    _short_run(setup, said, monkeypatch, False)
    assert said.lines == []

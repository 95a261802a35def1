"""The replay's preparation done piece by piece gives the offline values bit for bit: the
differentiator with its state carried, central differences, the control grid, the schedule,
and the statistics windows. The reference of each is the offline function itself on the whole
series (:func:`lugretool.replay.prepare_inputs`, ``numpy.gradient``,
:func:`lugretool.replay.phase_windows`)."""

from __future__ import annotations

import numpy as np
import pytest

from lugretool.filters import differentiate, differentiator_coefficients
from lugretool.logs import BenchLog
from lugretool.monitor.inputs import KERNEL_INPUTS, LiveInputs, Resample, _Gradient
from lugretool.monitor.windows import LiveWindows
from lugretool.params import preset
from lugretool.replay import phase_windows, prepare_inputs
from lugretool.replay.inputs import replay_setup

SETUP = preset("sobczyk2016")
RNG = np.random.default_rng(28)


def _pieces(n: int, rng=RNG) -> list[tuple[int, int]]:
    """Cuts of 0..n into pieces of 1 to 400 samples."""
    cuts = [0]
    while cuts[-1] < n:
        cuts.append(min(n, cuts[-1] + int(rng.integers(1, 400))))
    return list(zip(cuts[:-1], cuts[1:], strict=True))


def _bits(a) -> np.ndarray:
    a = np.ascontiguousarray(a)
    return a.view(f"u{a.dtype.itemsize}")


@pytest.mark.parametrize("kind", ["backward", "lowpass"])
def test_the_differentiator_in_pieces_is_the_differentiator_over_the_series(kind):
    positions = 0.1 * np.sin(np.linspace(0.0, 20.0, 5000)) + 1e-5 * RNG.normal(size=5000)
    coefficients = differentiator_coefficients(kind, 1e-3, 24.0)
    whole = differentiate(positions, coefficients)
    state = np.zeros(4)
    parts = [differentiate(positions[a:b], coefficients, state) for a, b in _pieces(positions.size)]
    for i in range(2):
        assert np.array_equal(_bits(np.concatenate([p[i] for p in parts])), _bits(whole[i]))


def test_central_differences_in_pieces_are_numpy_gradient():
    values = np.cumsum(RNG.normal(size=3001))
    stage = _Gradient(1e-3)
    got = [stage.push(values[a:b]) for a, b in _pieces(values.size)]
    got.append(stage.finish())
    assert np.array_equal(_bits(np.concatenate(got)), _bits(np.gradient(values, 1e-3)))


def _log(n: int = 6000, jitter: bool = False, channels=(), parameters=None) -> BenchLog:
    t = np.arange(n) * 1_000_000 + 5_000_000_000
    if jitter:
        t = t + RNG.integers(-300_000, 300_000, n)
        t[0] = 5_000_000_000
    s = (t - t[0]) * 1e-9
    cols = {
        "position": 0.1 * np.sin(2 * np.pi * 0.5 * s) + 1e-5 * RNG.normal(size=n),
        "position_ref": 0.1 * np.sin(2 * np.pi * 0.5 * s + 0.01),
        "pressure_1": 3e5 + 1e4 * np.sin(s),
        "pressure_2": 2e5 + 1e4 * np.cos(s),
    }
    if "velocity" in channels:
        cols["velocity"] = np.gradient(cols["position"], 1e-3)
    if "mode" in channels:
        cols["mode"] = np.where(s < 1.0, 0.0, np.where(s < 2.5, 1.0, 2.0))
    if "estimates" in channels:  # the controller's logged estimates: they start to move at 2.2 s
        cols["sigma1_hat"] = np.where(s < 2.2, 93.1, 93.1 + (s - 2.2))
    return BenchLog(t, cols, source="pieces.mcap", parameters=parameters or {})


CASES = {
    "uniform, derived velocity, schedule given": dict(log=_log(), schedule=(1.0, 2.0)),
    "the log's velocity, its mode channel": dict(log=_log(channels=("velocity", "mode"))),
    "jittered stamps onto the grid": dict(log=_log(jitter=True, channels=("mode",)), resample=True),
    "schedule from the first change of the estimates": dict(log=_log(channels=("estimates",))),
    "the controller's schedule": dict(log=_log(12000)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_inputs_in_pieces_are_prepare_inputs(case):
    log, schedule, resample = CASES[case]["log"], CASES[case].get("schedule"), CASES[case].get("resample", False)
    setup = SETUP
    if case == "the controller's schedule":
        import dataclasses

        c = dataclasses.replace(SETUP.controller, compensation_start=3.0, adaptation_start=6.0)
        setup = dataclasses.replace(SETUP, controller=c)
    offline = prepare_inputs(log, setup, schedule=schedule)
    base, _, carried, given = replay_setup(log, setup, True, None, schedule)
    live = LiveInputs(base, given, carried, list(log.columns), log.source, resample)
    with pytest.raises(Resample) if not resample and case.startswith("jittered") else _nothing():
        for a, b in _pieces(len(log)):
            live.push(log.time_ns[a:b], {k: v[a:b] for k, v in log.columns.items()})
            assert live.ready <= len(live.time)
    live.finish()
    n = offline.time.size
    assert live.ready == n
    assert np.array_equal(_bits(live.time_ns.values), _bits(offline.time_ns))
    assert np.array_equal(_bits(live.time.values), _bits(offline.time))
    assert np.array_equal(live.modes.values, offline.modes)
    for name in KERNEL_INPUTS:
        assert np.array_equal(_bits(live.columns[name].values), _bits(offline.columns[name])), name
    assert live.setup.controller == offline.setup.controller  # the schedule it found
    assert offline.modes[0] == 0 and offline.modes[-1] == 2
    if case == "schedule from the first change of the estimates":  # sigma1_hat moves after 2.2 s
        assert live.setup.controller.adaptation_start == pytest.approx(2.2, abs=1.5e-3)


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_a_log_off_the_control_period_asks_for_the_grid():
    log = _log(jitter=True, channels=("mode",))
    base, _, carried, given = replay_setup(log, SETUP, True, None, None)
    live = LiveInputs(base, given, carried, list(log.columns), log.source)
    with pytest.raises(Resample):
        live.push(log.time_ns[:100], {k: v[:100] for k, v in log.columns.items()})


def test_windows_closed_in_pieces_are_the_replays_windows():
    """Runs of 7.3, 31 and 16.2 s in 5 s windows: the last window of each run merges or not as
    phase_windows merges it (7.3 s: a 2.3 s tail merged; 31 s: a 1 s tail merged; 16.2 s: 1.2 s)."""
    time = np.arange(0.0, 54.5, 0.01)
    modes = np.where(time < 7.3, 0, np.where(time < 38.3, 2, 1)).astype(np.int64)
    expected = phase_windows(time, modes, 5.0)
    for seed in range(5):
        windows = LiveWindows(5.0)
        got = []
        rng = np.random.default_rng(seed)
        for _, b in _pieces(time.size, rng):
            got += windows.advance(time[:b], modes[:b])
        got += windows.advance(time, modes, final=True)
        assert got == expected

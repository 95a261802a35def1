"""The protocol's logs, written on a thread while the next gain set simulates: the same bytes
as written one after the other, and nothing put in place when a run fails."""

from __future__ import annotations

import threading

import pytest

from lugretool._io import write_json
from lugretool.errors import SimulationError
from lugretool.params import preset
from lugretool.sim import protocol
from lugretool.sim.protocol import log_path, run_protocol, write_run_log
from lugretool.sim.runmetrics import run_metrics

#: three gain sets; an MCAP log of 12 s is about 2.5 MB, several 1 MiB chunks, so its chunks
#: are compressed on threads too (CSV is slower to write: shorter)
GAIN_SETS = [1, 3, 5]
DURATIONS = {"mcap": 12.0, "csv": 3.0}


@pytest.fixture(scope="module")
def setup():
    return preset("sobczyk2016")


@pytest.mark.parametrize("log_format", list(DURATIONS))
def test_overlapped_logs_are_byte_identical_to_sequential_ones(setup, tmp_path, log_format):
    """Round trip against the writers called one log at a time, in this thread, after the runs
    (gain sets 1 and 3 compress on one thread while the next simulates, 5 on all cores)."""
    outcome = run_protocol(
        setup, tmp_path / "overlapped", gain_sets=GAIN_SETS, duration=DURATIONS[log_format], log_format=log_format
    )
    expected = []
    for n in GAIN_SETS:
        directory = tmp_path / "sequential" / f"gain_set_{n}"
        expected.append(write_run_log(outcome.results[n], log_path(directory, log_format), n, log_format))
        expected.append(write_json(run_metrics(outcome.results[n], gain_set=n), directory / "metrics.json"))
    got = outcome.files[:-1]  # the last is the summary
    assert [p.relative_to(tmp_path / "overlapped") for p in got] == [
        p.relative_to(tmp_path / "sequential") for p in expected
    ]
    for a, b in zip(got, expected, strict=True):
        assert a.read_bytes() == b.read_bytes(), a
    if log_format == "csv":  # the parameter file beside each CSV log is put in place too
        for n in GAIN_SETS:
            name = f"gain_set_{n}/log.params.toml"
            assert (tmp_path / "overlapped" / name).read_bytes() == (tmp_path / "sequential" / name).read_bytes()
    assert sorted(p.name for p in (tmp_path / "overlapped").rglob(".*")) == []  # no temporary file left


def test_a_failing_gain_set_leaves_the_output_as_it_was(setup, tmp_path, monkeypatch):
    """Gain set 3 fails once gain set 1's files are written (staged): the log of an earlier run
    stays, no new file or directory appears, no temporary file is left."""
    out = tmp_path / "out"
    old = out / "gain_set_1" / "log.mcap"
    old.parent.mkdir(parents=True)
    old.write_bytes(b"an earlier run")
    staged = threading.Event()
    real_write, real_simulate = protocol._write_gain_set, protocol._simulate_gain_set

    def write(result, number, *args):
        done = real_write(result, number, *args)
        if number == 1:
            assert [p.name for p in done[2].paths] == ["log.mcap", "metrics.json"]
            staged.set()
        return done

    def simulate(task, advance=None, progress=None):
        if task[1] == 3:
            assert staged.wait(60)
            raise SimulationError("gain set 3 diverged (a failure made by the test)")
        return real_simulate(task, advance, progress)

    monkeypatch.setattr(protocol, "_write_gain_set", write)
    monkeypatch.setattr(protocol, "_simulate_gain_set", simulate)
    with pytest.raises(SimulationError, match="gain set 3 diverged"):
        run_protocol(setup, out, gain_sets=[1, 2, 3], duration=2.0)
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == ["gain_set_1", "gain_set_1/log.mcap"]
    assert old.read_bytes() == b"an earlier run"

"""A local cluster starts no more workers than the machine can (issue 22, part 2: ``--workers
100000`` hung ``sweep``, ``validate``, ``replay`` and ``simulate``): at most one per task and 4
threads or 2 processes per core, in the one executor every command goes through, and a warning
says so."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import pytest
from hostile_peers import time_limit
from typer.testing import CliRunner

import lugretool.executor as executor_module
from lugretool.cli import app
from lugretool.executor import PROCESSES_PER_CORE, THREADS_PER_CORE, executor, worker_count

ROOT = Path(__file__).resolve().parents[1]
DATASETS = ROOT / "datasets"


@pytest.fixture
def two_cores(monkeypatch):
    monkeypatch.setattr(executor_module, "available_cores", lambda: 2)


@pytest.mark.parametrize(
    "workers, tasks, threads, expected, warned",
    [
        (100_000, None, True, 2 * THREADS_PER_CORE, "a local cluster runs at most 4 threads per core (2 cores here)"),
        (
            100_000,
            None,
            False,
            2 * PROCESSES_PER_CORE,
            "a local cluster runs at most 2 worker processes per core (2 cores here)",
        ),
        (100_000, 3, True, 3, "the batch has 3 tasks"),
        (
            100_000,
            8,
            True,
            8,
            "a local cluster runs at most 4 threads per core (2 cores here) and the batch has 8 tasks",
        ),
        (5, 3, False, 3, "the batch has 3 tasks"),
        (3, None, True, 3, None),  # more workers than cores, within the cap: as asked
        (None, 10, True, 2, None),  # the default: the cores
        (None, 1, False, 1, None),
    ],
)
def test_worker_count(two_cores, caplog, workers, tasks, threads, expected, warned):
    with caplog.at_level(logging.WARNING, logger="lugretool"):
        assert worker_count(workers, tasks, threads) == expected
    messages = [r.getMessage() for r in caplog.records if r.name.startswith("lugretool")]
    if warned is None:
        assert messages == []
    else:
        assert messages == [f"{workers} workers asked for, starting {expected}: {warned}"]
    assert THREADS_PER_CORE == 4 and PROCESSES_PER_CORE == 2  # as the README and --workers say


def test_a_local_cluster_of_100000_workers_starts_the_capped_number(two_cores):
    """It hung starting them all; the cluster now has one worker per task (3), at once."""
    with time_limit(60.0), executor("local", workers=100_000, tasks=3, threads=True) as ex:
        assert (ex.scheduler, ex.workers) == ("local", 3)
        assert ex.map(abs, [-1, -2, 3]) == [1, 2, 3]


class _Stop(Exception):
    """Raised by the spy in place of starting a cluster."""


def _commands(tmp_path: Path) -> dict[str, list[str]]:
    logs = []
    for name in ("a", "b"):
        shutil.copyfile(DATASETS / "tracking" / "log.mcap", tmp_path / f"{name}.mcap")
        logs.append(str(tmp_path / f"{name}.mcap"))
    sweeps = []
    for name in ("a", "b", "c"):
        shutil.copyfile(DATASETS / "friction-sweep" / "log.mcap", tmp_path / f"sweep-{name}.mcap")
        sweeps.append(str(tmp_path / f"sweep-{name}.mcap"))
    spec = tmp_path / "spec.toml"
    spec.write_text("[run]\nduration = 0.5\n[grid]\nseed = [0, 1, 2, 3, 4, 5]\n")
    out = str(tmp_path / "out")
    return {
        "sweep": ["sweep", str(spec), "--out", out],
        "validate": ["validate", *logs],
        "replay": ["replay", *logs, "--out", out],
        "simulate": ["simulate", "--out", out, "--duration", "0.5", "--scheduler", "local"],
        "identify friction": ["identify", "friction", *sweeps, "--out", str(tmp_path / "plant.toml")],
        "check": ["check", str(DATASETS / "manifest.toml")],
    }


@pytest.mark.parametrize(
    "command, started, kind",
    [
        ("sweep", 6, "threads"),  # 6 runs
        ("validate", 2, "threads"),  # 2 logs
        ("replay", 2, "threads"),
        ("simulate", 5, "threads"),  # 5 gain sets
        ("identify friction", 3, "threads"),
        ("check", 4, "processes"),  # 8 entries, 2 processes per core
    ],
)
def test_every_command_caps_its_workers_and_says_so(two_cores, tmp_path, monkeypatch, command, started, kind):
    """Each command asks the one executor for 100000 workers; the cluster it would start is
    capped (a spy stands in for the cluster) and a warning line says why."""
    asked = []

    def spy(workers, threads=False):
        asked.append((workers, threads))
        raise _Stop

    monkeypatch.setattr(executor_module, "local_cluster", spy)
    args = _commands(tmp_path)[command]
    result = CliRunner().invoke(app, [*args, "--workers", "100000"])
    assert isinstance(result.exception, _Stop), result.output
    assert asked == [(started, kind == "threads")]
    assert f"warning: 100000 workers asked for, starting {started}: " in result.output

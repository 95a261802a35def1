"""``validate`` on one log shows its steps (reading it, each level, the closed loop as its
simulation advances), drawn from the main thread only while the validation runs on a thread of
its own, with the same result as without progress (issue 26, item 2)."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from lugretool.cli.console import ConsoleProgress
from lugretool.params import preset
from lugretool.progress import follow
from lugretool.validate.runs import validate_logs

LOG = Path(__file__).resolve().parents[2] / "datasets" / "tracking" / "log.mcap"


class Console(ConsoleProgress):
    """The terminal's progress on a pipe, every tenth said (``every`` 0) at a clock that stands
    still; notes the thread of each call."""

    def __init__(self) -> None:
        super().__init__(tty=False, clock=lambda: 0.0, every=0.0)
        self.threads: set[str] = set()

    @contextlib.contextmanager
    def phase(self, label: str, total: float, unit: str = "") -> Iterator[Callable[[float], None]]:
        with super().phase(label, total, unit) as advance:

            def noted(amount: float) -> None:
                self.threads.add(threading.current_thread().name)
                advance(amount)

            yield noted


def test_one_log_shows_its_steps_from_the_main_thread(capsys):
    console = Console()
    outcome = validate_logs([LOG], preset("sobczyk2016"), plant_label="preset sobczyk2016", progress=console)
    lines = capsys.readouterr().err.splitlines()
    # four steps: the log read (1), the inverse (2) and pressure (3) levels, and the closed loop
    # of the 16 s log, simulated in chunks of 10 s (sim.run.CHUNK_SECONDS): 3 + 10/16 = 3.625
    # (90 %), then 4; a tenth is said as it is crossed
    assert lines == [
        "validating",
        "validating: 20% (1/4 steps)",
        "validating: 50% (2/4 steps)",
        "validating: 70% (3/4 steps)",
        "validating: 90% (3/4 steps)",
        "validating: 100% (4/4 steps)",
        "validating: done in 0.0 s",
    ]
    assert console.threads == {threading.main_thread().name}
    # the same result without progress (the validation then runs on this thread)
    alone = validate_logs([LOG], preset("sobczyk2016"), plant_label="preset sobczyk2016")
    [shown], [plain] = outcome.results.values(), alone.results.values()
    assert shown.rows() == plain.rows()
    for name, level in plain.levels.items():
        for channel, values in level.predicted.items():
            np.testing.assert_array_equal(shown.levels[name].predicted[channel], values)
    assert outcome.log_sources == alone.log_sources


def test_follow_raises_the_jobs_error_here_and_returns_its_value():
    def fails(advance: Callable[[float], None]) -> None:
        advance(1.0)
        raise ValueError("bad row 3")

    console = Console()
    with pytest.raises(ValueError, match="bad row 3"):
        follow(fails, console, "job", 2)
    assert follow(lambda advance: threading.current_thread().name, console, "job", 1) != threading.main_thread().name

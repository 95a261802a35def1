"""``lugretool monitor``: the adaptive observer on a recording while it is being written."""

from __future__ import annotations

import contextlib
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, TextIO

import typer

from lugretool.cli import options
from lugretool.cli.console import announce_compile, echo, reports_errors, warn_notices
from lugretool.cli.options import IgnoreCrc, Map, MappingFile, Preset, Unit

if TYPE_CHECKING:
    from lugretool.monitor.live import LiveStatus
    from lugretool.monitor.rules import Alarm

#: fewest seconds between two redraws of the status line
REDRAW = 0.25


class ConsoleView:
    """What ``monitor`` shows on the terminal (a :class:`lugretool.monitor.MonitorView`): one
    status line redrawn in place on ``err`` when it is a terminal (time recorded, time
    processed, lag, the estimates, the mode), the phases on ``err`` and the alarms on ``out``
    as lines of their own; on a pipe or a file only the phases and alarms."""

    def __init__(self, out: TextIO, err: TextIO, clock: Callable[[], float] = time.monotonic) -> None:
        self.out = out
        self.err = err
        self.tty = bool(getattr(err, "isatty", lambda: False)())
        self.clock = clock
        self.shown = False
        self.drawn = -float("inf")

    def _clear(self) -> None:
        if self.shown:
            self.err.write("\r\x1b[2K")
            self.err.flush()
            self.shown = False

    def phase(self, message: str) -> None:
        """A line of its own on ``err``."""
        self._clear()
        self.err.write(message + "\n")
        self.err.flush()

    def alarm(self, alarm: Alarm) -> None:
        """An alarm's line on ``out``."""
        self._clear()
        self.out.write(alarm.describe() + "\n")
        self.out.flush()

    def status(self, status: LiveStatus) -> None:
        """The status line, redrawn at most every :data:`REDRAW` seconds, on a terminal only."""
        if not self.tty:
            return
        now = self.clock()
        if now - self.drawn < REDRAW:
            return
        self.drawn = now
        from lugretool.monitor.status import format_status

        width = shutil.get_terminal_size((100, 24)).columns - 1
        self.err.write("\r\x1b[2K" + format_status(status)[:width])
        self.err.flush()
        self.shown = True


@contextlib.contextmanager
def stop_on_interrupt() -> Iterator[Callable[[], bool]]:
    """While active, a first Ctrl-C (SIGINT) only asks the monitor to stop (it checks between
    polls, then uses every message read and writes the outputs); a second one goes to the
    handler before (the command's scope: partial files removed, ``KeyboardInterrupt``). On the
    main thread only; the handler before is restored after."""
    asked = [False]
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum: int, frame: Any) -> None:
        if asked[0]:
            if callable(previous):
                previous(signum, frame)
            raise KeyboardInterrupt
        asked[0] = True

    signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: asked[0]
    finally:
        signal.signal(signal.SIGINT, previous)


@reports_errors
def monitor(
    log: Annotated[
        Path, typer.Argument(metavar="LOG", help="MCAP file or rosbag2 directory being recorded (or finished).")
    ],
    out: Annotated[
        str, options.out_directory("report, replay.json, results MCAP, as replay writes them", "monitor-out")
    ] = "monitor-out",
    rules: Annotated[
        Path | None, typer.Option("--rules", help="Alarm rules (TOML), e.g. examples/monitor/rules.toml.")
    ] = None,
    alarms: Annotated[
        Path | None, typer.Option("--alarms", help="Append each alarm to this file as one JSON line, as it fires.")
    ] = None,
    idle: Annotated[
        float | None,
        typer.Option("--idle", help="Stop after this many seconds [s] without growth (default: wait)."),
    ] = None,
    controller: Annotated[Path | None, options.controller("overrides the log's own")] = None,
    plant: Annotated[Path | None, options.plant("area, mass and sensors for logs that carry none")] = None,
    preset: Preset = "sobczyk2016",
    law: options.Law = None,
    compare: options.Compare = None,
    leakage_rate: options.LeakageRate = None,
    deadzone_width: options.DeadzoneWidth = None,
    upper_bounds: options.UpperBounds = None,
    window: options.Window = 15.0,
    map_: Map = None,
    unit: Unit = None,
    mapping: MappingFile = None,
    ignore_log_parameters: options.IgnoreLogParameters = False,
    compensation_start: options.CompensationStart = None,
    adaptation_start: options.AdaptationStart = None,
    ignore_crc: IgnoreCrc = False,
    figures: options.Figures = "none",
) -> int:
    """Follow a recording while it is being written (MCAP, rosbag2), run replay's observer on
    it live, fire alarms, and write replay's outputs when it ends. Exit codes: 0 no alarm,
    1 an alarm fired or bad input, 2 bad usage, 130 Ctrl-C (outputs written)."""
    from lugretool.commands.monitor import exit_code, monitor_command, summary_lines

    announce_compile("monitor")
    with stop_on_interrupt() as asked:
        outcome = monitor_command(
            log,
            out,
            rules_file=rules,
            alarms_file=alarms,
            idle=idle,
            preset_name=preset,
            plant_file=plant,
            controller_file=controller,
            law=law,
            compare=compare,
            leakage_rate=leakage_rate,
            deadzone_width=deadzone_width,
            upper_bounds=upper_bounds,
            window=window,
            mapping=map_ or [],
            units=unit or [],
            mapping_file=mapping,
            use_log_parameters=not ignore_log_parameters,
            compensation_start=compensation_start,
            adaptation_start=adaptation_start,
            ignore_crc=ignore_crc,
            figures=figures,
            view=ConsoleView(sys.stdout, sys.stderr),
            stop=asked,
        )
    warn_notices(outcome.notices)
    for line in summary_lines(outcome, log):
        echo(line)
    echo(f"wrote {len(outcome.files)} files under {out}")
    return exit_code(outcome)

"""What a monitor shows on a terminal: one status line redrawn in place on a TTY (time
recorded, time processed, lag, the estimates, the mode), the phases and alarms as lines of their
own; on a pipe or a file only the phases and alarms, one per line."""

from __future__ import annotations

import shutil
import time
from typing import TextIO

from lugretool.monitor.live import LiveStatus
from lugretool.monitor.rules import Alarm
from lugretool.monitor.run import MonitorView
from lugretool.replay.schedule import MODE_NAMES

#: fewest seconds between two redraws of the status line
REDRAW = 0.25
UNITS = {"sigma0_hat": "N/m", "sigma1_hat": "N s/m", "sigma2_hat": "N s/m"}


def format_status(status: LiveStatus) -> str:
    """One line: recorded and processed log time [s], the lag [s], the estimates, the mode."""
    if status.recorded is None:
        return "waiting for the recording"

    def seconds(x: float | None) -> str:
        return "-" if x is None else f"{x:.1f} s"

    parts = [f"recorded {seconds(status.recorded)}", f"processed {seconds(status.processed)}"]
    parts.append(f"lag {'-' if status.lag is None else f'{status.lag:.2f} s'}")
    parts += [f"{name} {value:.5g} {UNITS[name]}" for name, value in status.estimates.items()]
    if status.mode is not None:
        parts.append(MODE_NAMES.get(status.mode, str(status.mode)))  # type: ignore[call-overload]
    if status.alarms:
        parts.append(f"{status.alarms} alarm{'s' if status.alarms > 1 else ''}")
    return " | ".join(parts)


class ConsoleView(MonitorView):
    """The status line on ``err`` when it is a terminal; phases on ``err``, alarms on ``out``."""

    def __init__(self, out: TextIO, err: TextIO, clock=time.monotonic):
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
        self._clear()
        self.err.write(message + "\n")
        self.err.flush()

    def alarm(self, alarm: Alarm) -> None:
        self._clear()
        self.out.write(alarm.describe() + "\n")
        self.out.flush()

    def status(self, status: LiveStatus) -> None:
        if not self.tty:
            return
        now = self.clock()
        if now - self.drawn < REDRAW:
            return
        self.drawn = now
        width = shutil.get_terminal_size((100, 24)).columns - 1
        self.err.write("\r\x1b[2K" + format_status(status)[:width])
        self.err.flush()
        self.shown = True

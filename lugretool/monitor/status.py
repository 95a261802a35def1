"""The monitor's status line: time recorded, time processed, lag, the estimates, the mode (the
command line redraws it in place on a terminal, :class:`lugretool.cli.monitor.ConsoleView`)."""

from __future__ import annotations

from lugretool.monitor.live import LiveStatus
from lugretool.replay.schedule import MODE_NAMES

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

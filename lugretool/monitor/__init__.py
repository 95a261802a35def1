"""Live monitoring: the replay's observer on a recording while it is being written, with alarms.

:func:`~lugretool.monitor.run.monitor_log` follows an MCAP file that a recorder is still writing
(or a rosbag2 directory whose splits appear over time), steps the replay kernel over each piece
that lands with its state carried across pieces, judges alarm rules
(:mod:`~lugretool.monitor.rules`) on each statistics window, and returns replay's results,
bit-identical to an offline replay of the finished recording; the outputs are written from them
by :func:`lugretool.report.replayreport.write_monitor_report`.

The package: :mod:`~lugretool.monitor.follow` (complete records of a growing file),
:mod:`~lugretool.monitor.stream` (mapped, aligned signals), :mod:`~lugretool.monitor.inputs`
(the control grid, derivatives and modes, piece by piece), :mod:`~lugretool.monitor.windows`
(statistics windows as they close), :mod:`~lugretool.monitor.live` (the kernel, and the check
against the offline replay at the end), :mod:`~lugretool.monitor.rules`,
:mod:`~lugretool.monitor.run` (the loop), :mod:`~lugretool.monitor.status` (the status line)
and :mod:`~lugretool.monitor.record` (a finished log written out as a recorder writes it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

#: public name -> module of this package; imported when first used, so that
#: ``python -m lugretool.monitor.record`` (a recorder played back) starts without the observer
_NAMES = {
    "Alarm": "rules",
    "LiveReplay": "live",
    "LiveStatus": "live",
    "MonitorOutcome": "run",
    "MonitorView": "run",
    "Rule": "rules",
    "SILENT": "run",
    "load_rules": "rules",
    "monitor_log": "run",
    "parse_rules": "rules",
}

__all__ = [
    "SILENT",
    "Alarm",
    "LiveReplay",
    "LiveStatus",
    "MonitorOutcome",
    "MonitorView",
    "Rule",
    "load_rules",
    "monitor_log",
    "parse_rules",
]


def __getattr__(name: str) -> Any:
    if name not in _NAMES:
        raise AttributeError(f"module 'lugretool.monitor' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f"lugretool.monitor.{_NAMES[name]}"), name)


if TYPE_CHECKING:  # what type checkers and editors see
    from lugretool.monitor.live import LiveReplay, LiveStatus
    from lugretool.monitor.rules import Alarm, Rule, load_rules, parse_rules
    from lugretool.monitor.run import SILENT, MonitorOutcome, MonitorView, monitor_log

"""Reports: the pages, figures and files written from the results of the library.

The domain functions return results and write no report; the commands (and a script) write
them with these writers, each from a result::

    outcome = lugretool.replay_logs(logs, setup)
    lugretool.report.write_replay_report(outcome, "replay-out")

The writers are imported when first used.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> module of this package
_WRITERS = {
    "write_friction_report": "identifyreport",
    "write_valve_report": "valvereport",
    "write_dynamic_report": "dynamicreport",
    "write_greybox_report": "dynamicreport",
    "write_simulation_report": "simreport",
    "write_protocol_report": "simreport",
    "write_replay_report": "replayreport",
    "write_monitor_report": "replayreport",
    "write_validation_report": "validatereport",
    "write_sweep_report": "sweepreport",
}

__all__ = list(_WRITERS)


def __getattr__(name: str) -> Any:
    if name not in _WRITERS:
        raise AttributeError(f"module 'lugretool.report' has no attribute {name!r}")
    return getattr(importlib.import_module(f"lugretool.report.{_WRITERS[name]}"), name)

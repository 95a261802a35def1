"""Shared fixtures: the sobczyk2016 preset and the valve arrays the model kernels take; and a
guard that every test leaves the process as it found it."""

from __future__ import annotations

import logging
import os
import signal
import sys
import warnings

# imports that change process-wide state themselves, done before the first snapshot of it
# (_process_state_restored): distributed sets its loggers' levels, scipy.signal and plotly add
# warnings filters
import distributed  # noqa: F401
import numpy as np
import plotly.offline  # noqa: F401
import pytest
import scipy.signal  # noqa: F401
from threadpoolctl import threadpool_info

from lugretool.params import preset


@pytest.fixture(scope="session")
def setup():
    """The ``sobczyk2016`` preset (every value of docs/model.md)."""
    return preset("sobczyk2016")


@pytest.fixture(scope="session")
def valve_arrays(setup):
    """(max_flow (4,), pressure_coefficients (4, 4), command_coefficients (4, 4)) of the preset,
    rows in the order of ``lugretool.model.valve.PROCESSES``."""
    processes = setup.plant.valve.processes
    max_flow = np.array([p.max_flow for p in processes], dtype=np.float64)
    pressure = np.array([p.pressure_cubic for p in processes], dtype=np.float64)
    command = np.array([p.command_cubic for p in processes], dtype=np.float64)
    return max_flow, pressure, command


@pytest.fixture(scope="session")
def cluster_address():
    """The ``tcp://`` address of a real two-process Dask LocalCluster (lugretool's ``local``
    scheduler), started once for the whole session and shared by the scheduler tests."""
    from lugretool.executor import executor

    with executor("local", workers=2) as ex:
        yield ex.address


# Hypothesis imports its patch writer (and libcst) only when a property fails; libcst's import
# emits a DeprecationWarning, which ``-W error`` would turn into an internal error that hides the
# failing example. Import it once here, with that warning silenced.
with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    try:
        import hypothesis.extra._patching  # noqa: F401
    except ImportError:  # libcst missing: hypothesis then skips the patch
        pass


_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _process_state() -> dict:
    """What library code must never leave changed: warnings filters, signal handlers, the
    environment, the levels and handlers of the loggers, the standard streams and the thread
    pools' sizes (BLAS, OpenMP)."""
    loggers = {"": logging.getLogger()}
    loggers.update((name, logger) for name, logger in logging.Logger.manager.loggerDict.items())
    return {
        "warnings filters": list(warnings.filters),
        "signal handlers": {int(sig): signal.getsignal(sig) for sig in _SIGNALS},
        "os.environ": {k: v for k, v in os.environ.items() if k != "PYTEST_CURRENT_TEST"},  # (pytest's own)
        "loggers": {
            name: (logger.level, tuple(logger.handlers), logger.disabled)
            for name, logger in loggers.items()
            if isinstance(logger, logging.Logger)
        },
        "standard streams": (sys.stdout, sys.stderr),
        "thread pools": sorted((i["internal_api"], i["prefix"], i["num_threads"]) for i in threadpool_info()),
    }


@pytest.fixture(autouse=True)
def _process_state_restored():
    """Each test leaves the process-wide state as it found it (python-control's conftest checks
    the same of its warnings): library code on threads must not touch it, and the command
    line's own settings are scoped to one command. Loggers first created during the test are
    not compared (an import creates them with its own levels)."""
    before = _process_state()
    yield
    after = _process_state()
    after["loggers"] = {name: value for name, value in after["loggers"].items() if name in before["loggers"]}
    changed = {}
    for key in before:
        if before[key] != after[key]:
            if isinstance(before[key], dict):
                names = sorted(set(before[key]) | set(after[key]), key=str)
                changed[key] = [name for name in names if before[key].get(name) != after[key].get(name)]
            else:
                changed[key] = after[key]
    assert not changed, f"the test left changed: {changed}"

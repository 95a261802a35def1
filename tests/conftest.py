"""Shared fixtures: the sobczyk2016 preset and the valve arrays the model kernels take."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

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

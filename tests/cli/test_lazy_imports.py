"""What a small job imports: the command line's start, and the modules of the small jobs
(``simulate``, ``identify friction|valve``, ``replay`` and their report writers), leave the
data and plotting stack unimported; each library imports it inside the function that needs it.

Measured in a fresh interpreter (this test process has imported everything long ago). Numba
imports ``scipy`` itself (its own dependency check), so the top-level ``scipy`` package is
allowed once numba is; its subpackages are not.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

#: never imported by the modules of a small job
HEAVY = (
    "pandas",
    "pyarrow",
    "scipy.linalg",
    "scipy.optimize",
    "scipy.signal",
    "scipy.special",
    "scipy.stats",
    "scipy.integrate",
    "matplotlib",
    "plotly",
    "dask",
    "distributed",
    "bokeh",
)

#: the modules a small job runs, from the command line to the report writer
SMALL_JOBS = (
    "lugretool.commands.simulate",
    "lugretool.sim.protocol",
    "lugretool.report.simreport",
    "lugretool.logs.write",
    "lugretool.logs.mcap.samples",
    "lugretool.commands.identify",
    "lugretool.identify.friction",
    "lugretool.identify.valve",
    "lugretool.report.identifyreport",
    "lugretool.report.valvereport",
    "lugretool.commands.replay",
    "lugretool.replay",
    "lugretool.report.replayreport",
)

PROBE = """
import importlib, json, sys
before = set(sys.modules)
for name in sys.argv[1].split(","):
    importlib.import_module(name)
print(json.dumps(sorted(set(sys.modules) - before)))
"""


def _imported(*modules: str) -> set[str]:
    root = str(Path(__file__).resolve().parents[2])
    done = subprocess.run(
        [sys.executable, "-c", PROBE, ",".join(modules)],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
        env={"PYTHONPATH": root, "PATH": ""},
    )
    return set(json.loads(done.stdout))


def test_the_command_line_starts_without_numpy_or_numba():
    imported = _imported("lugretool.cli.app")
    assert "typer" in imported and "lugretool.cli.simulate" in imported
    assert {"numpy", "numba", "scipy", *HEAVY} & imported == set()


def test_small_jobs_import_no_data_or_plotting_stack():
    imported = _imported("lugretool.cli.app", *SMALL_JOBS)
    assert {"numba", "lugretool.sim.kernel", "lugretool.filters.zero_phase", "lugretool.identify.mapfit"} <= imported
    assert sorted(set(HEAVY) & imported) == []

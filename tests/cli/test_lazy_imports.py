"""What a small job imports: the command line's start, and the modules of the small jobs
(``simulate``, ``identify friction|valve``, ``replay`` and their report writers), leave the
data and plotting stack unimported; each library imports it inside the function that needs it.
``identify friction`` and ``identify valve``, run on the shipped logs, import neither
``scipy.signal`` nor ``scipy.stats``.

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


JOBS = """
import json, sys
from lugretool import _cache
from lugretool.cli.app import app
_cache.configure_cache()
for args in json.loads(sys.argv[1]):
    app(args, standalone_mode=False)
    print(json.dumps(sorted(sys.modules)))
"""

DATASETS = Path(__file__).resolve().parents[2] / "datasets"


def test_identify_friction_and_valve_on_the_shipped_logs_leave_scipy_signal_and_stats_out(tmp_path):
    """Run, not only imported: both identifications, one after the other in one fresh process,
    filter with lugretool's own IIR filters (no ``scipy.signal``, whose import is about a
    second) and take Student's t from ``scipy.special`` (no ``scipy.stats``). The fits do use
    ``scipy.optimize``; numba's loading of a cached kernel imports ``scipy.linalg``. The command
    line converts their options without pydantic (:mod:`lugretool.cli.coercion`: its import and
    typer's adapters cost about 0.3 s). The valve fit, run first, takes its t quantile from
    lugretool (whole degrees of freedom) and leaves ``scipy.special`` out too."""
    jobs = [
        ["identify", "valve", str(DATASETS / "valve-test" / "log.mcap"), "-o", str(tmp_path / "v.toml")],
        ["identify", "friction", str(DATASETS / "friction-sweep" / "log.mcap"), "-o", str(tmp_path / "f.toml")],
    ]
    root = str(Path(__file__).resolve().parents[2])
    done = subprocess.run(
        [sys.executable, "-c", JOBS, json.dumps(jobs)],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
        env={"PYTHONPATH": root, "PATH": ""},
        cwd=tmp_path,
    )
    after_valve, imported = (set(json.loads(line)) for line in done.stdout.splitlines() if line.startswith('["'))
    assert (tmp_path / "f.toml").is_file() and (tmp_path / "v.toml").is_file()
    assert sorted(m for m in after_valve if m.startswith(("scipy.special", "scipy.optimize"))) == []
    assert {"lugretool.filters.iir", "lugretool.identify.mapfit", "scipy.optimize"} <= imported
    assert sorted(m for m in imported if m.startswith(("scipy.signal", "scipy.stats", "pydantic"))) == []


def test_small_jobs_import_no_data_or_plotting_stack():
    imported = _imported("lugretool.cli.app", *SMALL_JOBS)
    assert {"numba", "lugretool.sim.kernel", "lugretool.filters.zero_phase", "lugretool.identify.mapfit"} <= imported
    assert sorted(set(HEAVY) & imported) == []

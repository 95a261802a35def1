"""examples/ci/github-actions.yml: the CI workflow that caches the compiled kernels.

Parsed, its steps checked against each other, and its commands run here in their local
equivalent: the line that gives the sources one modification time is run on a module with a
cached numba function, and a second process then loads that function from the cache although
its source got a new time in between (a fresh checkout), as the workflow's next run would.
Without the line, numba before 0.68 compiles again (it keys the cache on the modification
time; 0.68 and later on the content). The lugretool commands it runs exist with its options.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import yaml
from typer.testing import CliRunner

from lugretool.cli.app import app

WORKFLOW = Path(__file__).resolve().parents[1] / "examples" / "ci" / "github-actions.yml"

KERNEL = """
import numba
@numba.njit(cache=True)
def twice(x):
    return 2.0 * x
"""
PROBE = "import kernel; kernel.twice(1.0); print(len(kernel.twice.stats.cache_hits))"


def _steps() -> list[dict]:
    workflow = yaml.safe_load(WORKFLOW.read_text())
    (job,) = workflow["jobs"].values()
    return job["steps"], job["env"]


def test_steps_fit_together():
    steps, env = _steps()
    assert env["NUMBA_CACHE_DIR"] == "${{ github.workspace }}/.numba-cache"
    names = [s.get("name", s.get("uses", "")) for s in steps]
    cache = next(i for i, s in enumerate(steps) if s.get("uses", "").startswith("actions/cache@"))
    assert steps[cache]["with"]["path"] == ".numba-cache"  # the NUMBA_CACHE_DIR above
    touch = next(i for i, s in enumerate(steps) if "touch -d" in s.get("run", ""))
    warmup = next(i for i, s in enumerate(steps) if s.get("run", "").startswith("lugretool warmup"))
    check = next(i for i, s in enumerate(steps) if s.get("run", "").startswith("lugretool check"))
    assert touch < cache < warmup < check, names


def _run(directory: Path, cache: Path) -> int:
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(directory)}
    done = subprocess.run(
        [sys.executable, "-c", PROBE], env=environment, capture_output=True, text=True, check=True, timeout=300
    )
    return int(done.stdout.strip())


def test_the_cache_survives_a_fresh_checkout_with_the_workflows_touch(tmp_path):
    steps, _ = _steps()
    line = next(s["run"] for s in steps if "touch -d" in s.get("run", ""))
    # the workflow finds the installed package; here it is the module's own directory
    command = re.sub(r'"\$\(python -c .*?\)"', str(tmp_path / "src"), line)
    source = tmp_path / "src" / "kernel.py"
    source.parent.mkdir()
    source.write_text(KERNEL)
    cache = tmp_path / "cache"
    subprocess.run(command, shell=True, check=True)
    assert _run(source.parent, cache) == 0  # the first run compiles
    os.utime(source)  # a fresh checkout: new modification times
    subprocess.run(command, shell=True, check=True)
    assert _run(source.parent, cache) == 1  # loaded from the cache
    os.utime(source)  # without the workflow's line: numba < 0.68 compiles again
    assert _run(source.parent, cache) == (1 if _content_keyed() else 0)
    source.write_text(KERNEL + "\n# changed\n")  # a changed source always compiles again
    subprocess.run(command, shell=True, check=True)
    assert _run(source.parent, cache) == 0


def _content_keyed() -> bool:
    """Whether this numba keys its cache on the source's content (0.68 and later)."""
    import numba

    major, minor = (int(part) for part in numba.__version__.split(".")[:2])
    return (major, minor) >= (0, 68)


def test_the_commands_it_runs_exist():
    runner = CliRunner()
    warmup = runner.invoke(app, ["warmup", "--help"])
    assert warmup.exit_code == 0 and "Compile every numba kernel" in warmup.output
    check = runner.invoke(app, ["check", "--help"])
    assert check.exit_code == 0 and "--junit" in check.output


def test_warmup_runs_every_step(tmp_path, monkeypatch):
    """Each kind of job runs once on its own tiny input and reports ok; then neither the
    simulator (for either kind of valve) nor replay has anything left to compile, and every kernel of the command line's
    tables (every top-level compiled function, tests/cli/test_console_progress.py) is compiled
    for the types the commands call it with, loaded in this process."""
    import importlib

    from numba import types

    from lugretool.cli.console import INPUT_KERNELS, KERNELS
    from lugretool.commands.warmup import warmup_command
    from lugretool.replay import needs_compile as replay_needs_compile
    from lugretool.sim.kernel import closed_loop
    from lugretool.sim.run import needs_compile

    said: list[str] = []
    steps = warmup_command(said.append)
    assert [outcome for _, _, outcome in steps] == ["ok"] * len(steps)
    assert said == [f"compiling {name}" for name, _, _ in steps] and len(steps) == 14
    assert not needs_compile() and not replay_needs_compile()
    # the simulator for both kinds of valve: the instant one (no spool factors) and the spool's
    assert sorted(isinstance(sig[10], types.NoneType) for sig in closed_loop.signatures) == [False, True]
    named = {path for paths in [*KERNELS.values(), *INPUT_KERNELS.values()] for path in paths}
    kernels = {path: getattr(importlib.import_module(path.split(":")[0]), path.split(":")[1]) for path in named}
    assert [path for path, kernel in sorted(kernels.items()) if not kernel.overloads] == []


def test_warmup_names_a_kernel_it_left_uncompiled(monkeypatch):
    """A kernel of the tables that no step compiled into the cache is named in a warning (its
    first real run would compile it); none, no warning."""
    import lugretool._jit
    import lugretool.commands.warmup

    monkeypatch.setattr(lugretool.commands.warmup, "warmup_command", lambda say: [("replay", 0.5, "ok")])
    stale = {"replay_kernel"}
    monkeypatch.setattr(lugretool._jit, "needs_compile", lambda kernel: kernel.py_func.__name__ in stale)
    result = CliRunner().invoke(app, ["warmup"])
    assert result.exit_code == 0 and "replay: 0.5 s" in result.output
    assert "warning: not compiled into the cache: lugretool.replay.kernel:replay_kernel\n" in result.output
    stale.clear()
    assert "warning" not in CliRunner().invoke(app, ["warmup"]).output

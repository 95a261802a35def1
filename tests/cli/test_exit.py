"""The ``lugretool`` command spares the garbage collector's walks over numba's heap: it collects
every 50 000 allocations (not 700) while the app runs, and once the app is done,
:func:`lugretool.cli.main` freezes the collector (what is frozen is never walked again; the
process ends). Checked in a fresh interpreter, after the app ran, from an exit handler (which
runs after ``main`` has returned or raised ``SystemExit``)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

PROBE = """
import atexit, gc, sys
atexit.register(lambda: print("frozen", gc.get_freeze_count() > 0, "every", gc.get_threshold()[0]))
from lugretool.cli import main
sys.argv = ["lugretool", *sys.argv[1:]]
main()
"""


def _frozen(*args: str) -> tuple[int, str]:
    root = str(Path(__file__).resolve().parents[2])
    done = subprocess.run(
        [sys.executable, "-c", PROBE, *args],
        capture_output=True,
        text=True,
        timeout=120,
        env={"PYTHONPATH": root, "PATH": ""},
    )
    return done.returncode, done.stdout.splitlines()[-1]


def test_the_command_freezes_the_collector_after_the_app_whatever_its_exit():
    assert _frozen("--version") == (0, "frozen True every 50000")
    # a usage error (exit 2) leaves through the same door
    assert _frozen("simulate", "--no-such-option") == (2, "frozen True every 50000")

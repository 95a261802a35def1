"""Numba caching never breaks import: the cache directory falls back as documented."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lugretool import _cache


def _read_only_package(monkeypatch):
    """Make ``_cache._writable`` say False for the package directory (a read-only install)."""
    real = _cache._writable
    monkeypatch.setattr(
        _cache,
        "_writable",
        lambda d: False if _cache.PACKAGE_DIR in Path(d).parents or Path(d) == _cache.PACKAGE_DIR else real(d),
    )


def test_user_cache_dir_when_package_dir_is_read_only(monkeypatch, tmp_path):
    """A package directory that cannot be written sends the cache to ~/.cache/lugretool."""
    _read_only_package(monkeypatch)
    environ = {"XDG_CACHE_HOME": str(tmp_path)}
    assert _cache.configure_cache(environ) is True
    assert environ["NUMBA_CACHE_DIR"] == str(tmp_path / "lugretool" / "numba")


def test_a_writable_package_keeps_the_cache_beside_the_sources(monkeypatch, tmp_path):
    monkeypatch.setattr(_cache, "_writable", lambda d: True)
    environ = {"XDG_CACHE_HOME": str(tmp_path)}
    assert _cache.configure_cache(environ) is True
    assert "NUMBA_CACHE_DIR" not in environ


def test_no_cache_when_nothing_is_writable(monkeypatch):
    monkeypatch.setattr(_cache, "_writable", lambda d: False)
    environ: dict[str, str] = {}
    assert _cache.configure_cache(environ) is False
    assert environ == {}


def test_a_users_choice_is_kept(tmp_path):
    environ = {"NUMBA_CACHE_DIR": str(tmp_path)}
    assert _cache.configure_cache(environ) is True
    assert environ == {"NUMBA_CACHE_DIR": str(tmp_path)}


def test_writable_is_judged_without_writing(tmp_path):
    """``_writable`` looks at permissions: nothing appears in the directory it judges."""
    assert _cache._writable(tmp_path / "a" / "b") is True
    assert list(tmp_path.iterdir()) == []
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert _cache._writable(blocker / "numba") is False


def test_import_changes_no_environment_and_writes_nothing(tmp_path):
    """Importing the package (and its numba set-up) sets no NUMBA_CACHE_DIR and writes no probe
    file (the temporary-file functions are disabled in the child: any use of them fails)."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    code = (
        "import tempfile\n"
        "def refuse(*a, **k): raise AssertionError('a temporary file was made')\n"
        "tempfile.NamedTemporaryFile = tempfile.TemporaryFile = tempfile.mkstemp = refuse\n"
        "import os, lugretool, lugretool._jit\n"
        "print(os.environ.get('NUMBA_CACHE_DIR'), lugretool._jit.CACHE)"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["None", "True"]


def test_the_command_line_chooses_the_cache_first(monkeypatch):
    """``lugretool.cli.main`` calls :func:`lugretool._cache.configure_cache` before the command runs."""
    from lugretool import cli

    calls = []
    quiet = logging.getLogger("asyncio")
    monkeypatch.setattr(quiet, "level", quiet.level)  # main() keeps it at critical for the process
    monkeypatch.setattr(_cache, "configure_cache", lambda environ=None: calls.append("configured") or True)
    monkeypatch.setattr(sys, "argv", ["lugretool", "--version"])
    with pytest.raises(SystemExit) as exit_:
        cli.main()
    assert exit_.value.code == 0
    assert calls == ["configured"]


def test_import_works_with_an_unwritable_cache_location(tmp_path):
    """A fresh process whose cache directory cannot be created still imports and computes."""
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(blocker / "numba"))
    code = (
        "from lugretool.model.lugre import static_friction_map;print(static_friction_map(0.1, 64.3, 75.0, 0.02, 89.9))"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    # F(0.1) = 64.3 + 10.7 exp(-25) + 8.99 (docs/model.md section 7's map, by hand)
    assert abs(float(out.stdout) - (64.3 + 10.7 * 2.061153622438558e-11 + 8.99)) < 1e-9

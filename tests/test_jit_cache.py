"""Numba caching never breaks import: the cache directory falls back as documented."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from lugretool import _jit


@pytest.fixture(autouse=True)
def _keep_numba_cache_dir():
    """``_configure_cache`` sets NUMBA_CACHE_DIR itself, which monkeypatch's ``delenv`` of an
    unset variable does not undo: without this, later tests' subprocesses looked for numba's
    cache in a deleted temporary directory."""
    before = os.environ.get("NUMBA_CACHE_DIR")
    yield
    if before is None:
        os.environ.pop("NUMBA_CACHE_DIR", None)
    else:
        os.environ["NUMBA_CACHE_DIR"] = before


def test_user_cache_dir_when_package_dir_is_read_only(monkeypatch, tmp_path):
    """A package directory that cannot be written sends the cache to ~/.cache/lugretool."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    package_dir = Path(_jit.__file__).resolve().parent
    real = _jit._writable
    monkeypatch.setattr(
        _jit, "_writable", lambda d: False if package_dir in Path(d).parents or Path(d) == package_dir else real(d)
    )
    assert _jit._configure_cache() is True
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "lugretool" / "numba")


def test_no_cache_when_nothing_is_writable(monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(_jit, "_writable", lambda d: False)
    assert _jit._configure_cache() is False
    assert "NUMBA_CACHE_DIR" not in os.environ


def test_a_users_choice_is_kept(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert _jit._configure_cache() is True
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path)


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

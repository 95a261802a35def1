"""Atomic writes held back by a staging scope until it is committed (lugretool._staged)."""

from __future__ import annotations

import os
import threading

import pytest

from lugretool._io import atomic_write_bytes, atomic_write_text
from lugretool._staged import Staged
from lugretool.errors import LugretoolError


def test_staged_writes_appear_on_commit_in_order(tmp_path):
    (tmp_path / "b.txt").write_text("before")
    staged = Staged()
    with staged.active():
        atomic_write_bytes(tmp_path / "a.bin", b"\x00\x01")
        atomic_write_text(tmp_path / "b.txt", "after")
    atomic_write_text(tmp_path / "c.txt", "outside")  # not in the scope: in place at once
    assert (tmp_path / "b.txt").read_text() == "before" and not (tmp_path / "a.bin").exists()
    assert (tmp_path / "c.txt").read_text() == "outside"
    assert staged.commit() == [tmp_path / "a.bin", tmp_path / "b.txt"]
    assert (tmp_path / "a.bin").read_bytes() == b"\x00\x01" and (tmp_path / "b.txt").read_text() == "after"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin", "b.txt", "c.txt"]


def test_a_failure_in_the_scope_discards_what_it_staged(tmp_path):
    staged = Staged()
    with pytest.raises(LugretoolError, match="stop"), staged.active():
        atomic_write_bytes(tmp_path / "a.bin", b"1")
        raise LugretoolError("stop")
    assert list(tmp_path.iterdir()) == []
    staged = Staged()
    with staged.active():
        atomic_write_bytes(tmp_path / "a.bin", b"1")
    staged.discard()
    assert list(tmp_path.iterdir()) == [] and staged.commit() == []


def test_the_scope_is_the_threads_own(tmp_path):
    """A thread that did not enter the scope writes in place at once, while the scope is active."""
    staged = Staged()
    with staged.active():
        other = threading.Thread(target=atomic_write_bytes, args=(tmp_path / "other.bin", b"2"))
        other.start()
        other.join()
        atomic_write_bytes(tmp_path / "mine.bin", b"1")
    assert (tmp_path / "other.bin").read_bytes() == b"2" and not (tmp_path / "mine.bin").exists()
    staged.commit()
    assert (tmp_path / "mine.bin").read_bytes() == b"1"


def test_atomic_writes_keep_the_umask(tmp_path):
    """Files get 0o666 less the umask (as open() gives), and the umask is left as it was."""
    previous = os.umask(0o027)
    try:
        atomic_write_bytes(tmp_path / "a.bin", b"1")
        assert os.umask(0o027) == 0o027
    finally:
        os.umask(previous)
    assert (tmp_path / "a.bin").stat().st_mode & 0o777 == 0o640

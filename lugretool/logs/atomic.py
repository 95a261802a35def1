"""Atomic writes for logs: :mod:`lugretool._io` with :class:`LogError` as the error."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from lugretool._io import atomic_write_bytes
from lugretool._io import atomic_write_with as _atomic_write_with
from lugretool.errors import LogError


def atomic_write(path: str | Path, data: bytes) -> None:
    atomic_write_bytes(path, data, LogError)


def atomic_write_with(path: str | Path, write: Callable[[BinaryIO], object]) -> None:
    _atomic_write_with(path, write, LogError)

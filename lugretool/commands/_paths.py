"""What every command checks about its paths before it runs: outputs that can be written, and
no output (or an output's sidecar) that is one of its inputs.

Every error here is bad usage (exit 2). While a command runs, :func:`lugretool._io.inputs_protected`
refuses any write onto an input as well, for outputs whose names are only known while writing.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from lugretool._io import file_identity
from lugretool.errors import UsageError

#: log suffixes whose parameters travel in a ``NAME.params.toml`` beside the file
_SIDECAR_SUFFIXES = (".csv", ".tsv", ".txt")


def with_sidecars(paths: Iterable[str | Path | None]) -> list[Path]:
    """``paths`` and the parameter sidecar ``NAME.params.toml`` of each CSV/TSV/TXT log among them."""
    out: list[Path] = []
    for path in paths:
        if path is None:
            continue
        p = Path(path)
        out.append(p)
        if p.suffix.lower() in _SIDECAR_SUFFIXES:
            out.append(p.with_name(p.stem + ".params.toml"))
    return out


def refuse_inputs_as_outputs(inputs: Iterable[str | Path | None], outputs: Iterable[str | Path | None]) -> None:
    """Raise ``UsageError`` when an output, or the sidecar of an output log, is the same file
    (through symlinks or hard links) as an input or an input's sidecar."""
    known: dict = {}
    for path in with_sidecars(inputs):
        for key in file_identity(path):
            known.setdefault(key, path)
    for path in with_sidecars(outputs):
        for key in file_identity(path):
            if key in known:
                raise UsageError(
                    f"output {path} is the input {known[key]}; inputs are never overwritten: choose another output"
                )


def refuse_shared_sidecar(output: str | Path) -> None:
    """Raise ``UsageError`` when the parameter sidecar that writing the log ``output`` would
    (re)write already belongs to another log: ``a.txt`` and ``a.csv`` share ``a.params.toml``."""
    p = Path(output)
    if p.suffix.lower() not in _SIDECAR_SUFFIXES:
        return
    sidecar = p.with_name(p.stem + ".params.toml")
    if not sidecar.exists():
        return
    for suffix in _SIDECAR_SUFFIXES:
        other = p.with_suffix(suffix)
        if other.suffix.lower() != p.suffix.lower() and other.exists():
            raise UsageError(
                f"writing {p} would overwrite {sidecar}, the parameters of {other}: choose another output name"
            )


def _first_existing(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if candidate.exists() or candidate.is_symlink():
            return candidate
    return Path(".")


def _writable_place(path: Path, text: str, option: str) -> None:
    """``path`` does not exist yet or is what we write into: its nearest existing ancestor must
    be a directory we may create entries in."""
    anchor = _first_existing(path.parent if path.parent != path else path)
    if not anchor.is_dir():
        raise UsageError(f"{option} {text!r} lies under {anchor}, which is a file, not a directory")
    if not os.access(anchor, os.W_OK | os.X_OK):
        raise UsageError(f"{option} {text!r}: cannot create anything in {anchor} (permission denied)")


def output_directory(value: str | Path, option: str = "--out") -> Path:
    """The directory a command writes into, checked: not empty, not an existing file, not under
    a file, and creatable or writable."""
    text = str(value)
    if not text.strip():
        raise UsageError(f"{option} is empty; give a directory")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option} {text!r} is an existing file; expected a directory")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise UsageError(f"{option} {text!r}: cannot write into this directory (permission denied)")
        return path
    _writable_place(path, text, option)
    return path


def output_file(value: str | Path, option: str) -> Path:
    """A file a command writes, checked: not empty, not a directory, not under a file, writable."""
    text = str(value)
    if not text.strip():
        raise UsageError(f"{option} is empty; give a file name")
    path = Path(text)
    if path.is_dir():
        raise UsageError(f"{option} {text!r} is a directory; expected a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise UsageError(f"{option} {text!r}: cannot replace this file (permission denied)")
    _writable_place(path, text, option)
    return path

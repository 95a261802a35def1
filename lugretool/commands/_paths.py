"""What every command checks about its paths before it runs: outputs that can be written, and
no output (or an output's sidecar) that is one of its inputs.

Each command lists its inputs and every file it will write (inside its ``--out`` directory
too: the writers' ``*_files`` functions name them) and enters :func:`writing` before any work.
Every error here is bad usage (exit 2). While a command runs, :func:`lugretool._io.inputs_protected`
refuses any write onto an input as well.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

from lugretool._io import STDOUT, file_identity, inputs_protected, write_destination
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


def _is_pattern(path: Path) -> bool:
    return any(c in path.name for c in "*?[")


def _existing(path: Path) -> list[Path]:
    """``path``, or for a pattern (``figures/*.png``: wildcards in the last part) the existing
    files it matches (an input exists, so only those can be one)."""
    if not _is_pattern(path):
        return [path]
    try:
        return sorted(path.parent.glob(path.name)) if path.parent.is_dir() else []
    except (OSError, ValueError):
        return []


def _inside(path: Path, directory: Path) -> bool:
    try:
        resolved, root = Path(os.path.realpath(path)), Path(os.path.realpath(directory))
    except (OSError, ValueError):
        return False
    return root in resolved.parents


def refuse_inputs_as_outputs(inputs: Iterable[str | Path | None], outputs: Iterable[str | Path | None]) -> None:
    """Raise ``UsageError`` when an output, or the sidecar of an output log, is the same file
    (through symlinks or hard links) as an input or an input's sidecar, or lies inside an input
    directory (a rosbag2 recording).

    ``outputs`` may hold patterns, wildcards in the last part (``out/figures/*.png``), for
    files whose number is known only while writing; ``-`` (standard output) is never an input.
    """
    known: dict = {}
    directories: list[Path] = []
    for path in with_sidecars(inputs):
        if path.is_dir():
            directories.append(path)
        for key in file_identity(path):
            known.setdefault(key, path)
    for planned in outputs:
        if planned is None or str(planned) == STDOUT:
            continue
        for path in with_sidecars(_existing(Path(planned))):
            for key in file_identity(path):
                if key in known:
                    raise UsageError(
                        f"output {path} is the input {known[key]}; inputs are never overwritten: choose another output"
                    )
            for directory in directories:
                if _inside(path, directory):
                    raise UsageError(
                        f"output {path} lies inside the input {directory}; inputs are never changed: "
                        "choose another output"
                    )


def input_files(inputs: Iterable[str | Path | None]) -> list[Path]:
    """``inputs`` with their sidecars and, for an input directory (a rosbag2 recording), the
    files directly inside it: what :func:`writing` protects."""
    out: list[Path] = []
    for path in with_sidecars(inputs):
        out.append(path)
        if path.is_dir():
            with contextlib.suppress(OSError):
                out.extend(p for p in path.iterdir() if p.is_file())
    return out


@contextlib.contextmanager
def writing(inputs: Iterable[str | Path | None], outputs: Iterable[str | Path | None]) -> Iterator[None]:
    """Refuse an output that is an input (:func:`refuse_inputs_as_outputs`) now, before any
    work, then run the block with the inputs protected from every atomic write
    (:func:`lugretool._io.inputs_protected`)."""
    inputs = list(inputs)
    refuse_inputs_as_outputs(inputs, outputs)
    with inputs_protected(input_files(inputs)):
        yield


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


def _probe_directory(path: Path, text: str, option: str) -> None:
    """Create the missing directories of ``path`` and remove them again: a place where no
    directory can be made (``/proc/x``, a read-only mount) is refused before any work."""
    missing = [p for p in (path, *path.parents) if not (p.exists() or p.is_symlink())]
    made: list[Path] = []
    try:
        for directory in reversed(missing):
            directory.mkdir()
            made.append(directory)
    except (OSError, ValueError) as err:
        raise UsageError(
            f"{option} {text!r}: cannot create this directory: {getattr(err, 'strerror', None) or err}"
        ) from None
    finally:
        for directory in reversed(made):
            with contextlib.suppress(OSError):
                directory.rmdir()


def output_directory(value: str | Path, option: str = "--out") -> Path:
    """The directory a command writes into, checked: not empty, not an existing file, not under
    a file, and creatable or writable."""
    text = str(value)
    if not text.strip():
        raise UsageError(f"{option} is empty; give a directory")
    path = Path(text)
    try:
        exists, is_dir = path.exists(), path.is_dir()
    except (OSError, ValueError) as err:
        raise UsageError(f"{option} {text[:80]!r}: {getattr(err, 'strerror', None) or err}") from None
    if exists and not is_dir:
        raise UsageError(f"{option} {text!r} is an existing file; expected a directory")
    if is_dir:
        if not os.access(path, os.W_OK | os.X_OK):
            raise UsageError(f"{option} {text!r}: cannot write into this directory (permission denied)")
        return path
    _writable_place(path, text, option)
    _probe_directory(path, text, option)
    return path


def output_file(value: str | Path, option: str) -> Path:
    """A file a command writes, checked: not empty, not a directory, not under a file, writable.

    ``-`` is standard output; an existing device or FIFO (``/dev/null``) and ``/dev/stdout``
    are written through, never replaced (:func:`lugretool._io.write_destination`)."""
    text = str(value)
    if not text.strip():
        raise UsageError(f"{option} is empty; give a file name")
    if text == STDOUT:
        return Path(STDOUT)
    path = Path(text)
    try:
        if path.is_dir():
            raise UsageError(f"{option} {text!r} is a directory; expected a file name")
        target, through = write_destination(path, UsageError)
    except ValueError as err:
        raise UsageError(f"{option} {text[:80]!r}: {err}") from None
    if through:
        if not os.access(path, os.W_OK):
            raise UsageError(f"{option} {text!r}: cannot write to it (permission denied)")
        return path
    if target.exists() and not os.access(target, os.W_OK):
        raise UsageError(f"{option} {text!r}: cannot replace this file (permission denied)")
    _writable_place(target, text, option)
    return path

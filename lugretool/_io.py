"""Atomic output: write to a temporary file beside the target, then rename over it; bounded,
checked input: regular files only, size caps, UTF-8 and TOML errors as one-line messages.

A crash, a full disk or an exception while writing never leaves a half-written file under the
final name, and never touches an existing file there until the new one is complete. A symlink
is kept: the file it points to is replaced. What cannot be replaced by a rename is written
through instead, once the content is complete: ``-`` (standard output), a device such as
``/dev/null``, a FIFO that something reads, and ``/dev/stdout`` or any other path through
``/proc`` (:func:`write_destination`). Within
:func:`cleanup_on_signal` (the command line's), SIGTERM and SIGINT while writing remove the
hidden temporary ``.NAME.XXXX.part`` file before the process ends; only SIGKILL (or a power
cut) can leave one behind. JSON goes through :func:`write_json`,
whose :func:`json_safe` is the one sanitizer of the package.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import functools
import json
import math
import os
import signal
import stat
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from lugretool._staged import current as current_staged
from lugretool.errors import LugretoolError, UsageError

#: identities of the files the running command reads (see :func:`inputs_protected`)
_PROTECTED: contextvars.ContextVar[frozenset] = contextvars.ContextVar("protected_inputs", default=frozenset())


def file_identity(path: str | Path) -> set:
    """What makes two paths the same file: the path with every symlink resolved and, for an
    existing file, its (device, inode) pair (which also catches hard links)."""
    p = Path(path)
    keys: set = {("path", str(p.resolve()))}
    with contextlib.suppress(OSError):
        st = p.stat()
        keys.add(("inode", st.st_dev, st.st_ino))
    return keys


@contextlib.contextmanager
def inputs_protected(paths: Iterable[str | Path | None]) -> Iterator[None]:
    """While active, an atomic write to a file that is one of ``paths`` (through symlinks or
    hard links) raises :class:`UsageError` before anything is written: inputs are never
    overwritten."""
    keys: set = set()
    for path in paths:
        if path is not None and str(path):
            keys |= file_identity(path)
    token = _PROTECTED.set(_PROTECTED.get() | frozenset(keys))
    try:
        yield
    finally:
        _PROTECTED.reset(token)


def _refuse_inputs(path: Path) -> None:
    guarded = _PROTECTED.get()
    if guarded and str(path) != STDOUT and file_identity(path) & guarded:
        raise UsageError(f"refusing to write {path}: it is an input of this command (inputs are never overwritten)")


#: serializes the read of the umask where it must be set to be read (it is process-wide)
_UMASK_LOCK = threading.Lock()


def _umask() -> int:
    """The process's umask, read without changing it where the system says it (Linux's
    ``/proc/self/status``): setting and restoring it from two threads at once could leave it 0."""
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/self/status", encoding="ascii", errors="replace") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    with _UMASK_LOCK:
        mask = os.umask(0)
        os.umask(mask)
    return mask


def _temporary_beside(path: Path, error: type[LugretoolError]) -> tuple[int, Path]:
    directory = path.parent if str(path.parent) else Path(".")
    try:
        directory.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=directory)
        # mkstemp creates the file private (0600); give it the permissions open() would
        os.chmod(name, 0o666 & ~_umask())
    except OSError as err:
        raise error(f"cannot write {path}: {err.strerror or err}") from None
    return handle, Path(name)


#: the temporary files of the atomic writes in progress while :func:`cleanup_on_signal` is
#: active (None otherwise: no handler would remove them)
_LIVE: set[Path] | None = None
_SIGNALS = (signal.SIGTERM, signal.SIGINT)


def _on_signal(live: set[Path], previous: dict[int, Any], signum: int, frame: Any) -> None:
    """Remove every temporary file being written, then let the signal do what it did before."""
    for temporary in list(live):
        with contextlib.suppress(OSError):
            temporary.unlink()
    live.clear()
    old = previous.get(signum, signal.SIG_DFL)
    if callable(old):
        old(signum, frame)  # Python's SIGINT handler raises KeyboardInterrupt here
    else:
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)


@contextlib.contextmanager
def cleanup_on_signal() -> Iterator[None]:
    """While active, SIGTERM and SIGINT first remove the hidden temporary ``.NAME.XXXX.part``
    files of the atomic writes in progress (on any thread), then do what they did before (Ctrl-C
    still raises ``KeyboardInterrupt``, SIGTERM still ends the process); the previous handlers
    are restored on exit.

    The command line enters it around every command (:func:`lugretool.cli.main`); library code
    never installs a signal handler itself. Only the main thread can install one: elsewhere, and
    inside an active scope, this does nothing. A signal that is ignored stays ignored.
    """
    global _LIVE
    if threading.current_thread() is not threading.main_thread() or _LIVE is not None:
        yield
        return
    live: set[Path] = set()
    previous: dict[int, Any] = {}
    for sig in _SIGNALS:
        old = signal.getsignal(sig)
        if old != signal.SIG_IGN:
            previous[sig] = old
            signal.signal(sig, functools.partial(_on_signal, live, previous))
    _LIVE = live
    try:
        yield
    finally:
        _LIVE = None
        for signum, handler in previous.items():
            signal.signal(signum, handler)


@contextlib.contextmanager
def _cleaned_on_signal(temporary: Path, keep: bool = False) -> Iterator[None]:
    """While the block runs, ``temporary`` is among the files :func:`cleanup_on_signal` removes
    (when a scope is active); with ``keep``, also after a block that succeeded (a staged write:
    its commit or discard takes it out)."""
    live = _LIVE
    if live is None:
        yield
        return
    live.add(temporary)
    try:
        yield
    except BaseException:
        live.discard(temporary)
        raise
    if not keep:
        live.discard(temporary)


#: the output name that means standard output
STDOUT = "-"


def _through_proc(path: Path) -> bool:
    """Whether ``path``, or a symlink on the way to its file, lies in ``/proc`` (``/dev/stdout``
    is a link to ``/proc/self/fd/1``, whose own target may be a pipe, a terminal or a file the
    shell opened: renaming over any of them would not write to the stream)."""
    hop = Path(os.path.abspath(path))
    for _ in range(40):
        parent = os.path.realpath(hop.parent)
        if parent == "/proc" or parent.startswith("/proc/"):
            return True
        if not hop.is_symlink():
            return False
        hop = Path(os.path.abspath(hop.parent / os.readlink(hop)))
    return False


def write_destination(path: str | Path, error: type[LugretoolError] = LugretoolError) -> tuple[Path, bool]:
    """Where an atomic write of ``path`` goes: ``(file, through)``.

    ``through`` is True when the content must be written into the existing ``path`` rather than
    renamed over it: ``-`` (standard output), a device, a FIFO, a socket, or a path through
    ``/proc``. Otherwise ``file`` is the regular file to replace, with every symlink resolved,
    so that a symlink stays a symlink. A directory raises ``error``.
    """
    path = Path(path)
    if str(path) == STDOUT:
        return path, True
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return Path(os.path.realpath(path)), False  # (a dangling symlink: create what it names)
    except (OSError, ValueError) as err:
        raise error(f"cannot write {path}: {getattr(err, 'strerror', None) or err}") from None
    if stat.S_ISDIR(mode):
        raise error(f"cannot write {path}: it is a directory")
    if not stat.S_ISREG(mode) or _through_proc(path):
        return path, True
    return Path(os.path.realpath(path)), False


def standard_stream(path: str | Path) -> Any:
    """``sys.stdout`` or ``sys.stderr`` when ``path`` is ``-`` or names the file descriptor 1 or
    2 is open on (``/dev/stdout``, ``/proc/self/fd/2``, the terminal), else None."""
    import sys

    if str(path) == STDOUT:
        return sys.stdout
    if not (str(path).startswith(("/dev/", "/proc/")) or _through_proc(Path(path))):
        return None
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    for fd, stream in ((1, sys.stdout), (2, sys.stderr)):
        try:
            other = os.fstat(fd)
        except OSError:
            continue
        if (st.st_dev, st.st_ino) == (other.st_dev, other.st_ino):
            return stream
    return None


def _write_through(source: Path, path: Path, error: type[LugretoolError]) -> None:
    """Copy the finished temporary file ``source`` into ``path`` without replacing it: through
    ``sys.stdout``/``sys.stderr`` for ``-`` and for a path to them (in order with what was
    printed), else into ``path`` opened for appending (a device, a FIFO). A FIFO that nothing
    reads is an error, not a wait."""
    import shutil

    stream = standard_stream(path)
    with open(source, "rb") as data:
        if stream is not None:
            stream.flush()
            target = getattr(stream, "buffer", None)
            if target is None:
                stream.write(data.read().decode("utf-8", "replace"))
            else:
                shutil.copyfileobj(data, target)
                target.flush()
            return
        flags = os.O_WRONLY | os.O_APPEND | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
        try:
            fd = os.open(path, flags | getattr(os, "O_CLOEXEC", 0))
        except OSError as err:
            if err.errno == errno.ENXIO:
                raise error(f"cannot write {path}: nothing reads from it (a FIFO or socket without a reader)") from None
            raise
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        with os.fdopen(fd, "wb") as out:
            shutil.copyfileobj(data, out)


@contextlib.contextmanager
def atomic_path(path: Path, error: type[LugretoolError] = LugretoolError) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s directory; rename it to ``path`` on success.

    For writers that want a file name (matplotlib's ``savefig``). On any exception, and on
    SIGTERM or SIGINT, the temporary file is removed and ``path`` is left as it was. A symlink
    ``path`` is kept (its file is replaced); a ``path`` that cannot be renamed over is written
    through once the temporary file is complete (:func:`write_destination`).
    """
    path = Path(path)
    _refuse_inputs(path)
    target, through = write_destination(path, error)
    if through:
        try:
            handle, name = tempfile.mkstemp(prefix=".lugretool.", suffix=".part")
        except OSError as err:
            raise error(f"cannot write {path}: no temporary file: {err.strerror or err}") from None
        temporary = Path(name)
    else:
        handle, temporary = _temporary_beside(target, error)
    os.close(handle)
    staged = None if through else current_staged()
    live = _LIVE
    with _cleaned_on_signal(temporary, keep=staged is not None):
        try:
            yield temporary
            if through:
                _write_through(temporary, path, error)
                temporary.unlink()
            elif staged is not None:  # renamed by Staged.commit (lugretool._staged)
                staged.add(temporary, target, path, error, live)
            else:
                os.replace(temporary, target)
        except OSError as err:
            temporary.unlink(missing_ok=True)
            raise error(f"cannot write {path}: {err.strerror or err}") from None
        except BaseException:
            temporary.unlink(missing_ok=True)
            raise


def atomic_write_with(
    path: str | Path, write: Callable[[BinaryIO], object], error: type[LugretoolError] = LugretoolError
) -> Path:
    """Call ``write(f)`` on a temporary binary file beside ``path``, fsync it, then rename it
    onto ``path``. On any failure the temporary file is removed."""
    with atomic_path(Path(path), error) as temporary, open(temporary, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    return Path(path)


def atomic_write_bytes(path: str | Path, data: bytes, error: type[LugretoolError] = LugretoolError) -> Path:
    return atomic_write_with(path, lambda f: f.write(data), error)


def atomic_write_text(path: str | Path, text: str, error: type[LugretoolError] = LugretoolError) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"), error)


def json_safe(value: Any, infinity_as_text: bool = False) -> Any:
    """``value`` made JSON-compatible: dict keys as strings, tuples as lists, numpy scalars as
    Python numbers, and non-finite floats (JSON has none) as ``None``.

    With ``infinity_as_text``, +-inf become the strings ``"inf"``/``"-inf"`` instead, which
    :func:`lugretool.params.setup_from_dict` reads back (parameters carried by a log).
    """
    if isinstance(value, np.floating | np.integer | np.bool_):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        if infinity_as_text and math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return None
    if isinstance(value, dict):
        return {str(k): json_safe(v, infinity_as_text) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v, infinity_as_text) for v in value]
    return value


def write_json(data: Any, path: str | Path, error: type[LugretoolError] = LugretoolError) -> Path:
    """Write ``json_safe(data)`` atomically, indented, with a final newline."""
    return atomic_write_text(path, json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n", error)


# ---------------------------------------------------------------------------------- input

#: longest file name (one part of a path) and longest path a file's content may name [bytes];
#: the limits of Linux and macOS file systems (NAME_MAX, PATH_MAX)
NAME_LIMIT = 255
PATH_LIMIT = 4096


def _excerpt(text: str, limit: int = 40) -> str:
    shown = repr(text)
    return shown if len(shown) <= limit else shown[: limit - 4] + "...'"


def named_path(
    value: Any, where: str, error: type[LugretoolError] = LugretoolError, base: str | Path | None = None
) -> Path:
    """The path ``value`` that a file's content names (a manifest's logs, a rosbag2
    ``metadata.yaml``, a sweep file's parameter file), relative to ``base``, checked before the
    file system sees it: a non-empty string without NUL bytes, every part at most
    :data:`NAME_LIMIT` bytes and the whole (with ``base``) at most :data:`PATH_LIMIT`.

    Raises ``error`` whose message starts with ``where`` and quotes the start of the value.
    """
    if not isinstance(value, str) or not value:
        raise error(f"{where}: {_excerpt(str(value))} must be a non-empty file name (a string)")
    if "\x00" in value:
        raise error(f"{where}: file name {_excerpt(value)} contains a NUL byte")
    try:
        encoded = os.fsencode(value)
    except UnicodeError:
        raise error(f"{where}: file name {_excerpt(value)} cannot be encoded for this file system") from None
    longest = max(len(part) for part in encoded.split(b"/"))
    if longest > NAME_LIMIT:
        raise error(
            f"{where}: file name {_excerpt(value)} has a part of {longest} bytes; file systems allow {NAME_LIMIT}"
        )
    path = Path(value) if base is None else Path(base) / value
    size = len(os.fsencode(str(path)))
    if size > PATH_LIMIT:
        raise error(f"{where}: path {_excerpt(value)} is {size} bytes long; file systems allow {PATH_LIMIT}")
    return path


def resolved_path(path: str | Path, where: str, error: type[LugretoolError] = LugretoolError) -> Path:
    """``path`` with every symlink resolved; a loop of symlinks or an unreadable path raises
    ``error`` (naming ``where``) instead of an ``OSError`` or ``RuntimeError``."""
    try:
        return Path(path).resolve()
    except (OSError, RuntimeError, ValueError) as err:
        raise error(f"{where}: cannot resolve {_excerpt(str(path))}: {getattr(err, 'strerror', None) or err}") from None


#: largest parameter, mapping or manifest file read [bytes]
TEXT_FILE_LIMIT = 4 << 20


def open_regular(path: str | Path, error: type[LugretoolError] = LugretoolError, what: str = "file") -> int:
    """Open ``path`` for reading and return the descriptor, refusing anything but a regular
    file (a FIFO, a device such as ``/dev/zero``, a directory), also through symlinks. The open
    never blocks on a FIFO."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise error(f"{path}: cannot read {what}: {err.strerror or err}") from None
    try:
        mode = os.fstat(fd).st_mode
    except OSError as err:
        os.close(fd)
        raise error(f"{path}: cannot read {what}: {err.strerror or err}") from None
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = (
            "a directory"
            if stat.S_ISDIR(mode)
            else "a FIFO (named pipe)"
            if stat.S_ISFIFO(mode)
            else "a device"
            if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
            else "a socket"
            if stat.S_ISSOCK(mode)
            else "not a regular file"
        )
        raise error(f"{path}: {what} is {kind}; expected a regular file")
    if hasattr(os, "set_blocking"):
        os.set_blocking(fd, True)
    return fd


def ensure_regular(path: str | Path, error: type[LugretoolError] = LugretoolError, what: str = "file") -> None:
    """Raise ``error`` unless ``path`` is a readable regular file (see :func:`open_regular`)."""
    os.close(open_regular(path, error, what))


def read_bytes_checked(
    path: str | Path, limit: int | None = None, error: type[LugretoolError] = LugretoolError, what: str = "file"
) -> bytes:
    """The bytes of the regular file ``path``; a file larger than ``limit`` bytes is refused
    before it is read."""
    fd = open_regular(path, error, what)
    with os.fdopen(fd, "rb") as f:
        try:
            size = os.fstat(f.fileno()).st_size
            if limit is not None and size > limit:
                raise error(f"{path}: {what} of {size} bytes is larger than the {limit}-byte limit")
            data = f.read(size + 1 if limit is None else min(size, limit) + 1)
        except OSError as err:
            raise error(f"{path}: cannot read {what}: {err.strerror or err}") from None
    if limit is not None and len(data) > limit:
        raise error(f"{path}: {what} is larger than the {limit}-byte limit")
    return data


def read_text_checked(
    path: str | Path, limit: int = TEXT_FILE_LIMIT, error: type[LugretoolError] = LugretoolError, what: str = "file"
) -> str:
    """UTF-8 text of a regular file of at most ``limit`` bytes; errors name the byte offset."""
    data = read_bytes_checked(path, limit, error, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data[: err.start].count(b"\n") + 1
        raise error(f"{path}: {what} is not UTF-8 text (byte {err.start}, line {line}: {err.reason})") from None


def read_toml(
    path: str | Path, limit: int = TEXT_FILE_LIMIT, error: type[LugretoolError] = LugretoolError, what: str = "file"
) -> dict:
    """Parse the TOML file ``path`` (see :func:`read_text_checked`); invalid TOML, and tables
    or arrays nested too deeply to parse, raise ``error`` with one line."""
    import tomllib

    text = read_text_checked(path, limit, error, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error(f"{path}: {what} is not valid TOML: {err}") from None
    except RecursionError:
        raise error(f"{path}: {what} is not valid TOML: tables or arrays nested too deeply") from None

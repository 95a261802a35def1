"""Chunks compressed and decompressed on several cores.

zstd, lz4 and zlib's CRC release the GIL while they work on a buffer, so threads of one process
code several chunks at once; the chunks are independent, and the records around them are still
written (or walked) in file order by one thread. A file of one chunk, or a machine of one core,
codes in the calling thread.
"""

from __future__ import annotations

import contextlib
import contextvars
import threading
import zlib
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

#: threads at most, whatever the core count: beyond a few, the single-threaded walk dominates
MAX_THREADS = 4


#: the most threads the running thread's writes code chunks on (None: as many as worth it); see
#: :func:`coding_threads`
_LIMIT: contextvars.ContextVar[int | None] = contextvars.ContextVar("coding_threads", default=None)


def thread_count(chunks: int) -> int:
    """Threads worth starting for ``chunks`` independent chunks (1: code them inline)."""
    from lugretool.executor import available_cores

    limit = _LIMIT.get()
    return max(1, min(MAX_THREADS, available_cores(), chunks, limit or MAX_THREADS))


@contextlib.contextmanager
def coding_threads(limit: int | None) -> Iterator[None]:
    """Code the chunks of the block's writes on at most ``limit`` threads (None: no limit), e.g.
    one while a simulation uses another core. The bytes written are the same for any limit."""
    token = _LIMIT.set(limit)
    try:
        yield
    finally:
        _LIMIT.reset(token)


def compressor_factory(compression: str) -> Callable[[], Callable[[bytes | memoryview], bytes | memoryview]]:
    """A factory of compress functions for ``compression`` ("zstd", "lz4" or "" for none).

    A zstd compressor object must not be used by two threads at once, so each thread makes its
    own from the factory."""
    if compression == "zstd":
        import zstandard

        # level 1: level 3 was twice as slow for a few % in size
        return lambda: zstandard.ZstdCompressor(level=1).compress
    if compression == "lz4":
        import lz4.frame

        return lambda: lz4.frame.compress
    return lambda: _stored


def _stored(raw: bytes | memoryview) -> bytes | memoryview:
    """No compression: the records as they are (not copied)."""
    return raw


def compress_chunks(
    chunks: Sequence[Callable[[], bytes | memoryview]], compression: str
) -> list[tuple[int, bytes | memoryview, int]]:
    """``(size, compressed data, CRC-32)`` of each chunk, in order; each chunk is a function
    that gives its uncompressed records (and may build them: it runs on the coding thread)."""
    factory = compressor_factory(compression)
    local = threading.local()

    def one(chunk: Callable[[], bytes | memoryview]) -> tuple[int, bytes | memoryview, int]:
        compress = getattr(local, "compress", None)
        if compress is None:
            compress = local.compress = factory()
        raw = chunk()
        return len(raw), compress(raw), zlib.crc32(raw)

    threads = thread_count(len(chunks))
    if threads == 1:
        return [one(chunk) for chunk in chunks]
    with ThreadPoolExecutor(threads) as pool:
        return list(pool.map(one, chunks))


class Prefetch:
    """Chunks decompressed ahead of a walk, on a few threads; ``take(start)`` gives the future of
    the chunk record at byte ``start`` (or None, when it was not prefetched)."""

    def __init__(self, jobs: Sequence[tuple[int, Callable[[], Any]]]) -> None:
        self._futures: dict[int, Future] = {}
        self._pool: ThreadPoolExecutor | None = None
        threads = thread_count(len(jobs))
        if threads > 1:
            self._pool = ThreadPoolExecutor(threads)
            self._futures = {start: self._pool.submit(job) for start, job in jobs}

    def take(self, start: int) -> Future | None:
        return self._futures.pop(start, None)

    def close(self) -> None:
        """Cancel what was not taken (a walk that stopped early) and end the threads."""
        for future in self._futures.values():
            future.cancel()
        self._futures.clear()
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

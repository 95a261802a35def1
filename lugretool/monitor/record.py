"""A recorder played back: a finished MCAP file written out again as a recorder writes it, chunk
by chunk at the pace of the chunks' log times, to try ``lugretool monitor`` without a rig.

``python -m lugretool.monitor.record LOG.mcap OUT.mcap --speed 10`` writes the header,
schemas, channels and metadata at once, then each chunk with its message indexes when its last
message is due (log time from the first chunk, divided by ``--speed``), flushing after each,
and the data end, summary and footer last. ``--stop-after N`` leaves the file cut off after N
chunks and half of the next, as a recorder that died would. ``--chunk-seconds S`` first
rewrites a log lugretool wrote with one chunk per S seconds of samples (a recorder's chunks are
small; ``lugretool simulate`` writes chunks of 1 MiB).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path

from lugretool.logs.mcap.format import CHUNK_HEAD, MAGIC, OP_CHUNK, OP_DATA_END, OP_FOOTER, RECORD_PREFIX_SIZE, Q


def recorder_pieces(data: bytes) -> list[tuple[int | None, bytes]]:
    """The bytes of a finished MCAP file in the pieces a recorder writes: (log time [ns] of the
    piece's last message, or None for what comes before the first chunk and after the last,
    the bytes)."""
    pieces: list[tuple[int | None, bytes]] = []
    p, start, n = len(MAGIC), 0, len(data)
    current: int | None = None
    while p + RECORD_PREFIX_SIZE <= n:
        op = data[p]
        if op in (OP_DATA_END, OP_FOOTER):
            break
        end = p + RECORD_PREFIX_SIZE + Q.unpack_from(data, p + 1)[0]
        if op == OP_CHUNK:
            pieces.append((current, data[start:p]))
            start = p
            current = CHUNK_HEAD.unpack_from(data, p + RECORD_PREFIX_SIZE)[1]  # the chunk's end time
        p = end
    pieces.append((current, data[start:p]))
    pieces.append((None, data[p:]))
    return [(t, piece) for t, piece in pieces if piece]


def rechunked(src: str | Path, dst: str | Path, seconds: float) -> Path:
    """A log lugretool wrote (``src``), written again to ``dst`` with one chunk per ``seconds``
    [s] of samples (ROS 2 CDR messages of float64 fields, as ``lugretool simulate`` writes)."""
    import numpy as np

    from lugretool.logs import read_log, write_log

    log = read_log(src)
    period = float(np.median(np.diff(log.time_ns))) * 1e-9
    record_size = 31 + 4 + 8 * len(log.columns)  # record head, CDR header, the float64 fields
    per_chunk = max(int(round(seconds / period)), 1)
    return write_log(log, dst, chunk_size=record_size * per_chunk)


def record(
    src: str | Path,
    dst: str | Path,
    speed: float = 1.0,
    *,
    stop_after: int | None = None,
    log: Callable[[float, int | None, int], None] | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> None:
    """Write ``src`` (a finished MCAP file) to ``dst`` as a recorder would, ``speed`` times
    real time; ``log(wall time [s], log time [ns], bytes written)`` after each flush.
    ``stop_after``: stop after that many chunks and half of the next (a recorder that died)."""
    pieces = recorder_pieces(Path(src).read_bytes())
    times = [t for t, _ in pieces if t is not None]
    first = times[0] if times else 0
    chunks = 0
    with open(dst, "wb") as f:
        begin = clock()
        for t, piece in pieces:
            if t is not None:
                due = begin + (t - first) * 1e-9 / speed
                wait = due - clock()
                if wait > 0:
                    sleep(wait)
                if stop_after is not None and chunks == stop_after:
                    f.write(piece[: len(piece) // 2])
                    f.flush()
                    return
                chunks += 1
            f.write(piece)
            f.flush()
            if log is not None:
                log(clock(), t, f.tell())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m lugretool.monitor.record", description=__doc__.splitlines()[0])
    parser.add_argument("src", help="a finished MCAP file")
    parser.add_argument("dst", help="the file to write, as a recorder would")
    parser.add_argument("--speed", type=float, default=1.0, help="times real time (default 1)")
    parser.add_argument("--stop-after", type=int, default=None, help="die after this many chunks")
    parser.add_argument("--chunk-seconds", type=float, default=None, help="rewrite with chunks of this many seconds")
    parser.add_argument("--times", default=None, help="write 'wall time, log time, bytes' per flush here (JSON lines)")
    args = parser.parse_args(argv)
    sink = open(args.times, "w") if args.times else None  # noqa: SIM115
    try:

        def note(wall: float, t: int | None, size: int) -> None:
            if sink is not None:
                sink.write(json.dumps({"wall": wall, "log_time_ns": t, "bytes": size}) + "\n")
                sink.flush()

        src = args.src
        if args.chunk_seconds is not None:
            import tempfile

            temporary = tempfile.TemporaryDirectory()
            src = rechunked(src, Path(temporary.name) / "log.mcap", args.chunk_seconds)
        record(src, args.dst, args.speed, stop_after=args.stop_after, log=note)
    finally:
        if sink is not None:
            sink.close()


if __name__ == "__main__":
    main()

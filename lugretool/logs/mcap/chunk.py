"""Decompressing a chunk without trusting it: the output is bounded by the chunk's declared
uncompressed size while it is produced, so a small file cannot make the reader allocate more
than about that size (a decompression bomb), and sizes above :data:`MAX_CHUNK_SIZE` are refused
before anything is decompressed."""

from __future__ import annotations

from lugretool.errors import LogError

#: largest uncompressed chunk accepted [bytes]; writers use 1-4 MiB (lugretool: 1 MiB,
#: rosbag2: 768 KiB), so this only refuses files made to exhaust memory
MAX_CHUNK_SIZE = 256 << 20

#: compressions the reader knows
COMPRESSIONS = ("", "zstd", "lz4")


def _reason(err: BaseException) -> str:
    return str(err).strip() or type(err).__name__


def decompress_chunk(compression: str, data: bytes | memoryview, size: int, where: str) -> bytes:
    """The ``size`` uncompressed bytes of a chunk's ``data``.

    Raises
    ------
    LogError
        When the compression is unknown, ``size`` is above :data:`MAX_CHUNK_SIZE`, the data is
        not valid for its compression, or it decompresses to more or fewer than ``size`` bytes.
        Decompression stops as soon as the output exceeds ``size``.
    """
    if compression not in COMPRESSIONS:
        raise LogError(f"{where}: unsupported compression {compression!r} (supported: none, zstd, lz4)")
    if size > MAX_CHUNK_SIZE:
        raise LogError(
            f"{where}: declares {size} uncompressed bytes, more than the {MAX_CHUNK_SIZE}-byte limit for one chunk"
        )
    if compression == "":
        raw = bytes(data)
    else:
        try:
            raw = _zstd(data, size) if compression == "zstd" else _lz4(data, size)
        except LogError:
            raise
        except Exception as err:  # zstd/lz4 raise their own error types
            raise LogError(f"{where}: cannot decompress {compression} data: {_reason(err)}") from None
    if len(raw) > size:
        raise LogError(f"{where}: decompresses to more than the {size} bytes the chunk declares")
    if len(raw) != size:
        raise LogError(f"{where}: decompressed to {len(raw)} bytes, the chunk says {size}")
    return raw


def _zstd(data: bytes | memoryview, size: int) -> bytes:
    import zstandard

    with zstandard.ZstdDecompressor().stream_reader(data, read_across_frames=True) as reader:
        return reader.read(size + 1)


#: compressed bytes handed to the lz4 decompressor at a time (it copies what it is given)
_LZ4_STEP = 1 << 16


def _lz4(data: bytes | memoryview, size: int) -> bytes:
    import lz4.frame

    decompressor = lz4.frame.LZ4FrameDecompressor()
    out = bytearray()
    pos = 0
    while not decompressor.eof and len(out) <= size:
        if decompressor.needs_input:
            if pos >= len(data):
                break
            piece = data[pos : pos + _LZ4_STEP]
            pos += _LZ4_STEP
        else:
            piece = b""
        got = decompressor.decompress(piece, max_length=size + 1 - len(out))
        if not got and not piece:
            break
        out += got
    return bytes(out)

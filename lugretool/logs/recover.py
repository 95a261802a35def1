"""Rewriting a cut-off MCAP recording as a valid, indexed file."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from lugretool.errors import LogError, UsageError
from lugretool.logs.atomic import atomic_write_with
from lugretool.logs.mcap import scan_mcap
from lugretool.logs.mcap.format import MSG_HEAD_SIZE, gather
from lugretool.logs.mcap.samples import McapChannelSpec, write_mcap_messages
from lugretool.logs.mcap.source import scan_state


def recover_mcap(src: str | Path, dst: str | Path, *, ignore_crc: bool = False) -> dict:
    """Copy every complete record of ``src`` into a finished MCAP ``dst``.

    Keeps schemas, channels, messages (file order, log/publish times and sequence numbers) and
    metadata records; attachments are dropped. Returns what was recovered: ``messages``,
    ``chunks``, ``end_offset`` (where the readable part of ``src`` ends), ``file_size``,
    ``truncated``, ``dropped`` (messages known lost), ``state`` (``"intact"``, ``"cut off"`` or
    ``"damaged"``) and ``warnings``. ``src`` is never modified; ``dst`` must end in ``.mcap``.
    """
    src, dst = Path(src), Path(dst)
    if dst.suffix.lower() != ".mcap":
        raise UsageError(f"{dst}: the recovered recording is MCAP; give an output ending in .mcap")
    if dst.exists() and os.path.samefile(src, dst):
        raise UsageError(f"{dst}: output is the input file; inputs are never overwritten")
    scan = scan_mcap(src, ignore_crc=ignore_crc)
    if scan.message_count == 0:
        raise LogError(
            f"{src}: no messages to recover (the readable part ends at byte {scan.end_offset} of {scan.size})"
        )
    ids = sorted(scan.channels)
    index = {cid: i for i, cid in enumerate(ids)}
    specs = []
    for cid in ids:
        ch = scan.channels[cid]
        s = scan.schemas.get(ch.schema_id)
        specs.append(
            McapChannelSpec(
                ch.topic,
                ch.message_encoding,
                s.name if s else "",
                s.encoding if s else "",
                s.data if s else b"",
                dict(ch.metadata),
            )
        )
    cids: list[np.ndarray] = []
    lts: list[np.ndarray] = []
    pts: list[np.ndarray] = []
    seqs: list[np.ndarray] = []
    payloads: list[bytes] = []
    for b in scan.blocks:
        c = gather(b.buf, b.offsets, 0, "<u2")
        for cid in np.unique(c).tolist():
            if cid not in index:
                raise LogError(f"{src}: messages on channel id {cid}, which no Channel record defines")
        cids.append(np.array([index[x] for x in c.tolist()], np.int64))
        seqs.append(gather(b.buf, b.offsets, 2, "<u4").astype(np.int64))
        lts.append(gather(b.buf, b.offsets, 6, "<u8"))
        pts.append(gather(b.buf, b.offsets, 14, "<u8"))
        buf = b.buf
        payloads.extend(
            buf[o + MSG_HEAD_SIZE : o + n] for o, n in zip(b.offsets.tolist(), b.lengths.tolist(), strict=True)
        )
    atomic_write_with(
        dst,
        lambda f: write_mcap_messages(
            f,
            specs,
            channel_ids=np.concatenate(cids),
            log_times=np.concatenate(lts),
            publish_times=np.concatenate(pts),
            payloads=payloads,
            sequences=np.concatenate(seqs),
            metadata=scan.metadata,
            profile=scan.profile,
        ),
    )
    return {
        "messages": scan.message_count,
        "chunks": len(scan.chunks),
        "end_offset": scan.end_offset,
        "file_size": scan.size,
        "truncated": scan.truncated,
        "dropped": scan.dropped,
        "state": scan_state(scan),
        "warnings": list(scan.warnings),
    }

"""Many channels: grouping is one sort (not one pass per channel) and gives what a channel-by-
channel reading gives; ``time_stats`` (all channels at once) equals the per-array definitions.

Speed is measured in benchmarks/bench_logs.py; these tests check results only.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lugretool.logs import log_info, read_log, scan_mcap
from lugretool.logs.align import find_gaps, time_stats
from lugretool.logs.mcap import channel_data
from lugretool.logs.mcap.samples import McapChannelSpec, write_mcap_messages


def _many(path, channels: int, messages: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, list[bytes]]:
    rng = np.random.default_rng(seed)
    cid = rng.integers(0, channels, messages)
    lt = rng.permutation(messages).astype(np.uint64) * 1000 + 1  # file order is not time order
    payloads = [b'{"v":%d}' % i for i in range(messages)]
    specs = [McapChannelSpec(f"/c{i:04d}", "json") for i in range(channels)]
    with open(path, "wb") as f:
        write_mcap_messages(f, specs, channel_ids=cid, log_times=lt, payloads=payloads, chunk_size=4096)
    return cid, lt, payloads


def test_grouping_matches_channel_by_channel(tmp_path):
    p = tmp_path / "many.mcap"
    cid, lt, payloads = _many(p, 3000, 9000)
    groups = channel_data(scan_mcap(p))
    assert len(groups) == len(np.unique(cid))
    for c in (0, 1, 1234, 2999):
        sel = np.flatnonzero(cid == c)
        sel = sel[np.argsort(lt[sel], kind="stable")]  # the definition: this channel, by time
        g = groups[f"/c{c:04d}"]
        assert g.log_time.tolist() == lt[sel].astype(np.int64).tolist()
        assert g.payloads == [payloads[i] for i in sel]


def test_many_channel_info_and_read(tmp_path):
    p = tmp_path / "many.mcap"
    cid, lt, _ = _many(p, 3000, 9000, seed=1)
    info = log_info(p)
    assert len(info["channels"]) == len(np.unique(cid))
    counts = {ch["name"]: ch["messages"] for ch in info["channels"]}
    assert counts["/c0007"] == int(np.sum(cid == 7))
    sel = np.flatnonzero(cid == 7)
    sel = sel[np.argsort(lt[sel])]
    log = read_log(p, ["force=/c0007.v"])
    assert log.columns["force"].tolist() == [float(i) for i in sel]


def _reference(t: np.ndarray) -> dict:
    """What ``logs info`` computed per channel before: the definitions, one array at a time."""
    if t.size == 0:
        return {}
    out = {"start_ns": int(t[0]), "duration_s": (float(t[-1]) - float(t[0])) / 1e9}
    med = float(np.median(np.diff(t))) if t.size > 1 else None
    out["rate_hz"] = 1e9 / med if med is not None and med > 0 else None
    if t.size > 1 and np.all(np.diff(t) > 0):
        out["gaps"] = find_gaps(t)
    return out


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.lists(st.integers(-(10**12), 10**12), max_size=12).map(lambda v: np.array(v, np.int64)),
        max_size=8,
    ),
    st.booleans(),
)
def test_time_stats_equals_the_per_array_definition(arrays, increasing):
    if increasing:  # mostly regular stamps with an occasional long interval: gaps to find
        arrays = [np.cumsum(np.abs(a) % 1000 + 1) for a in arrays]
    assert time_stats(arrays) == [_reference(a) for a in arrays]


def test_time_stats_finds_a_gap():
    t = np.array([0, 10, 20, 30, 200, 210], np.int64)  # median interval 10 ns: 30 -> 200 is a gap
    assert time_stats([t])[0]["gaps"] == [(30, 200)] == find_gaps(t)

"""A recording's messages, batch by batch, as the signals a replay reads.

Each batch of message blocks goes through the readers' own steps (:mod:`lugretool.logs.read`:
the mapping, each stream's time stamps, each signal converted to SI and checked) and is held
per stream. Streams at different rates are aligned onto the base stream's samples as
:func:`lugretool.logs.read.align_streams` aligns the finished file: a base sample is handed on
once every stream has a sample at or after it, and linear interpolation between two samples
needs only those two, so each value is the one the finished file gives. Which stream is the
base (the one with most samples) can only be known at the end; the live choice is checked then
(:mod:`lugretool.monitor.live` recomputes what differs).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np

from lugretool.errors import LogError
from lugretool.logs import align
from lugretool.logs.benchlog import RECORDING, BenchLog, LogNotice
from lugretool.logs.checks import MAX_NAN_RUN, check_physics, check_values
from lugretool.logs.mapping import Mapping
from lugretool.logs.mcap.decode import channel_data
from lugretool.logs.mcap.scanned import McapScan, MessageBlock
from lugretool.logs.mcap.source import mcap_source
from lugretool.logs.read import (
    align_streams,
    default_base,
    mapped_streams,
    resolve_mapping,
    signal_values,
    stream_time,
)
from lugretool.logs.source import Source, Stream
from lugretool.monitor.buffers import Growing
from lugretool.signals import UNITS

#: the signals a replay uses (prepare_inputs, measured_friction) and the rules look at; only
#: these are held (every mapped signal is still read and checked, as the reader does)
NEEDED = (
    "position",
    "velocity",
    "acceleration",
    "position_ref",
    "velocity_ref",
    "acceleration_ref",
    "mode",
    "pressure_1",
    "pressure_2",
    "force",
    "valve_command",
    "sigma0_hat",
    "sigma1_hat",
    "sigma2_hat",
)
#: how far [share of its samples] another stream must lead the base stream before the base
#: changes while the recording runs
BASE_MARGIN = 0.01


class LiveLog:
    """The mapped signals of a recording in progress, held per stream, and their aligned
    samples handed out in order by :meth:`advance`."""

    def __init__(self, path: str, mapping: Any = None, required: Sequence[str] = ("position", "position_ref")) -> None:
        self.path = path
        self.mapping = mapping
        self.required = required
        self.waiting: list[Source] = []
        self.seen: dict[str, Stream] = {}
        self.self_mapping: Mapping | None = None
        self.m: Mapping | None = None
        self.error: LogError | None = None
        self.resolved: dict[str, tuple[str, str]] | None = None
        self.parameters: dict = {}
        self.kinds: dict[str, tuple] = {}
        self.times: dict[str, Growing] = {}
        self.values: dict[str, Growing] = {}
        self.tails: dict[str, np.ndarray] = {}
        self.units: dict[str, str] = {}
        self.channel_map: dict[str, str] = {}
        self.used: list[str] = []
        self.base: str | None = None
        self.cursor = 0
        #: the scans of the files read (their warnings: what was read past with ignore_crc)
        self.scans: dict[str, McapScan] = {}
        #: counts the times the aligned samples were started over (a base change, messages
        #: out of order between batches); whoever consumes them starts over too
        self.generation = 0

    # ---------------------------------------------------------------------- batches in

    def add(self, scan: McapScan, blocks: list[MessageBlock], metadata: list) -> None:
        """Take the message blocks of one file (``scan``: what its walk found so far);
        ``metadata``: the metadata records of the recording so far."""
        self.scans[scan.path] = scan
        topics = [ch.topic for ch in scan.channels.values()]
        if len(set(topics)) != len(topics):
            twice = sorted({t for t in topics if topics.count(t) > 1})[0]
            raise LogError(
                f"{scan.path}: two channels share topic {twice!r}; follow it once it is finished "
                "(lugretool replay reads it)"
            )
        batch = McapScan(
            path=scan.path,
            size=0,
            profile=scan.profile,
            library=scan.library,
            schemas=scan.schemas,
            channels=scan.channels,
            metadata=metadata,
            blocks=blocks,
        )
        chans = channel_data(batch) if blocks else {}
        for key, cd in chans.items():
            kind = (cd.channel.message_encoding, cd.schema, scan.path)
            first = self.kinds.setdefault(key, kind)
            if first[:2] != kind[:2]:
                raise LogError(
                    f"{self.path}: topic {key!r} changes its encoding or schema between {first[2]} and {scan.path}"
                )
        src = mcap_source(self.path, scan=batch, channels=chans)
        self.parameters = src.parameters
        if self.resolved is None:
            self.waiting.append(src)
            self._resolve(src)
        else:
            self._take(src)

    def _resolve(self, src: Source) -> None:
        for key, st in src.streams.items():
            if st.length:
                self.seen[key] = st
        if src.self_mapping is not None:
            self.self_mapping = src.self_mapping
        union = Source(
            path=src.path,
            kind="mcap",
            streams=dict(self.seen),
            parameters=src.parameters,
            self_mapping=self.self_mapping,
        )
        try:
            m, resolved = resolve_mapping(union, self.mapping, self.path, self.required)
        except LogError as err:
            self.error = err  # perhaps a channel that has not sent a message yet
            return
        self.error = None
        self.m, self.resolved = m, resolved
        names = [n for n in resolved if n != "time"]
        self.used = mapped_streams(resolved, dict.fromkeys(names), {})
        self.keys = list(dict.fromkeys(k for k, _ in resolved.values()))
        self.times = {k: Growing(np.int64) for k in self.keys}
        self.values = {n: Growing() for n in names if n in NEEDED}
        self.channel_map = {n: m.sources[n] for n in names}
        if "time" in resolved:
            self.channel_map["time"] = m.sources["time"]
        waiting, self.waiting = self.waiting, []
        for batch in waiting:
            self._take(batch)

    def _take(self, src: Source) -> None:
        """Hold one batch's mapped signals, all or nothing."""
        assert self.resolved is not None and self.m is not None
        new_times: dict[str, np.ndarray] = {}
        new_values: dict[str, np.ndarray] = {}
        disordered = False
        for key in self.keys:
            st = src.streams.get(key)
            if st is None or not st.length:
                continue
            offset, t_all = len(self.times[key]), st.time_ns
            assert t_all is not None  # an MCAP stream has its log times
            st.locate = _locator(offset, t_all)
            t = stream_time(src, key, self.m, self.resolved, self.path)
            held = self.times[key]
            if len(held) and t[0] <= held.last:
                if t[0] == held.last:
                    raise LogError(
                        f"{self.path}: channel {key!r}, message {offset} (log time {int(t[0])} ns): duplicate "
                        "timestamp (expected strictly increasing time)"
                    )
                disordered = True  # out of order between batches: sorted below, as the reader sorts
            new_times[key] = t
            for name, (k, p) in self.resolved.items():
                if k != key or name == "time":
                    continue
                values, unit = signal_values(src, name, self.m, self.resolved, self.path, MAX_NAN_RUN)
                self._check_run(name, key, p, values, offset, t_all)
                self.units.setdefault(name, unit)
                if name in self.values:
                    new_values[name] = values
        for key, t in new_times.items():
            self.times[key].extend(t)
        for name, values in new_values.items():
            self.values[name].extend(values)
        if disordered:
            self._sort()

    def _check_run(self, name: str, key: str, p: str, values: np.ndarray, offset: int, t: np.ndarray) -> None:
        """A run of NaN samples across the boundary with the previous batch, as the reader
        counts it over the whole file."""
        tail = self.tails.get(name)
        if tail is not None and tail.size and np.isnan(tail[-1]) and values.size and np.isnan(values[0]):
            joined = np.concatenate([tail, values])

            def locate(i: int) -> str:
                j = i - tail.size
                return f"message {offset + j}" + (f" (log time {int(t[j])} ns)" if j >= 0 else "")

            check_values(joined, f"{key}.{p}", f"{self.path}: channel {key!r}", locate, MAX_NAN_RUN, canonical=name)
        self.tails[name] = values[-MAX_NAN_RUN:].copy()

    def _sort(self) -> None:
        """Messages arrived out of log-time order: each stream sorted (stable), as the reader
        sorts the finished file's messages, and the aligned samples started over."""
        for key in self.keys:
            t = self.times[key].values
            order = np.argsort(t, kind="stable")
            if np.array_equal(order, np.arange(t.size)):
                continue
            self.times[key].values[:] = t[order]
            for name, (k, _) in self.resolved.items():  # type: ignore[union-attr]
                if k == key and name in self.values:
                    self.values[name].values[:] = self.values[name].values[order]
            if np.any(np.diff(self.times[key].values) == 0):
                i = int(np.flatnonzero(np.diff(self.times[key].values) == 0)[0]) + 1
                raise LogError(
                    f"{self.path}: channel {key!r}, message {i}: duplicate timestamp "
                    f"{int(self.times[key].values[i])} ns (expected strictly increasing time)"
                )
        self.rewind()

    def rewind(self) -> None:
        """Hand out the aligned samples again from the first."""
        self.cursor = 0
        self.base = None
        self.generation += 1

    # ---------------------------------------------------------------------- samples out

    @property
    def names(self) -> list[str]:
        return list(self.values)

    def recorded_ns(self) -> int | None:
        """Log time of the last sample of the slowest stream [ns]."""
        if not self.used or any(len(self.times[k]) == 0 for k in self.used):
            return None
        return int(min(self.times[k].last for k in self.used))

    def first_ns(self) -> int | None:
        if not self.used or any(len(self.times[k]) == 0 for k in self.used):
            return None
        return int(max(self.times[k].values[0] for k in self.used))

    def advance(self) -> tuple[np.ndarray, dict[str, np.ndarray]] | None:
        """The aligned samples that no later message can change, since the last call."""
        if self.resolved is None or any(len(self.times[k]) == 0 for k in self.used):
            return None
        if len(self.used) == 1:
            key = self.used[0]
            stop = len(self.times[key])
            if stop <= self.cursor:
                return None
            a, self.cursor = self.cursor, stop
            return self.times[key].values[a:stop], {n: v.values[a:stop] for n, v in self.values.items()}
        counts = {k: self.times[k].values for k in self.used}
        leader = default_base(self.used, counts)
        if self.base is None:
            self.base = leader
            start = max(int(t[0]) for t in counts.values())
            self.cursor = int(np.searchsorted(counts[leader], start, "left"))
        elif leader != self.base and counts[leader].size - counts[self.base].size > BASE_MARGIN * counts[leader].size:
            self.rewind()
            return self.advance()
        end = min(int(t[-1]) for t in counts.values())
        tb = counts[self.base]
        stop = int(np.searchsorted(tb, end, "right"))
        if stop <= self.cursor:
            return None
        t_new = tb[self.cursor : stop]
        columns = {}
        for name, held in self.values.items():
            key = self.resolved[name][0]
            y = held.values
            if key == self.base:
                columns[name] = y[self.cursor : stop]
                continue
            t = counts[key]
            j0 = max(int(np.searchsorted(t, t_new[0], "right")) - 1, 0)
            j1 = min(int(np.searchsorted(t, t_new[-1], "left")) + 1, t.size)
            columns[name] = _interpolate(t_new, t[j0:j1], y[j0:j1], int(t[0]))
        self.cursor = stop
        self._check_pressures(t_new, columns)
        return t_new, columns

    def _check_pressures(self, t_new: np.ndarray, columns: dict[str, np.ndarray]) -> None:
        """A negative absolute pressure refuses the log, as the reader refuses it."""
        for name in ("pressure_1", "pressure_2"):
            if name in columns and np.any(columns[name] < 0):
                i = int(np.flatnonzero(columns[name] < 0)[0])
                raise LogError(
                    f"{self.path}: channel {name!r} at log time {int(t_new[i])} ns: absolute pressure "
                    f"{columns[name][i]:.6g} Pa is negative (gauge pressure mapped as absolute? use unit "
                    "'<unit>_gauge')"
                )

    def final_log(self) -> BenchLog:
        """The recording as :func:`lugretool.logs.read_log` reads the finished file (the held
        signals; the others were checked as they came)."""
        if self.resolved is None:
            if self.error is not None:
                raise self.error
            raise LogError(f"{self.path}: no messages")
        stream_times = {k: self.times[k].values for k in self.keys}
        raw = {n: v.values for n, v in self.values.items()}
        if len(self.used) == 1:
            t_base, columns = stream_times[self.used[0]], raw
        else:
            bkey = default_base(self.used, stream_times)
            t_base, columns = align_streams(self.path, self.used, bkey, stream_times, raw, self.resolved)
        gaps: list[tuple[int, int]] = []
        for k in self.used:
            gaps.extend(align.find_gaps(stream_times[k]))
        units = dict(self.units)
        notices = [LogNotice(RECORDING, w, self.path) for scan in self.scans.values() for w in scan.warnings]
        notices += check_physics(columns, t_base, self.path, units)
        return BenchLog(
            time_ns=t_base,
            columns=columns,
            source=self.path,
            channel_map=self.channel_map,
            units={n: units.get(n, UNITS.get(n, "")) for n in self.channel_map},
            gaps=align.merge_gaps(gaps),
            parameters=self.parameters,
            notices=tuple(notices),
        )

    def log_stub(self) -> SimpleNamespace:
        """What the parameters of a replay are taken from: the log's parameters and name."""
        return SimpleNamespace(parameters=self.parameters, source=self.path)


def _locator(offset: int, t: np.ndarray) -> Callable[[int], str]:
    """Message ``i`` of a batch named by its index in the whole stream."""

    def locate(i: int) -> str:
        return f"message {offset + i} (log time {int(t[i])} ns)"

    return locate


def _interpolate(t_new: np.ndarray, t: np.ndarray, y: np.ndarray, t0: int) -> np.ndarray:
    """:func:`lugretool.logs.align.interpolate` on a window of a stream (``t0``: the stream's
    first time stamp [ns], which the offsets are taken from, as on the whole stream)."""
    out = np.interp((t_new - t0).astype(np.float64), (t - t0).astype(np.float64), y)
    pos = np.searchsorted(t, t_new)
    hit = (pos < t.size) & (t[np.minimum(pos, t.size - 1)] == t_new)
    out[hit] = y[pos[hit]]
    return out

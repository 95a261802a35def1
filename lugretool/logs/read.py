"""``read_log``: any supported file -> one :class:`BenchLog` under canonical names in SI."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lugretool._io import ensure_regular
from lugretool.errors import LogError, UsageError
from lugretool.logs import align
from lugretool.logs.benchlog import RECORDING, BenchLog, LogNotice
from lugretool.logs.checks import MAX_NAN_RUN, check_physics, check_time, check_values
from lugretool.logs.mapping import Mapping, convert, load_mapping
from lugretool.logs.mcap.source import mcap_source
from lugretool.logs.mcap.source import scan_state as scan_state  # re-exported
from lugretool.logs.source import Source, Stream, without_gc
from lugretool.signals import UNITS


def _csv(path: str | Path, **_: Any) -> Any:
    from lugretool.logs.csv import read_csv_source

    return read_csv_source(path)


def _parquet(path: str | Path, **_: Any) -> Any:
    from lugretool.logs.parquet import read_parquet_source

    return read_parquet_source(path)


def _mcap(path: str | Path, ignore_crc: bool = False, **_: Any) -> Any:
    return mcap_source(path, ignore_crc=ignore_crc)


#: suffix -> reader; every reader returns a :class:`Source`
READERS = {".csv": _csv, ".tsv": _csv, ".txt": _csv, ".parquet": _parquet, ".mcap": _mcap}


def open_source(path: str | Path, *, ignore_crc: bool = False) -> Source:
    p = Path(path)
    if p.is_dir():
        from lugretool.logs.rosbag import bag_source, is_bag

        if is_bag(p):
            return bag_source(p, ignore_crc=ignore_crc)
        raise LogError(f"{p}: is a directory, expected a log file (or a rosbag2 directory with metadata.yaml)")
    if p.name == "metadata.yaml":
        from lugretool.logs.rosbag import is_bag

        if is_bag(p.parent):
            raise LogError(f"{p}: is the metadata of a rosbag2 bag; give the bag's folder, {p.parent}")
    suffix = p.suffix.lower()
    reader = READERS.get(suffix)
    if reader is None:
        raise LogError(f"{p}: unsupported log format {suffix or '(no suffix)'!r} (supported: {', '.join(READERS)})")
    if not p.exists():
        raise LogError(f"{p}: no such file")
    ensure_regular(p, LogError, "log")  # a FIFO or a device would block or never end
    return reader(str(p), ignore_crc=ignore_crc)


def _resolve(src: Source, spec: str, canonical: str) -> tuple[str, str]:
    """Source spec -> (stream key, path within the stream)."""
    if src.kind != "mcap":
        stream = src.streams[""]
        h = stream.resolve(spec)  # type: ignore[attr-defined]
        if h is None:
            raise LogError(
                f"{src.path}: {canonical} is mapped to column {spec!r}, which the "
                f"file does not have (columns: {', '.join(stream.paths())})"
            )
        return "", h
    for topic in sorted(src.streams, key=len, reverse=True):
        if spec.startswith(topic) and len(spec) > len(topic) and spec[len(topic)] in ".[":
            rest = spec[len(topic) :].lstrip(".")
            return topic, rest
    raise LogError(
        f"{src.path}: {canonical} is mapped to {spec!r}, but no channel (topic) "
        f"of the file matches (topics: {', '.join(src.streams) or 'none'}; write "
        f"topic.field, e.g. /joint_states.position[0])"
    )


#: time values are kept within this many ns of zero so that differences fit int64
_MAX_NS = 4.0e18


def _time_from(values: np.ndarray, m: Mapping, header_unit: str | None, where: str, locate: Any) -> np.ndarray:
    unit = m.unit("time", header_unit)
    if unit is not None and unit.dimension != "s":
        raise LogError(f"{where}: unit {unit.text!r} does not fit time")
    if values.dtype.kind in "iu" and unit is not None and unit.text.lower() == "ns":
        if values.size and (values.max() > _MAX_NS or values.min() < -_MAX_NS):
            raise LogError(f"{where}: time values beyond +-{_MAX_NS:.1e} ns")
        return values.astype(np.int64)
    factor = 1.0 if unit is None else unit.factor
    v = values.astype(np.float64)
    check_values(v, "time", where, locate, max_nan_run=0)
    with np.errstate(over="ignore"):  # a huge time overflows to inf, refused just below
        ns = v * (factor * 1e9)
    if np.abs(ns).max(initial=0) > _MAX_NS:
        raise LogError(f"{where}: time values beyond +-{_MAX_NS:.1e} ns")
    return np.rint(ns).astype(np.int64)


@without_gc
def read_log(
    path: str | Path,
    mapping: Any = None,
    *,
    required: Any = (),
    base: str | None = None,
    rate: float | None = None,
    gap_threshold: float | None = None,
    stroke: float | None = None,
    ignore_crc: bool = False,
    max_nan_run: int = MAX_NAN_RUN,
) -> BenchLog:
    """Read a CSV/TSV/TXT, Parquet or MCAP bench log into a :class:`BenchLog`.

    ``mapping``: TOML path, dict, ``name=value`` strings or a Mapping; files lugretool wrote and
    tables with canonical headers map themselves (a given mapping is merged on top).
    ``required``: canonical names that must be present. ``base``: a canonical name or topic
    whose samples become the time base when several channels are mapped (default: the stream
    with most samples); ``rate`` [Hz] resamples onto a fixed grid instead. Columns are
    interpolated linearly inside the span all streams cover, never extrapolated.
    ``gap_threshold`` [s]: intervals longer than this are reported in ``gaps`` (default 5 x
    the median sample interval). ``stroke`` [m]: positions beyond 1.5 x stroke are an error.
    ``ignore_crc``: read an MCAP log past CRC mismatches and damaged records.
    ``max_nan_run``: the longest run of NaN samples a channel may have (a longer one is an
    error). ``path`` is the log file (or a rosbag2 directory).

    What looks wrong but does not stop the log being read (a channel that looks like another
    unit, a cut-off recording) is in the log's :attr:`~BenchLog.notices`; nothing goes through
    Python's :mod:`warnings`, so that logs read on several threads at once do not mix up.
    """
    path = str(path)
    src = open_source(path, ignore_crc=ignore_crc)
    notices = [LogNotice(RECORDING, message, path) for message in src.warnings]
    if not src.streams or all(st.length == 0 for st in src.streams.values()):
        cut = ""
        if src.recovered:
            cut = (
                f" (the file is cut off: readable up to byte {src.recovered['end_offset']} "
                f"of {src.recovered['file_size']}, no complete chunk before that)"
            )
        raise LogError(f"{path}: no messages{cut}")
    m, resolved = resolve_mapping(src, mapping, path, required)
    stream_times: dict[str, np.ndarray] = {}
    for key in dict.fromkeys(s for s, _ in resolved.values()):
        stream_times[key] = stream_time(src, key, m, resolved, path, rate)
    raw_cols: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    channel_map: dict[str, str] = {}
    for name in resolved:
        if name == "time":
            continue
        raw_cols[name], units[name] = signal_values(src, name, m, resolved, path, max_nan_run)
        channel_map[name] = m.sources[name]
    if "time" in resolved:
        channel_map["time"] = m.sources["time"]
        tu = m.unit("time", src.streams[resolved["time"][0]].header_units.get(resolved["time"][1]))
        units["time"] = tu.text if tu else "s"
    # align
    used = mapped_streams(resolved, raw_cols, stream_times)
    if len(used) == 1 and rate is None:
        t_base = stream_times[used[0]]
        columns = raw_cols
    else:
        if base is not None:
            if base in resolved:
                bkey = resolved[base][0]
            elif base in src.streams:
                bkey = base
            else:
                raise UsageError(
                    f"{path}: base {base!r} is neither a mapped signal nor a "
                    f"channel (signals: {', '.join(raw_cols)}; channels: "
                    f"{_channel_list(src)})"
                )
            if bkey not in used:
                used.append(bkey)
        else:
            bkey = default_base(used, stream_times)
        t_base, columns = align_streams(path, used, bkey, stream_times, raw_cols, resolved, rate)
    gaps: list[tuple[int, int]] = []
    for k in used:
        gaps.extend(align.find_gaps(stream_times[k], gap_threshold))
    gaps = align.merge_gaps(gaps)
    notices += check_physics(columns, t_base, path, units, stroke)
    log = BenchLog(
        time_ns=t_base,
        columns=columns,
        source=path,
        channel_map=channel_map,
        units=units,
        gaps=gaps,
        parameters=src.parameters,
        notices=tuple(notices),
        recovered=src.recovered,
    )
    return log


def resolve_mapping(
    src: Source, mapping: Any, path: str, required: Any = ()
) -> tuple[Mapping, dict[str, tuple[str, str]]]:
    """The mapping of ``src`` (its own, with ``mapping`` merged on top) and each mapped signal's
    (stream key, path within the stream); raise ``LogError`` when nothing is mapped, a
    ``required`` signal is not, or a source is not in the file."""
    user = load_mapping(mapping)
    m = _merge(src.self_mapping, user, path)
    if m is None or not [k for k in m.sources if k != "time"]:
        raise LogError(
            f"{path}: no mapping given and the file does not map itself; map "
            f"canonical signals to its channels, e.g. position=<channel> "
            f"(channels: {_channel_list(src)})"
        )
    # resolve every signal to (stream, path): a channel mapped to nothing in the file is the
    # error to report, before any signal that is missing because of it
    resolved = {k: _resolve(src, v, k) for k, v in m.sources.items()}
    _unit_only(src, m, user, resolved, path)
    for name in required:
        if name not in m.sources and name != "time":
            raise LogError(
                f"{path}: channel {name!r} is required but the mapping has no "
                f"source for it (mapped: {', '.join(m.sources)}; channels: "
                f"{_channel_list(src)})"
            )
    return m, resolved


def stream_time(src: Source, key: str, m: Mapping, resolved: dict, path: str, rate: float | None = None) -> np.ndarray:
    """The int64 ns time stamps of stream ``key`` (its own, or the mapped time column),
    checked to increase strictly."""
    st = src.streams[key]
    where = _where(path, key)
    if "time" in resolved and resolved["time"][0] == key:
        raw = _col(st, resolved["time"][1], where)
        t = _time_from(raw, m, st.header_units.get(resolved["time"][1]), where, st.locate)
    elif st.time_ns is not None:
        t = st.time_ns
    elif rate is not None:
        t = np.rint(np.arange(st.length) * (1e9 / rate)).astype(np.int64)
    else:
        raise LogError(
            f"{where}: no time column; map one (e.g. time=col0 and time=ms), "
            f"or give a sample rate (columns: {', '.join(st.paths())})"
        )
    check_time(t, where, st.locate)
    return t


def signal_values(
    src: Source, name: str, m: Mapping, resolved: dict, path: str, max_nan_run: int = MAX_NAN_RUN
) -> tuple[np.ndarray, str]:
    """The mapped signal ``name`` in SI, checked, and the unit it was recorded in."""
    key, p = resolved[name]
    st = src.streams[key]
    where = _where(path, key)
    unit = m.unit(name, st.header_units.get(p))
    vals = convert(
        _col(st, p, where), name, unit, atmospheric_pressure=m.atmospheric_pressure, where=f"{where}: channel {p!r}"
    )
    label = p if key == "" else f"{key}.{p}"
    check_values(vals, label, where, st.locate, max_nan_run, canonical=name, unit=UNITS[name])
    return vals, unit.text if unit is not None else UNITS[name]


def mapped_streams(resolved: dict, raw_cols: dict, stream_times: dict) -> list[str]:
    """The stream keys the mapped signals come from, in the order of the signals."""
    return list(dict.fromkeys(resolved[n][0] for n in raw_cols)) or list(stream_times)


def default_base(used: list[str], stream_times: dict) -> str:
    """The stream whose samples become the time base: the one with most samples (the first
    of those in ``used`` on a tie)."""
    return max(used, key=lambda k: len(stream_times[k]))


def align_streams(
    path: str, used: list[str], bkey: str, stream_times: dict, raw_cols: dict, resolved: dict, rate: float | None = None
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The time base (stream ``bkey``'s samples or a ``rate`` [Hz] grid, inside the span every
    stream of ``used`` covers) and every signal interpolated onto it."""
    times = [stream_times[k] for k in used]
    t_base = align.base_times(times, used.index(bkey), rate, path)
    if t_base.size == 0:
        raise LogError(f"{path}: no messages inside the span all mapped channels cover")
    return t_base, {n: align.interpolate(t_base, stream_times[resolved[n][0]], v) for n, v in raw_cols.items()}


def _unit_only(src: Source, m: Mapping, user: Mapping | None, resolved: dict, path: str) -> None:
    """A unit given for a signal the mapping has no source for applies to the channel of that
    canonical name (a column ``force``, a topic ``/force`` or ``force`` with one numeric field
    ``data``); with no such channel it is an error, not a unit silently ignored."""
    if user is None:
        return
    for name in user.units:
        if name == "time" or name in m.sources:
            continue
        for spec in (name, f"/{name}.data", f"{name}.data"):
            try:
                resolved[name] = _resolve(src, spec, name)
            except LogError:
                continue
            if src.kind == "mcap":
                _col(src.streams[resolved[name][0]], resolved[name][1], _where(path, resolved[name][0]))
            m.sources[name] = spec
            break
        else:
            raise LogError(
                f"{path}: a unit is given for {name} ({user.units[name]!r}), but no channel is mapped to it "
                f"and the file has none of that name; map it, e.g. {name}=<channel> (channels: {_channel_list(src)})"
            )


def _col(st: Stream, p: str, where: str) -> np.ndarray:
    try:
        a = st.column(p)
    except KeyError:
        raise LogError(f"{where}: no column {p!r} (columns: {', '.join(st.paths())})") from None
    a = np.asarray(a)
    if a.dtype.kind not in "iufb":
        raise LogError(f"{where}: column {p!r} is not numeric")
    return a


def _where(path: str, key: str) -> str:
    return f"{path}: channel {key!r}" if key else path


def _channel_list(src: Source) -> str:
    if src.kind != "mcap":
        return ", ".join(src.streams[""].paths()) or "none"
    out = []
    for k, st in src.streams.items():
        try:
            fields = st.paths()[:6]
        except LogError:
            fields = []
        out.append(f"{k} ({', '.join(fields)})" if fields else k)
    return "; ".join(out) or "none"


def _merge(own: Mapping | None, user: Mapping | None, path: str) -> Mapping | None:
    if user is None:
        return own
    if own is None:
        return user
    m = Mapping(
        sources=dict(own.sources),
        units=dict(own.units),
        gauge=dict(own.gauge),
        atmospheric_pressure=user.atmospheric_pressure,
        where=user.where,
    )
    m.sources.update(user.sources)
    for k in user.sources:  # a re-pointed signal does not keep the file's own unit
        m.units.pop(k, None)
        m.gauge.pop(k, None)
    m.units.update(user.units)
    m.gauge.update(user.gauge)
    return m

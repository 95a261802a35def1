"""Checks a log must pass before anything uses it."""

from __future__ import annotations

from typing import Any

import numpy as np

from lugretool.errors import LogError
from lugretool.logs.benchlog import UNIT, LogNotice

#: longest run of NaN samples a column may hold (isolated dropouts are kept as NaN)
MAX_NAN_RUN = 2

#: largest magnitude a signal can physically take, in SI (canonical name prefix -> limit):
#: far beyond any pneumatic or hydraulic bench, so only wrong units or garbage exceed it
PHYSICAL_LIMITS = {
    "position": 1e3,  # m
    "velocity": 1e4,  # m/s
    "acceleration": 1e7,  # m/s^2
    "jerk": 1e10,  # m/s^3
    "pressure": 1e9,  # Pa (10 kbar)
    "force": 1e9,  # N
    "friction": 1e9,  # N
    "measured_friction": 1e9,  # N
    "valve_command": 1e3,  # 1 (normalised to [-1, 1])
}


def physical_limit(canonical: str) -> float | None:
    """The limit of :data:`PHYSICAL_LIMITS` for a canonical name (``true_``/``_ref`` forms too)."""
    name = canonical.removeprefix("true_").removesuffix("_ref").removesuffix("_hat")
    for prefix, limit in PHYSICAL_LIMITS.items():
        if name == prefix or name.startswith(prefix + "_"):
            return limit
    return None


def check_time(time_ns: np.ndarray, where: str, locate: Any) -> None:
    if time_ns.size == 0:
        raise LogError(f"{where}: no messages")
    dt = np.diff(time_ns)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        kind = "duplicate" if dt[bad[0]] == 0 else "decreasing"
        raise LogError(
            f"{where}, {locate(i)}: {kind} timestamp {int(time_ns[i])} ns after "
            f"{int(time_ns[i - 1])} ns (expected strictly increasing time)"
        )


def check_values(
    values: np.ndarray,
    name: str,
    where: str,
    locate: Any,
    max_nan_run: int = MAX_NAN_RUN,
    canonical: str | None = None,
    unit: str = "",
) -> None:
    """No infinities, no long NaN runs and, for a ``canonical`` signal, no value beyond its
    :func:`physical_limit` (``values`` in SI, ``unit`` its SI unit for the message)."""
    inf = np.flatnonzero(np.isinf(values))
    if inf.size:
        i = int(inf[0])
        raise LogError(f"{where}: channel {name!r}, {locate(i)}: {values[i]} (expected a finite number)")
    limit = physical_limit(canonical) if canonical else None
    if limit is not None:
        far = np.flatnonzero(np.abs(values) > limit)
        if far.size:
            i = int(far[0])
            raise LogError(
                f"{where}: channel {name!r}, {locate(i)}: {canonical} = {values[i]:.6g} {unit} is physically "
                f"impossible (expected |{canonical}| <= {limit:.0e} {unit}; wrong unit or a corrupt value?)"
            )
    nan = np.isnan(values)
    if nan.any():
        # length of NaN runs
        d = np.diff(np.concatenate(([0], nan.view(np.int8), [0])))
        starts = np.flatnonzero(d == 1)
        ends = np.flatnonzero(d == -1)
        lengths = ends - starts
        long = np.flatnonzero(lengths > max_nan_run)
        if long.size:
            i = int(starts[long[0]])
            n = int(lengths[long[0]])
            raise LogError(
                f"{where}: channel {name!r}, {locate(i)}: a run of {n} NaN samples "
                f"(expected numbers; at most {max_nan_run} missing in a row)"
            )


def check_physics(
    columns: dict[str, np.ndarray],
    time_ns: np.ndarray,
    where: str,
    units: dict[str, str],
    stroke: float | None = None,
) -> list[LogNotice]:
    """Refuse negative absolute pressures and, with ``stroke`` [m], positions far outside it;
    return a ``unit`` notice per pressure or position channel that looks like another unit
    (bar, mm) than the SI unit it was read as."""
    notices: list[LogNotice] = []

    def at(i: int) -> str:
        return f"t = {(time_ns[i] - time_ns[0]) / 1e9:.6g} s (sample {i})"

    for name, v in columns.items():
        if name.startswith("pressure") or name.startswith("true_pressure"):
            finite = v[np.isfinite(v)]
            if finite.size == 0:
                continue
            neg = np.flatnonzero(v < 0)
            if neg.size:
                i = int(neg[0])
                raise LogError(
                    f"{where}: channel {name!r} at {at(i)}: absolute pressure "
                    f"{v[i]:.6g} Pa is negative (gauge pressure mapped as absolute? "
                    f"use unit '<unit>_gauge')"
                )
            med = float(np.median(finite))
            if med < 100:
                message = (
                    f"{where}: channel {name!r}: median {med:.6g} Pa looks like bar "
                    f"or another unit, not Pa (source unit "
                    f"{units.get(name, 'Pa')!r}); state the unit in the mapping"
                )
                notices.append(LogNotice(UNIT, message, where, name, "bar"))
        elif name in ("position", "position_ref", "true_position"):
            finite = v[np.isfinite(v)]
            if finite.size == 0:
                continue
            if stroke is not None:
                far = np.flatnonzero(np.abs(v) > 1.5 * stroke)
                if far.size:
                    i = int(far[0])
                    raise LogError(
                        f"{where}: channel {name!r} at {at(i)}: position "
                        f"{v[i]:.6g} m is far outside the {stroke:.6g} m stroke "
                        f"(expected |position| <= 1.5 x stroke; wrong unit?)"
                    )
            elif float(np.median(np.abs(finite))) > 5.0:
                message = (
                    f"{where}: channel {name!r}: median |position| "
                    f"{float(np.median(np.abs(finite))):.6g} m looks like mm, not m "
                    f"(source unit {units.get(name, 'm')!r})"
                )
                notices.append(LogNotice(UNIT, message, where, name, "mm"))
    return notices

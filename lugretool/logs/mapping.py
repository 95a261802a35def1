"""Mapping source channels onto canonical signals, and converting their units to SI.

A mapping says, per canonical signal, which source channel feeds it and in which unit the source
is. It can be given as

* a TOML file (``path``)::

      atmospheric_pressure = 101300.0      # Pa, for gauge pressures (default 1.013e5)
      time = "col0"                        # source only: unit from the header, else SI
      position = { source = "col4", unit = "mm" }
      pressure_1 = { source = "col5", unit = "bar", gauge = true }

  ``[channels]`` / ``[units]`` tables (canonical name -> source / unit) work as well;
* a dict with the same content;
* a list of strings: ``position=/joint_states.position[0]`` (a source) or ``pressure_1=bar``
  (a unit, recognised because it is one), ``pressure_1=bar_gauge``,
  ``atmospheric_pressure=101300``.

A unit ending in ``_gauge`` (or ``gauge = true``) marks a gauge pressure; it is converted to
absolute with the atmospheric pressure. ``valve_command`` in ``V`` is scaled as
``(u - 5 V) / 5 V``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from collections.abc import Mapping as AbcMapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._io import read_toml
from lugretool.errors import LogError
from lugretool.signals import SIGNALS, UNITS

#: default atmospheric pressure used for gauge pressures [Pa]
ATMOSPHERIC_PRESSURE = 1.013e5

# unit -> (dimension, factor to SI); time converts to seconds here (ns done by the caller)
_UNITS: dict[str, tuple[str, float]] = {
    "m": ("m", 1.0),
    "mm": ("m", 1e-3),
    "um": ("m", 1e-6),
    "µm": ("m", 1e-6),
    "cm": ("m", 1e-2),
    "pa": ("Pa", 1.0),
    "kpa": ("Pa", 1e3),
    "bar": ("Pa", 1e5),
    "mbar": ("Pa", 1e2),
    "mpa": ("Pa", 1e6),
    "psi": ("Pa", 6894.757293168361),
    "n": ("N", 1.0),
    "kn": ("N", 1e3),
    "mn": ("N", 1e-3),
    "un": ("N", 1e-6),
    "µn": ("N", 1e-6),
    "s": ("s", 1.0),
    "ms": ("s", 1e-3),
    "us": ("s", 1e-6),
    "µs": ("s", 1e-6),
    "ns": ("s", 1e-9),
    "m/s": ("m/s", 1.0),
    "mm/s": ("m/s", 1e-3),
    "m_s": ("m/s", 1.0),
    "mm_s": ("m/s", 1e-3),
    "m/s^2": ("m/s^2", 1.0),
    "mm/s^2": ("m/s^2", 1e-3),
    "m/s2": ("m/s^2", 1.0),
    "mm/s2": ("m/s^2", 1e-3),
    "m/s^3": ("m/s^3", 1.0),
    "n/m": ("N/m", 1.0),
    "n s/m": ("N s/m", 1.0),
    "ns/m": ("N s/m", 1.0),
    "1": ("1", 1.0),
    "-": ("1", 1.0),
    "%": ("1", 1e-2),
    "v": ("V", 1.0),
}
# case matters for these: mPa would be milli, MPa mega; mN vs MN -- keep the written spelling
_CASED = {"MPa": ("Pa", 1e6), "mPa": ("Pa", 1e-3), "mN": ("N", 1e-3), "MN": ("N", 1e6)}


@dataclass(frozen=True)
class Unit:
    text: str  # as written, e.g. "bar_gauge"
    dimension: str
    factor: float
    gauge: bool = False


def parse_unit(text: str) -> Unit | None:
    """``"mm"`` -> Unit; ``"bar_gauge"`` / ``"bar (gauge)"`` / ``"barg"`` -> gauge; else None."""
    t = text.strip()
    gauge = False
    low = t.lower()
    for suffix in ("_gauge", " gauge", "(gauge)", " (gauge)", "_g"):
        if low.endswith(suffix) and len(t) > len(suffix):
            t = t[: -len(suffix)].strip()
            gauge = True
            break
    else:
        if low in ("barg", "psig", "kpag"):
            t, gauge = t[:-1], True
    if t in _CASED:
        dim, f = _CASED[t]
    elif t.lower() in _UNITS:
        dim, f = _UNITS[t.lower()]
    else:
        return None
    if gauge and dim != "Pa":
        return None
    return Unit(text.strip(), dim, f, gauge)


def is_unit(text: str) -> bool:
    return parse_unit(text) is not None


def _dimension_of(canonical: str) -> str:
    u = UNITS[canonical]
    return u


def convert(
    values: np.ndarray,
    canonical: str,
    unit: Unit | None,
    *,
    atmospheric_pressure: float = ATMOSPHERIC_PRESSURE,
    where: str = "",
) -> np.ndarray:
    """Convert ``values`` in ``unit`` to the SI unit of ``canonical`` (time: to seconds)."""
    values = np.asarray(values, np.float64)
    if unit is None:
        return values
    target = _dimension_of(canonical)
    if canonical == "valve_command" and unit.dimension == "V":
        return (values - 5.0) / 5.0
    if unit.dimension != target:
        raise LogError(f"{where}: unit {unit.text!r} does not fit {canonical} (its SI unit is {target})")
    with np.errstate(over="ignore"):
        out = values * unit.factor if unit.factor != 1.0 else values.copy()
    overflow = np.isinf(out) & np.isfinite(values)
    if np.any(overflow):
        row = int(np.nonzero(overflow)[0][0])
        raise LogError(f"{where}: row {row}: {values[row]!r} {unit.text} is beyond the float range in SI")
    if unit.gauge:
        out = out + atmospheric_pressure
    return out


# --------------------------------------------------------------------------- header parsing

_BRACKET = re.compile(r"^\s*(.*?)\s*[\[(]\s*([^\])]*?)\s*[\])]\s*$")


def bracket_unit(header: str) -> tuple[str, str] | None:
    """``"position [furlong]"`` -> ``("position", "furlong")``: a unit written in brackets,
    known or not; None when the header has no ``[...]``."""
    m = _BRACKET_SQUARE.match(header)
    return (m.group(1), m.group(2)) if m and m.group(2) else None


_BRACKET_SQUARE = re.compile(r"^\s*(.*?)\s*\[\s*([^\]]*?)\s*\]\s*$")


def split_header(header: str) -> tuple[str, str | None]:
    """``"position [mm]"`` -> ``("position", "mm")``; ``"position_mm"`` -> same when the
    prefix is a canonical name and the suffix a unit; otherwise ``(header, None)``."""
    m = _BRACKET.match(header)
    if m and m.group(2) and is_unit(m.group(2)):
        return m.group(1), m.group(2)
    h = header.strip()
    if h in SIGNALS:
        return h, None
    # position_mm, pressure_1_bar_gauge, velocity_mm_s
    for i in range(len(h)):
        if h[i] == "_" and h[:i].lower() in SIGNALS and is_unit(h[i + 1 :]):
            return h[:i], h[i + 1 :]
    return h, None


def canonical_of(name: str) -> str | None:
    low = name.strip().lower().replace(" ", "_")
    return low if low in SIGNALS else None


# ------------------------------------------------------------------------------- mapping


@dataclass
class Mapping:
    """Canonical signal -> source channel, plus source units."""

    sources: dict[str, str] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    gauge: dict[str, bool] = field(default_factory=dict)
    atmospheric_pressure: float = ATMOSPHERIC_PRESSURE
    where: str = "mapping"

    def unit(self, canonical: str, header_unit: str | None = None) -> Unit | None:
        text = self.units.get(canonical, header_unit)
        if text is None:
            if self.gauge.get(canonical):
                return Unit("Pa_gauge", "Pa", 1.0, True)
            return None
        u = parse_unit(text)
        if u is None:
            raise LogError(
                f"{self.where}: unknown unit {text!r} for {canonical} (supported: {', '.join(supported_units())})"
            )
        if self.gauge.get(canonical) and not u.gauge:
            if u.dimension != "Pa":
                raise LogError(f"{self.where}: gauge is only meaningful for pressures, not {canonical}")
            u = Unit(u.text + "_gauge", u.dimension, u.factor, True)
        return u

    def to_dict(self) -> dict:
        out: dict = {"atmospheric_pressure": self.atmospheric_pressure}
        for name in sorted(set(self.sources) | set(self.units) | set(self.gauge)):
            entry: dict = {}
            if name in self.sources:
                entry["source"] = self.sources[name]
            if name in self.units:
                entry["unit"] = self.units[name]
            if self.gauge.get(name):
                entry["gauge"] = True
            out[name] = entry
        return out


def supported_units() -> list[str]:
    return [
        "m",
        "mm",
        "um",
        "cm",
        "Pa",
        "kPa",
        "bar",
        "mbar",
        "MPa",
        "psi",
        "N",
        "kN",
        "mN",
        "uN",
        "s",
        "ms",
        "us",
        "ns",
        "m/s",
        "mm/s",
        "m/s^2",
        "1",
        "%",
        "V (valve_command)",
        "<pressure unit>_gauge",
    ]


def _check_name(name: str, where: str) -> str:
    if name not in SIGNALS:
        raise LogError(f"{where}: {name!r} is not a canonical signal (known: {', '.join(SIGNALS)})")
    return name


def _float(value: Any, key: str, where: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise LogError(f"{where}: {key} must be a number, got {value!r}") from None


def load_mapping(spec: Any) -> Mapping | None:
    """Build a :class:`Mapping` from a TOML path, a dict, a list of ``name=value`` strings or a
    Mapping (returned as is). ``None`` gives ``None``."""
    if spec is None or isinstance(spec, Mapping):
        return spec
    if isinstance(spec, str | Path) and not (isinstance(spec, str) and "=" in spec):
        p = Path(spec)
        data = read_toml(p, error=LogError, what="mapping")
        return _from_dict(data, str(p))
    if isinstance(spec, str):
        spec = [spec]
    if isinstance(spec, AbcMapping):
        return _from_dict(dict(spec), "mapping")
    if isinstance(spec, Iterable):
        return _from_strings(list(spec))
    raise LogError(f"mapping: expected a TOML path, a dict or name=value strings, got {type(spec).__name__}")


def _from_strings(items: list) -> Mapping:
    m = Mapping(where="mapping")
    for item in items:
        if not isinstance(item, str) or "=" not in item:
            raise LogError(f"mapping: expected name=value, got {item!r}")
        key, value = (s.strip() for s in item.split("=", 1))
        if key == "atmospheric_pressure":
            m.atmospheric_pressure = _float(value, key, "mapping")
            continue
        if key.endswith(".gauge"):
            m.gauge[_check_name(key[:-6], "mapping")] = value.lower() in ("1", "true", "yes")
            continue
        if key.endswith(".unit"):
            m.units[_check_name(key[:-5], "mapping")] = value
            continue
        _check_name(key, "mapping")
        if is_unit(value):
            m.units[key] = value
        else:
            m.sources[key] = value
    _validate(m)
    return m


def _from_dict(data: dict, where: str) -> Mapping:
    m = Mapping(where=where)
    for key, value in data.items():
        if key == "atmospheric_pressure":
            m.atmospheric_pressure = _float(value, key, where)
        elif key in ("channels", "sources") and isinstance(value, dict):
            for k, v in value.items():
                m.sources[_check_name(k, where)] = str(v)
        elif key == "units" and isinstance(value, dict):
            for k, v in value.items():
                m.units[_check_name(k, where)] = str(v)
        elif key == "gauge" and isinstance(value, dict):
            for k, v in value.items():
                m.gauge[_check_name(k, where)] = bool(v)
        elif isinstance(value, dict):
            _check_name(key, where)
            for k, v in value.items():
                if k == "source":
                    m.sources[key] = str(v)
                elif k == "unit":
                    m.units[key] = str(v)
                elif k == "gauge":
                    m.gauge[key] = bool(v)
                elif k == "atmospheric_pressure":
                    m.atmospheric_pressure = _float(v, k, where)
                else:
                    raise LogError(f"{where}: unknown key {key}.{k} (expected source, unit, gauge)")
        elif isinstance(value, str):
            _check_name(key, where)
            if is_unit(value):
                m.units[key] = value
            else:
                m.sources[key] = value
        else:
            raise LogError(f"{where}: {key} must be a source string or a table, got {value!r}")
    _validate(m)
    return m


def _validate(m: Mapping) -> None:
    for name in m.units:
        m.unit(name)  # raises for unknown units
    if not np.isfinite(m.atmospheric_pressure) or m.atmospheric_pressure <= 0:
        raise LogError(f"{m.where}: atmospheric_pressure must be a positive number of Pa")


def mapping_from_options(maps: Any = (), units: Any = (), mapping_file: str | Path | None = None) -> Any:
    """What ``--map name=channel``, ``--unit name=unit`` and ``--mapping FILE`` options mean,
    in the form :func:`load_mapping` (and ``read_log``) take: the file, or the strings with
    each unit written ``name.unit=unit``; None when nothing was given."""
    if mapping_file is not None:
        if maps or units:
            from lugretool.errors import UsageError

            raise UsageError("give either --mapping FILE or --map/--unit options, not both")
        return str(mapping_file)
    from lugretool.errors import UsageError

    entries: list[str] = []
    given: dict[tuple[str, str], str] = {}
    for text in maps or []:
        name, equals, value = (part.strip() for part in text.partition("="))
        if not equals or not name or not value:
            raise UsageError(f"--map {text!r} must look like name=channel, e.g. position=/joint_states.position[0]")
        kind = (name, "unit" if is_unit(value) else "channel")  # --map name=unit states its unit
        if kind in given:
            raise UsageError(f"--map {name} is given twice: {given[kind]!r} and {text!r}; give one")
        given[kind] = text
        entries.append(text)
    said: dict[str, str] = {}
    for text in units or []:
        name, _, unit = text.partition("=")
        if not name.strip() or not unit.strip():
            raise UsageError(f"--unit {text!r} must look like pressure_1=bar")
        if name.strip() in said:
            raise UsageError(f"--unit {name.strip()} is given twice: {said[name.strip()]!r} and {text!r}; give one")
        said[name.strip()] = text
        entries.append(f"{name.strip()}.unit={unit.strip()}")
    return entries or None

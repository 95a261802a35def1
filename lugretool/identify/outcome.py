"""What a friction identification found and writes: its result record, the refusal to guess, the
base values kept, the geometry used, and the plant file's header and per-value sources."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lugretool.errors import IdentificationError
from lugretool.identify.idim import InverseDynamicsFit
from lugretool.identify.levels import CoulombLevels, levels_trend
from lugretool.identify.mapfit import MAP_PARAMETERS, FrictionFit
from lugretool.identify.mapprofile import MAP_HINTS, stribeck_hint
from lugretool.identify.plantfile import Base, base_lines, plant_sources, source_names
from lugretool.identify.plateau import Plateau
from lugretool.identify.results import Estimate, FitResult, judged
from lugretool.params import Friction, Setup
from lugretool.results import ResultMethods, estimates_frame


@dataclass
class FrictionIdentification(ResultMethods):
    """What :func:`~lugretool.identify.friction.identify_friction` found and wrote."""

    method: str
    sources: list[str]
    base: str  #: where the values not identified came from
    setup: Setup  #: the full Setup written (plant groups)
    fit: FitResult | None
    plateaus: list[Plateau] = field(default_factory=list)
    #: detected but not steady enough (left out of the fit), each with its reason
    rejected: list[Plateau] = field(default_factory=list)
    levels: list[CoulombLevels] = field(default_factory=list)
    #: (source, time [s], velocity [m/s]) of each log the plateaus came from
    traces: list[tuple[str, np.ndarray, np.ndarray]] = field(default_factory=list)
    mass: float = math.nan  #: moving mass used (or fitted by idim) [kg]
    area: float = math.nan  #: piston area used [m^2]
    drive: str = ""
    warnings: list[str] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    out: Path | None = None
    #: the friction record of the base setup (start values and fall-backs)
    prior: Friction | None = None
    #: the base the identification started from
    base_record: Base | None = None
    #: whether ``mass`` was identified (idim) rather than given or kept
    mass_identified: bool = False
    #: the force-driven plant an idim fit of a force-driven axis wrote
    #: (:class:`lugretool.params.axis.ForcePlant`), else None
    axis: Any = None
    #: the per-value sources and the header of that plant file
    axis_file: tuple[dict[str, str], str] = ({}, "")

    @property
    def friction(self) -> Friction:
        return self.setup.plant.friction

    def summary(self) -> str:
        lines = [f"base: {self.base}" if self.axis is not None else f"base: {self.base} (every value not identified)"]
        if self.fit is not None:
            for e in self.fit.estimates:
                if e.identified:
                    lines.append(f"{e.label} = {e.value:.6g} {e.unit}  (95 % CI {e.ci95[0]:.6g} .. {e.ci95[1]:.6g})")
                else:
                    why = f": {e.reason}" if e.reason else ""
                    kept = getattr(self.friction, e.name, None) if e.name != "mass" else self.mass
                    note = f"; written: the base value {kept:.6g} {e.unit}" if kept is not None else ""
                    lines.append(f"{e.label} = {e.value:.6g} {e.unit}  (not identified{why}{note})")
            lines.append(
                f"R^2 = {self.fit.r_squared:.6f}, condition number "
                f"{self.fit.condition_number:.3g}, rms residual "
                f"{self.fit.rms_residual:.4g} N"
            )
        for lv in self.levels:
            lines.append(
                f"{Path(lv.source).name}: {lv.pressure / 1e5:.3g} bar gauge: +{lv.positive:.4f} N / {lv.negative:.4f} N"
                f"; settled +{lv.settled_positive:.4f} N (95 % CI {lv.positive_ci95[0]:.4f} .. "
                f"{lv.positive_ci95[1]:.4f}) / {lv.settled_negative:.4f} N ({lv.negative_ci95[0]:.4f} .. "
                f"{lv.negative_ci95[1]:.4f})"
            )
        if len(self.levels) > 1:
            lines.append(levels_trend(self.levels))
        if self.mass_identified:
            lines.append(f"moving mass {self.mass:.6g} kg identified (written to the plant file)")
        return "\n".join(lines)

    def to_pandas(self) -> Any:
        """The estimates with their 95 % intervals (``levels``: one row per log and direction)."""
        import pandas as pd

        if self.levels:
            rows = [
                {
                    "source": lv.source,
                    "pressure": lv.pressure,
                    "positive": lv.positive,
                    "negative": lv.negative,
                    "settled_positive": lv.settled_positive,
                    "settled_negative": lv.settled_negative,
                }
                for lv in self.levels
            ]
            return pd.DataFrame(rows)
        return estimates_frame(self.fit.estimates if self.fit is not None else [])


class UndeterminedError(IdentificationError):
    """The data do not determine parameters the method identifies; ``.estimates`` lists them,
    ``.names`` the logs and ``.result`` holds what was found (for a report of the refusal)."""

    def __init__(self, estimates: Sequence[Estimate], names: str, report: Any = None, result: Any = None) -> None:
        self.estimates = tuple(estimates)
        self.names = names
        self.result = result
        parts = [f"{e.label}: {e.reason}; {e.hint}" if e.hint else f"{e.label}: {e.reason}" for e in self.estimates]
        text = (
            f"{names}: the data do not determine {', '.join(e.label for e in self.estimates)} ("
            + "; ".join(parts)
            + "); no plant file written"
            + (f" (report in {report})" if report is not None else "")
            + "; keep_undetermined writes the rest and keeps the base values of these"
        )
        super().__init__(text)


#: the parameters each method identifies, and what data determine them
JUDGED = {
    "plateau": MAP_PARAMETERS,
    "idim": ("coulomb_friction", "sigma2", "mass"),
}
IDIM_HINTS = {
    "coulomb_friction": "move in both directions at several steady speeds",
    "sigma2": "move over a wider range of speeds (the viscous slope needs slow and fast motion)",
    "mass": "excite the inertia: add accelerations (steps, or a sine sweep) or give the mass",
}


def judge(result: FrictionIdentification) -> list[Estimate]:
    """Mark what the data do not determine; return those estimates."""
    fit = result.fit
    if fit is None or result.method not in JUDGED:
        return []
    names = JUDGED[result.method]
    if result.method == "plateau":
        assert result.prior is not None
        hints = {**MAP_HINTS, "static_friction": stribeck_hint(result.prior.stribeck_velocity)}
        hints["stribeck_velocity"] = hints["static_friction"]
    else:
        hints = IDIM_HINTS
    estimates = judged(fit, names, hints)
    result.fit = dataclasses.replace(fit, estimates=estimates)
    return [e for e in estimates if e.name in names and not e.identified and e.reason]


def keep_priors(result: FrictionIdentification, undetermined: list[Estimate]) -> None:
    """Write the base values of the undetermined parameters, and say so."""
    prior = result.prior
    assert prior is not None
    friction = result.setup.plant.friction
    changes = {e.name: getattr(prior, e.name) for e in undetermined if e.name in MAP_PARAMETERS}
    values = {k: changes.get(k, getattr(friction, k)) for k in MAP_PARAMETERS}
    values["static_friction"] = max(values["static_friction"], values["coulomb_friction"])
    friction = dataclasses.replace(friction, **values)
    result.setup = result.setup.replace(plant=dataclasses.replace(result.setup.plant, friction=friction))
    if any(e.name == "mass" for e in undetermined):
        result.mass = result.setup.plant.cylinder.moving_mass
        result.mass_identified = False
    for e in undetermined:
        result.warnings.append(f"{e.label} is not determined ({e.reason}): kept the base value; {e.hint}")


def apply_geometry(result: FrictionIdentification, mass: float | None, area: float | None) -> None:
    """Write the moving mass and the piston area used (given, or the idim mass) into the setup."""
    cylinder = result.setup.plant.cylinder
    changes = {}
    if mass is not None or result.mass_identified:
        changes["moving_mass"] = float(result.mass)
    if area is not None:
        changes["area"] = float(result.area)
    if changes:
        cylinder = dataclasses.replace(cylinder, **changes)
        result.setup = result.setup.replace(plant=dataclasses.replace(result.setup.plant, cylinder=cylinder))


def plant_header(result: FrictionIdentification) -> str:
    lines = [
        f"Plant identified by lugretool identify friction --method {result.method}",
        f"from {source_names(result.sources)}.",
    ]
    if result.fit is not None:
        ided = [e.label for e in result.fit.estimates if e.identified and e.name in MAP_PARAMETERS]
        kept = [e.label for e in result.fit.estimates if not e.identified and e.name != "offset"]
        lines.append(f"Identified: {', '.join(ided) or 'none'} (friction group).")
        if kept:
            lines.append(f"Not determined by the data (base value kept): {', '.join(kept)}.")
        if isinstance(result.fit, FrictionFit) and len(result.fit.branches) == 2:
            lines.append("Branches fitted separately; the file holds their mean.")
        if result.fit.offset:
            lines.append(f"Force offset {result.fit.offset:.4g} N identified (not a model parameter, not written).")
    if result.levels:
        lines.append("Identified: friction.coulomb_friction (mean Coulomb level).")
    geometry = _geometry_sources(result)
    if geometry:
        lines.append("Geometry: " + "; ".join(f"{k} {v}" for k, v in geometry.items()) + ".")
    if result.base_record is not None:
        lines += base_lines(result.base_record)
    lines.append(f"Base (every other value): {result.base}.")
    return "\n".join(lines)


def _geometry_sources(result: FrictionIdentification) -> dict[str, str]:
    out = {}
    base = result.base_record.setup.plant.cylinder if result.base_record is not None else None
    cylinder = result.setup.plant.cylinder
    if result.mass_identified:
        e = result.fit.estimate("mass") if result.fit is not None else None
        ci = f", 95 % CI {e.ci95[0]:.4g}..{e.ci95[1]:.4g}" if e is not None else ""
        out["cylinder.moving_mass"] = f"identified, idim{ci}, from {source_names(result.sources)}"
    elif base is not None and cylinder.moving_mass != base.moving_mass:
        out["cylinder.moving_mass"] = "given for this identification"
    if base is not None and cylinder.area != base.area:
        out["cylinder.area"] = "given for this identification"
    return out


def plant_file_sources(result: FrictionIdentification) -> dict[str, str]:
    names = source_names(result.sources)
    base = result.base_record
    earlier = base.sources if base is not None else {}
    changed: dict[str, str] = {}

    def kept(key: str, text: str) -> None:
        if key not in earlier:  # a value an earlier step identified keeps its source
            changed[key] = text

    if result.fit is not None:
        for e in result.fit.estimates:
            key = f"friction.{e.name}"
            if e.name in MAP_PARAMETERS and e.identified:
                changed[key] = f"identified, {result.method}, 95 % CI {e.ci95[0]:.4g}..{e.ci95[1]:.4g}, from {names}"
            elif e.name in MAP_PARAMETERS:
                kept(key, f"not determined by {names}: kept from the base")
        if isinstance(result.fit, InverseDynamicsFit):
            kept("friction.static_friction", "not identified by idim: kept from the base")
            kept("friction.stribeck_velocity", "not identified by idim: kept from the base")
    if result.levels:
        changed["friction.coulomb_friction"] = f"identified, mean Coulomb level of {names}"
    changed.update(_geometry_sources(result))
    return plant_sources(result.setup, changed, base)

"""The plant file of a force-driven fit: the model IDIM identified, and nothing it did not.

An IDIM fit whose drive is a measured or commanded force (``--drive force``, an electric axis
such as EMPS) writes a force-driven plant file (:mod:`lugretool.params.axis`): the moving mass,
the Coulomb and viscous friction (per direction when fitted so), the force offset, the static
friction set to the Coulomb level (Coulomb + viscous has no Stribeck peak) and the recipe of the
fit (filter, border, decimation), so that ``validate`` scores the same model on the same
derivatives. No pneumatic group and no bristle value is written: the fit determines none. A
force-driven base plant file (``--plant``) supplies what the fit did not determine (the offset
when it is not fitted), and the file says which values came from it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from lugretool.identify.idim import InverseDynamicsFit
from lugretool.identify.plantfile import source_names
from lugretool.params.axis import ForcePlant, Identification, Mechanics, StaticFriction, save_force_plant


def _ci(e: Any, names: str) -> str:
    return f"identified, idim, 95 % CI {e.ci95[0]:.4g}..{e.ci95[1]:.4g}, from {names}"


def force_plant_of_fit(
    fit: InverseDynamicsFit, logs: list[str], base: ForcePlant | None, base_name: str, mass_given: bool
) -> tuple[ForcePlant, dict[str, str], str]:
    """The force-driven plant of an IDIM fit, the source of each value and the file's header."""
    names = source_names(logs)
    sources: dict[str, str] = {}
    values = {(e.name, e.branch): e for e in fit.estimates}
    asymmetric = ("coulomb_friction", "positive") in values
    branch = "positive" if asymmetric else ""
    fc, fv = values[("coulomb_friction", branch)], values[("sigma2", branch)]
    friction: dict[str, Any] = {
        "coulomb_friction": float(fc.value),
        "static_friction": float(fc.value),
        "sigma2": float(fv.value),
    }
    sources["friction.coulomb_friction"] = _ci(fc, names)
    sources["friction.sigma2"] = _ci(fv, names)
    no_peak = "set to Fc: the idim model is Coulomb + viscous"
    sources["friction.static_friction"] = no_peak
    if asymmetric:
        fcn, fvn = values[("coulomb_friction", "negative")], values[("sigma2", "negative")]
        friction.update(
            coulomb_friction_negative=float(fcn.value),
            static_friction_negative=float(fcn.value),
            sigma2_negative=float(fvn.value),
        )
        sources["friction.coulomb_friction_negative"] = _ci(fcn, names)
        sources["friction.sigma2_negative"] = _ci(fvn, names)
        sources["friction.static_friction_negative"] = no_peak
    from_base: list[str] = []
    if ("offset", "") in values:
        offset = float(values[("offset", "")].value)
        sources["mechanics.force_offset"] = _ci(values[("offset", "")], names)
    elif base is not None:
        offset = base.mechanics.force_offset
        sources["mechanics.force_offset"] = f"not fitted: from {base_name}"
        from_base.append("mechanics.force_offset")
    else:
        offset = 0.0
        sources["mechanics.force_offset"] = (
            "not fitted (separate directions absorb it)" if asymmetric else "not fitted: none (fit it with --offset)"
        )
    if mass_given:
        sources["mechanics.moving_mass"] = "given for this identification"
    else:
        sources["mechanics.moving_mass"] = _ci(values[("mass", "")], names)
    recipe = Identification(
        method="idim",
        cutoff=float(fit.cutoff),
        order=int(fit.order),
        border=int(fit.border),
        decimation=int(fit.decimation),
        relative_error=float(fit.relative_error),
    )
    for key in ("cutoff", "order", "border", "decimation"):
        sources[f"identification.{key}"] = "used by the fit"
    sources["identification.relative_error"] = f"of the fit on {names}"
    plant = ForcePlant(Mechanics(float(fit.mass), offset), StaticFriction(**friction), recipe)
    lines = [
        f"Force-driven plant identified by lugretool identify friction --method idim from {names}.",
        "Model: M a = F - Fv v - Fc sign(v) - offset"
        + (", per direction" if asymmetric else "")
        + " (Coulomb + viscous: the static map with Fs = Fc, no bristle state).",
        "Not written: no cylinder, air or valve (a force drives the mass), no bristle stiffness or damping"
        " and no Stribeck velocity (not identified by idim).",
    ]
    if from_base:
        lines.append(f"From {base_name}: {', '.join(from_base)}.")
    if not math.isfinite(fit.relative_error):  # pragma: no cover - a fit always has one
        lines.append("relative error undefined")
    return plant, sources, "\n".join(lines)


def write_force_plant(plant: ForcePlant, out: str | Path, sources: dict[str, str], header: str) -> Path:
    """Write the force-driven plant file ``out`` atomically."""
    return save_force_plant(plant, out, sources, header)


def is_force_driven_fit(drive: str, logs: list, base_kind: str) -> bool:
    """Whether an idim fit describes a force-driven axis: the drive is the force channel and no
    plant file or log parameters describe a pneumatic bench."""
    if base_kind != "preset":
        return False
    if drive == "force":
        return True
    pressures = any("pressure_1" in g.columns or "pressure_2" in g.columns for g in logs)
    return drive == "auto" and not pressures and all("force" in g.columns for g in logs)


def as_force_driven(result: Any, base: Any, base_name: str, mass_given: bool) -> None:
    """Make ``result`` the fit of a force-driven axis: its plant file holds the idim model only."""
    assert isinstance(result.fit, InverseDynamicsFit)
    plant_record, sources, header = force_plant_of_fit(result.fit, result.sources, base, base_name, mass_given)
    result.axis, result.axis_file = plant_record, (sources, header)
    result.base = base_name or "none (a force-driven fit writes only what it identified)"
    result.warnings = [w for w in result.warnings if not w.startswith("inverse dynamics identifies Coulomb")]
    result.warnings.append(
        "force-driven axis: the plant file holds the idim model, M a = F - Fv v - Fc sign(v) - offset "
        "(static friction Fs = Fc, no Stribeck peak, no bristle state) and the recipe of the fit"
    )

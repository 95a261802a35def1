"""Static friction identification (docs/model.md section 7): plateaus, inverse dynamics, levels.

Three procedures, from bench logs in canonical signals, one module each:

- **plateau** (the paper's, :mod:`lugretool.identify.plateau` and
  :mod:`lugretool.identify.mapfit`): hold constant velocities, take the friction of each
  plateau as the mean of eq. (1) solved for it, ``A (p1 - p2) - M a`` (or ``force - M a`` with
  a load cell), and fit the static map
  ``F(v) = sign(v) (Fc + (Fs - Fc) exp(-(v/vs)^2)) + sigma2 v`` to the plateau means;
- **idim** (inverse dynamics, :mod:`lugretool.identify.idim`): linear least squares,
  ``drive = M a + Fv v + Fc sign(v) + offset``, over all samples with a force drive (the
  published recipe), over those away from velocity reversals with a pneumatic one;
- **levels** (:mod:`lugretool.identify.levels`): one Coulomb level per direction, the mean of
  the friction samples above and below their mean, as in Zillen's O-ring measurements.

:func:`identify_friction` reads the logs, runs one of them (a table from method name to
function) and writes the plant file and the report. Every fit returns a
:class:`lugretool.identify.results.FitResult` whose ``.friction`` is the
:class:`lugretool.params.Friction` record the model takes; a parameter the data cannot
determine keeps its prior value and the result says so in ``warnings``.

References
----------
.. [1] M. R. Sobczyk, V. I. Gervini, E. A. Perondi, M. A. B. Cunha, "A continuous version of the
   LuGre friction model applied to the adaptive control of a pneumatic servo system",
   J. Franklin Institute 353, 2016. doi:10.1016/j.jfranklin.2016.06.003
.. [2] M. Gautier, "Dynamic identification of robots with power model", Proc. IEEE ICRA 1997.
.. [3] E. Zillen, "3D-printed pneumatic actuator", MSc thesis, TU Delft, 2021 (O-ring friction).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._compat import renamed_keywords
from lugretool.errors import IdentificationError, UsageError
from lugretool.executor import SERIAL, Executor, executor
from lugretool.filters.zero_phase import sample_rate, zero_phase_derivatives, zero_phase_lowpass
from lugretool.identify.axisfile import as_force_driven, is_force_driven_fit, write_force_plant
from lugretool.identify.drive import DRIVES, check_drive, drive_force
from lugretool.identify.idim import InverseDynamicsFit, NotAFrictionError, fit_inverse_dynamics
from lugretool.identify.inputs import per_log, read_logs
from lugretool.identify.levels import CoulombLevels, coulomb_levels, levels_trend
from lugretool.identify.mapfit import (
    LOSSES,
    MAP_PARAMETERS,
    FrictionFit,
    check_loss,
    fit_static_friction,
    static_map,
)
from lugretool.identify.options import (
    METHOD_OPTIONS,
    FrictionOptions,
    IdimOptions,
    LevelsOptions,
    PlateauOptions,
)
from lugretool.identify.outcome import (
    FrictionIdentification,
    UndeterminedError,
    apply_geometry,
    judge,
    keep_priors,
    plant_file_sources,
    plant_header,
)
from lugretool.identify.plantfile import (
    base_setup,
    source_names,
    write_plant,
)
from lugretool.identify.plateau import Plateau, detect_plateaus, friction_outliers, plateaus_of_log, segments_from_file
from lugretool.identify.results import Estimate, FitResult
from lugretool.identify.ripple import fit_plateau_map
from lugretool.params.axis import is_force_plant_file, load_force_plant

__all__ = [
    "DRIVES",
    "LOSSES",
    "MAP_PARAMETERS",
    "METHODS",
    "CoulombLevels",
    "Estimate",
    "FitResult",
    "FrictionFit",
    "FrictionIdentification",
    "IdimOptions",
    "InverseDynamicsFit",
    "LevelsOptions",
    "Plateau",
    "PlateauOptions",
    "UndeterminedError",
    "coulomb_levels",
    "detect_plateaus",
    "drive_force",
    "fit_inverse_dynamics",
    "fit_static_friction",
    "identify_friction",
    "levels_trend",
    "plateaus_of_log",
    "sample_rate",
    "static_map",
    "zero_phase_derivatives",
    "zero_phase_lowpass",
]

METHODS = ("plateau", "idim", "levels")


@dataclass(frozen=True)
class _Options:
    """The options of one identification, as :func:`identify_friction` received them."""

    asymmetric: bool
    offset: bool
    loss: str
    segments: object
    mass: float | None
    drive: str
    min_speed: float | None
    min_travel: float | None
    min_duration: float
    settle: float
    tolerance: float
    cutoff: float | None
    max_variation: float
    drop: int

    @staticmethod
    def of(options: FrictionOptions, mass: float | None, drive: str) -> _Options:
        """The options a method's function reads, from the method's options dataclass."""
        plateau = options if isinstance(options, PlateauOptions) else PlateauOptions()
        idim = options if isinstance(options, IdimOptions) else None
        return _Options(
            asymmetric=getattr(options, "asymmetric", False),
            offset=getattr(options, "offset", False),
            loss=plateau.loss,
            segments=plateau.segments if options is plateau else None,
            mass=mass,
            drive=drive,
            min_speed=idim.min_speed if idim is not None else plateau.min_speed,
            min_travel=idim.min_travel if idim is not None else None,
            min_duration=plateau.min_duration,
            settle=plateau.settle,
            tolerance=plateau.tolerance,
            cutoff=idim.cutoff if idim is not None else plateau.cutoff,
            max_variation=plateau.max_variation,
            drop=options.drop if isinstance(options, LevelsOptions) else LevelsOptions().drop,
        )


# ------------------------------------------------------------------------------ the methods


def _log_levels(task: Any) -> tuple[CoulombLevels, str]:
    """The Coulomb levels of one log and the drive's description (one task of ``levels``)."""
    log, area, drive, p0, drop = task
    force, text = drive_force(log, area, drive, atmospheric_pressure=p0)
    gauge = None
    for name in ("pressure_1", "pressure_2"):
        if name in log.columns:
            gauge = log[name] - p0
    return coulomb_levels(force, drop=drop, pressure=gauge, source=log.source), text


def _levels(result: FrictionIdentification, logs: list, paths: list[str], o: _Options, ex: Executor) -> None:
    setup, prior = result.setup, result.prior
    assert prior is not None
    p0 = setup.plant.air.atmospheric_pressure
    drive = "force+pneumatic" if o.drive == "auto" else o.drive
    tasks = [(log, result.area, drive, p0, o.drop) for log in logs]
    for levels, text in per_log(ex, _log_levels, tasks, paths):
        result.drive = text
        result.levels.append(levels)
    mean_level = float(np.mean([lv.coulomb for lv in result.levels]))
    try:
        fs = max(prior.static_friction, mean_level)
        friction = dataclasses.replace(prior, coulomb_friction=mean_level, static_friction=fs)
    except Exception as err:
        raise IdentificationError(f"the Coulomb levels give no valid friction: {err}") from None
    result.setup = setup.replace(plant=dataclasses.replace(setup.plant, friction=friction))
    if len(result.levels) > 1:
        result.warnings.append(
            "levels: the plant file holds the mean Coulomb level of all logs (one per supply pressure in the report)"
        )


def _explicit_segments(segments: Any, paths: list[str]) -> dict[int, list[tuple[float, float]]]:
    if isinstance(segments, str | Path):
        return segments_from_file(Path(segments), paths)
    if isinstance(segments, dict):
        return {int(k): list(v) for k, v in segments.items()}
    if segments is not None:
        return {0: list(segments)}
    return {}


def _log_plateaus(task: Any) -> tuple[list[Plateau], list[Plateau], list]:
    """The plateaus of one log, those left out and its velocity trace (one task of ``plateau``)."""
    log, options = task
    rejected: list[Plateau] = []
    trace: list = []
    found = plateaus_of_log(log, **options, rejected=rejected, trace=trace)
    return found, rejected, trace


def _plateau(result: FrictionIdentification, logs: list, paths: list[str], o: _Options, ex: Executor) -> None:
    setup, prior = result.setup, result.prior
    assert prior is not None
    p0 = setup.plant.air.atmospheric_pressure
    explicit = _explicit_segments(o.segments, paths)
    min_speed = 1e-3 if o.min_speed is None else o.min_speed
    tasks, names = [], []
    for i, log in enumerate(logs):
        given = explicit.get(i) if explicit else None
        if explicit and given is None:
            continue
        options = {
            "mass": result.mass,
            "area": result.area,
            "atmospheric_pressure": p0,
            "segments": given,
            "drive": o.drive,
            "min_speed": min_speed,
            "min_duration": o.min_duration,
            "settle": o.settle,
            "tolerance": o.tolerance,
            "cutoff": 20.0 if o.cutoff is None else o.cutoff,
            "max_variation": o.max_variation,
        }
        tasks.append((log, options))
        names.append(paths[i])
    for found, rejected, trace in per_log(ex, _log_plateaus, tasks, names):
        result.plateaus += found
        result.rejected += rejected
        result.traces += trace
    if not explicit:
        result.plateaus, outliers = friction_outliers(result.plateaus, prior)
        result.rejected += outliers
    if result.rejected:
        result.warnings.append(
            f"left out {len(result.rejected)} unsteady plateau(s): "
            + "; ".join(f"{p.velocity:.4g} m/s at {p.t_start:.2f} s ({p.reason})" for p in result.rejected)
        )
    result.drive = drive_force(logs[0], result.area, o.drive, atmospheric_pressure=p0)[1]
    if not result.plateaus:
        raise IdentificationError(
            f"no constant-velocity plateaus found in {', '.join(paths)} (steady for "
            f"{o.settle + o.min_duration:g} s within {100 * o.tolerance:g} % of its speed, faster "
            f"than {min_speed:g} m/s): hold constant speeds in both directions, or give the "
            f"plateaus as segments"
        )
    fit, result.plateaus, slow = fit_plateau_map(
        result.plateaus, prior=prior, asymmetric=o.asymmetric, offset=o.offset, loss=o.loss
    )
    if slow:
        result.rejected += slow
        result.warnings.append(f"left out {len(slow)} plateau(s) slower than 0.5 vs: {slow[0].reason}")
    result.fit = fit
    result.warnings += list(fit.warnings)
    result.setup = setup.replace(plant=dataclasses.replace(setup.plant, friction=fit.friction))


def _log_samples(task: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """Time [s], position [m] and drive force [N] of one log, and the drive's description (one
    task of ``idim``)."""
    log, area, drive, p0 = task
    log.require("position", command="for inverse dynamics")
    force, text = drive_force(log, area, drive, atmospheric_pressure=p0)
    return log.time_s, log["position"], force, text


def _idim(result: FrictionIdentification, logs: list, paths: list[str], o: _Options, ex: Executor) -> None:
    setup, prior = result.setup, result.prior
    assert prior is not None
    p0 = setup.plant.air.atmospheric_pressure
    ts, ys, ds = [], [], []
    for time, position, force, text in per_log(
        ex, _log_samples, [(log, result.area, o.drive, p0) for log in logs], paths
    ):
        result.drive = text
        ts.append(time)
        ys.append(position)
        ds.append(force)
    try:
        fit = fit_inverse_dynamics(
            ts,
            ys,
            ds,
            prior=prior,
            mass=o.mass,
            offset=o.offset,
            asymmetric=o.asymmetric,
            cutoff=o.cutoff,
            min_speed=o.min_speed,
            min_travel=_min_travel(o.min_travel, result.drive),
        )
    except NotAFrictionError as err:
        pressures = all("pressure_1" in g.columns or "pressure_2" in g.columns for g in logs)
        if result.drive != "force + A (p1 - p2)" and pressures and all("force" in g.columns for g in logs):
            raise NotAFrictionError(
                f"{err}; the drive was {result.drive}, but the logs hold a force and a chamber pressure: "
                f"a load cell in series with the piston measures force + A (p1 - p2); try the drive "
                f"force+pneumatic"
            ) from None
        raise
    result.fit = fit
    result.mass = fit.mass
    result.mass_identified = o.mass is None
    result.warnings += list(fit.warnings)
    result.setup = setup.replace(plant=dataclasses.replace(setup.plant, friction=fit.friction))


#: default travel after a reversal before idim uses a row, with a pneumatic drive [Fs/sigma0]
PNEUMATIC_MIN_TRAVEL = 8.0


def _min_travel(given: float | None, drive: str) -> float:
    """idim's ``min_travel``: as given, else :data:`PNEUMATIC_MIN_TRAVEL` when the piston is
    driven by its chamber pressures alone (a pneumatic LuGre axis like the base's), else 0
    (every row, the published recipe: a force drive, or a load cell in series)."""
    if given is not None:
        return given
    return PNEUMATIC_MIN_TRAVEL if drive == "A (p1 - p2)" else 0.0


#: method name -> the function that identifies with it
IDENTIFIERS: dict[str, Callable[[FrictionIdentification, list, list[str], _Options, Executor], None]] = {
    "plateau": _plateau,
    "idim": _idim,
    "levels": _levels,
}


# ------------------------------------------------------------------------------ library entry


@renamed_keywords(plant_file="plant", preset_name="preset")
def identify_friction(
    logs: Sequence[str | Path],
    mapping: Any = None,
    *,
    method: str = "plateau",
    options: FrictionOptions | None = None,
    out: str | Path | None = None,
    plant: str | Path | None = None,
    preset: str = "sobczyk2016",
    mass: float | None = None,
    area: float | None = None,
    drive: str = "auto",
    keep_undetermined: bool = False,
    scheduler: str = SERIAL,
    workers: int | None = None,
) -> FrictionIdentification:
    """Identify friction from bench logs and write a plant parameter file.

    The report is written by :func:`lugretool.report.identifyreport.write_friction_report`
    from the returned result (or from the ``result`` of an :class:`UndeterminedError`).
    Each log is read, and its per-log part computed (plateaus with their friction, inverse
    dynamics samples or Coulomb levels), as one task on ``scheduler``; the joint fit runs here.

    Parameters
    ----------
    logs : list of paths
        Bench logs (CSV/TSV/TXT, Parquet, MCAP).
    mapping : optional
        Channel mapping for :func:`lugretool.logs.read_log` (TOML path, dict, or strings).
    method : str
        ``plateau`` (static map from constant-velocity plateaus, the paper's), ``idim``
        (inverse dynamics, linear least squares) or ``levels`` (Coulomb level per direction and log,
        Zillen's method; the plant file gets the mean Coulomb level of all logs as Fc, with the
        drive ``force+pneumatic`` unless another is given).
    options : PlateauOptions, IdimOptions or LevelsOptions, optional
        The method's own options (:mod:`lugretool.identify.options`; default: its defaults).
        Detected plateaus whose velocity ripple exceeds ``max_variation`` (stick-slip) or whose
        friction is an outlier against the others
        (:func:`lugretool.identify.plateau.friction_outliers`) are left out and listed in
        ``rejected`` with their reasons.
    out : path, optional
        Plant parameter file to write (the PLANT_GROUPS, ``lugretool simulate --plant``).
    plant : path, optional
        Base plant file: its values are kept where nothing is identified (it takes precedence
        over the parameters a log carries, which take precedence over ``preset``).
    preset : str
        Built-in parameter set of the base when neither ``plant`` nor the logs give one.
    mass, area : float, optional
        Moving mass [kg] and piston area [m^2] (default: the base setup's; ``idim`` fits the
        mass when it is not given).
    drive : str
        What drives the piston: see :func:`lugretool.identify.drive.drive_force`.
    keep_undetermined : bool
        When the data do not determine a parameter the method identifies (see
        :func:`lugretool.identify.results.judged`), write the rest and keep the base's value
        of it (with a warning) instead of raising :class:`UndeterminedError`.
    scheduler : str
        ``serial`` (the default: in this process), ``local`` (a Dask cluster on this machine)
        or ``tcp://HOST:PORT``; see :func:`lugretool.executor.executor`. One log always runs in
        this process. The result is the same on every scheduler.
    workers : int, optional
        Worker threads of the local cluster (default: the cores).

    Raises
    ------
    UndeterminedError
        A parameter is not determined by the data and ``keep_undetermined`` is False; the
        message names it, why, and what data would determine it; its ``result`` is what was
        found. Nothing is written.
    """
    if method not in METHODS:
        raise UsageError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    chosen: FrictionOptions = METHOD_OPTIONS[method]() if options is None else options
    if not isinstance(chosen, METHOD_OPTIONS[method]):
        raise UsageError(f"the {method} method takes {METHOD_OPTIONS[method].__name__}, not {type(options).__name__}")
    check_loss(getattr(chosen, "loss", "linear"))
    check_drive(drive)
    logs_given: list[str] = [str(p) for p in logs]
    if not logs_given:
        raise UsageError("give at least one log")
    # a local cluster of threads: it starts at once, where worker processes take seconds
    with executor(scheduler, workers, tasks=len(logs_given), threads=True) as ex:
        logs, notes = read_logs(logs_given, mapping, ex)
        axis_base, axis_name = None, ""
        if plant is not None and is_force_plant_file(plant):
            if method != "idim":
                raise UsageError(f"{plant} is a force-driven plant file: it is a base for --method idim only")
            axis_base, axis_name = load_force_plant(plant), f"plant file {Path(plant).name}"
        base, more = base_setup(logs, None if axis_base is not None else plant, preset)
        notes += more
        setup = base.setup
        cyl = setup.plant.cylinder
        m = cyl.moving_mass if mass is None else float(mass)
        a_ = cyl.area if area is None else float(area)
        for name, value, unit in (("mass", m, "kg"), ("area", a_, "m^2")):
            if not (value > 0 and math.isfinite(value)):
                raise UsageError(f"{name} {value:g} {unit} must be a positive number")
        needs_mass = mass is None and method == "plateau"  # idim fits the mass; levels has no inertia term
        effective = "force+pneumatic" if (method == "levels" and drive == "auto") else drive
        force_only = effective == "force" or (effective == "auto" and all("force" in g.columns for g in logs))
        needs_area = area is None and not force_only
        if base.kind == "preset" and (needs_mass or needs_area):
            given = [n for n, needed in (("moving mass", needs_mass), ("piston area", needs_area)) if needed]
            notes.append(
                f"the logs carry no parameters and no plant file is given: the {' and the '.join(given)} "
                f"{'come' if len(given) > 1 else 'comes'} from the {base.description} "
                f"(M = {cyl.moving_mass:g} kg, A = {cyl.area:g} m^2)"
            )
        result = FrictionIdentification(
            method,
            logs_given,
            base.description,
            setup,
            None,
            mass=m,
            area=a_,
            warnings=notes,
            prior=setup.plant.friction,
            base_record=base,
        )
        IDENTIFIERS[method](result, logs, logs_given, _Options.of(chosen, mass, drive), ex)
    if method == "idim" and (axis_base is not None or is_force_driven_fit(drive, logs, base.kind)):
        as_force_driven(result, axis_base, axis_name, mass is not None)
    undetermined = judge(result)
    if undetermined and not keep_undetermined:
        raise UndeterminedError(undetermined, source_names(logs_given), result=result)
    if undetermined:
        keep_priors(result, undetermined)
    apply_geometry(result, mass, area)
    if out is not None and result.axis is not None:
        result.files.append(write_force_plant(result.axis, out, *result.axis_file))
        result.out = Path(out)
    elif out is not None:
        result.files.append(write_plant(result.setup, out, plant_header(result), plant_file_sources(result)))
        result.out = Path(out)
    return result

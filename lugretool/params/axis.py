"""Force-driven axes: a mass driven by a measured or commanded force, their friction, the recipe
they were identified with, and the linear position controller of such a rig.

A plant file says what drives the mass in ``[drive] kind``: ``pneumatic`` (the default when the
group is absent: the cylinder, air and valve groups of :mod:`lugretool.params.records`) or
``force``, an axis whose drive force is known (a motor, ``force = output_gain x command``, or a
load cell). A force-driven plant file holds no pneumatic groups::

    [drive]
    kind = "force"
    [mechanics]
    moving_mass = 95.1   # [kg]
    force_offset = -3.2  # [N] M a = F - f(v) - offset
    [friction]
    model = "static"     # Coulomb + viscous (+ a Stribeck peak when Fs > Fc), no bristle state
    coulomb_friction = 20.4
    static_friction = 20.4
    sigma2 = 203.5
    [identification]     # how the values were fitted (validate scores the same model)
    method = "idim"
    ...

Per-direction friction (``coulomb_friction_negative``, ``sigma2_negative``, ...) is optional;
absent, both directions share the values. The controller file of such a rig holds a
``[controller]`` group with ``kind = "position_pd"`` (:class:`PositionController`).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lugretool.errors import ParameterError
from lugretool.params.records import _check, _non_negative, _param, _physical, _positive

DRIVE_KINDS = ("pneumatic", "force")
AXIS_GROUPS = ("drive", "mechanics", "friction", "identification")


@dataclass(frozen=True)
class Mechanics:
    """The moving mass of a force-driven axis and the constant offset of its force."""

    GROUP: typing.ClassVar[str] = "mechanics"
    moving_mass: float = _param("kg", "moving mass M")
    force_offset: float = _param("N", "constant force opposing the drive, M a = F - f(v) - offset", default=0.0)

    def __post_init__(self) -> None:
        _positive(self, "moving_mass")
        _physical(self, "moving_mass")
        _check(self, "force_offset", math.isfinite(self.force_offset), "finite")


@dataclass(frozen=True)
class StaticFriction:
    """Friction without bristle state: the static map F(v) = sign(v) (Fc + (Fs - Fc) exp(-(v/vs)^2))
    + sigma2 v per direction (:func:`lugretool.model.lugre.static_friction_map`). Fs = Fc is
    Coulomb + viscous, with no Stribeck peak; the ``_negative`` values default to the positive."""

    GROUP: typing.ClassVar[str] = "friction"
    coulomb_friction: float = _param("N", "Coulomb friction Fc (v > 0, or both directions)")
    static_friction: float = _param("N", "static friction Fs (Fs = Fc: no Stribeck peak)")
    sigma2: float = _param("N s/m", "viscous coefficient Fv (v > 0, or both directions)")
    stribeck_velocity: float = _param("m/s", "Stribeck velocity vs (needed only when Fs > Fc)", default=math.nan)
    coulomb_friction_negative: float = _param("N", "Coulomb friction Fc for v < 0", default=math.nan)
    static_friction_negative: float = _param("N", "static friction Fs for v < 0", default=math.nan)
    sigma2_negative: float = _param("N s/m", "viscous coefficient Fv for v < 0", default=math.nan)
    model: str = _param("", "static: the static map, no bristle state", default="static")

    def __post_init__(self) -> None:
        if self.model != "static":
            raise ParameterError(f"friction.model {self.model!r} must be static for a force-driven plant")
        _positive(self, "coulomb_friction", "static_friction")
        vs = self.stribeck_velocity
        if not math.isnan(vs):
            _positive(self, "stribeck_velocity")
        _non_negative(self, "sigma2")
        for name in ("coulomb_friction_negative", "static_friction_negative", "sigma2_negative"):
            value = getattr(self, name)
            _check(self, name, math.isnan(value) or (math.isfinite(value) and value >= 0), "a finite number >= 0")
        for up, low in (("static_friction", "coulomb_friction"),):
            if self.static_friction < self.coulomb_friction:
                raise ParameterError(
                    f"friction.{up} {self.static_friction:g} N must be >= {low} {self.coulomb_friction:g} N"
                )
        neg_fc, neg_fs = self.negative[0], self.negative[1]
        if neg_fs < neg_fc:
            raise ParameterError(
                f"friction.static_friction_negative {neg_fs:g} N must be >= coulomb_friction_negative {neg_fc:g} N"
            )
        if math.isnan(vs) and self.has_peak:
            raise ParameterError("friction.stribeck_velocity is missing: a static friction above Fc needs it")

    @property
    def has_peak(self) -> bool:
        """Whether either direction has a Stribeck peak (Fs > Fc)."""
        return self.static_friction > self.coulomb_friction or self.negative[1] > self.negative[0]

    @property
    def asymmetric(self) -> bool:
        """Whether the directions have their own values."""
        return not all(math.isnan(getattr(self, n)) for n in ("coulomb_friction_negative", "sigma2_negative"))

    @property
    def positive(self) -> tuple[float, float, float]:
        """(Fc [N], Fs [N], Fv [N s/m]) for v > 0."""
        return self.coulomb_friction, self.static_friction, self.sigma2

    @property
    def negative(self) -> tuple[float, float, float]:
        """(Fc [N], Fs [N], Fv [N s/m]) for v < 0 (the positive values where none is given)."""
        fc = self.coulomb_friction if math.isnan(self.coulomb_friction_negative) else self.coulomb_friction_negative
        if math.isnan(self.static_friction_negative):
            fs = max(fc, self.static_friction) if math.isnan(self.coulomb_friction_negative) else fc
        else:
            fs = self.static_friction_negative
        fv = self.sigma2 if math.isnan(self.sigma2_negative) else self.sigma2_negative
        return fc, fs, fv


@dataclass(frozen=True)
class Identification:
    """How a force-driven plant was identified: the model and the preprocessing of the data,
    so that validation scores the same model on the same derivatives."""

    GROUP: typing.ClassVar[str] = "identification"
    method: str = _param("", "idim: inverse dynamics, linear least squares")
    cutoff: float = _param("Hz", "cutoff of the zero-phase Butterworth low-pass on the position")
    order: int = _param("1", "order of that Butterworth filter")
    border: int = _param("samples", "samples dropped at the start of each record")
    decimation: int = _param("1", "decimation factor of the columns and the force (MATLAB decimate)")
    relative_error: float = _param("%", "100 ||y - X b|| / ||y|| of the fit, on the decimated force")

    def __post_init__(self) -> None:
        if self.method != "idim":
            raise ParameterError(f"identification.method {self.method!r} must be idim")
        _positive(self, "cutoff")
        for name, low in (("order", 1), ("border", 0), ("decimation", 1)):
            value = getattr(self, name)
            _check(
                self,
                name,
                isinstance(value, int) and not isinstance(value, bool) and low <= value <= 100_000,
                f"an integer >= {low}",
            )
        _non_negative(self, "relative_error")


@dataclass(frozen=True)
class ForcePlant:
    """A force-driven axis: M a = F_drive + F_external - f(v) - offset, f the static map."""

    mechanics: Mechanics
    friction: StaticFriction
    identification: Identification | None = None
    kind: str = "force"


@dataclass(frozen=True)
class PositionController:
    """A linear position controller, nu = kp kv (qr - q) - kv qdot with qdot the backward
    difference of the FIR-filtered position (EMPS eq. (6) and section 2.2), saturated, held over
    each period, applied after ``loop_delay`` periods; the drive force is ``output_gain`` nu."""

    GROUP: typing.ClassVar[str] = "controller"
    kind: str = _param("", "position_pd: nu = kp kv (qr - q) - kv qdot")
    position_gain: float = _param("1/s", "kp")
    velocity_gain: float = _param("V/(m/s)", "kv")
    output_gain: float = _param("N/V", "drive force per unit command, gtau")
    command_limit: float = _param("V", "saturation of |nu| (inf = none)")
    control_period: float = _param("s", "control period (zero-order hold on the command)")
    velocity_filter: tuple = _param(
        "1",
        "FIR on the position before the velocity difference, newest first: qf_k = c0 q_k + c1 q_(k-1) + ...",
        default=(0.5, 0.5),
    )
    loop_delay: int = _param("periods", "the command applied at step k is the one computed at k - delay", default=0)

    def __post_init__(self) -> None:
        if self.kind != "position_pd":
            raise ParameterError(f"controller.kind {self.kind!r} must be position_pd")
        _positive(self, "position_gain", "control_period", "output_gain")
        _non_negative(self, "velocity_gain")
        _check(self, "command_limit", not math.isnan(self.command_limit) and self.command_limit > 0, "a number > 0")
        try:
            taps = tuple(float(c) for c in self.velocity_filter)
        except (TypeError, ValueError):
            raise ParameterError(f"controller.velocity_filter must be numbers, got {self.velocity_filter!r}") from None
        if not 1 <= len(taps) <= 16 or not all(math.isfinite(c) for c in taps) or abs(sum(taps) - 1.0) > 1e-9:
            raise ParameterError(
                f"controller.velocity_filter {list(taps)} must be 1 to 16 finite taps that sum to 1 (unit DC gain)"
            )
        object.__setattr__(self, "velocity_filter", taps)
        delay = self.loop_delay
        _check(
            self, "loop_delay", isinstance(delay, int) and not isinstance(delay, bool) and 0 <= delay <= 100, "0..100"
        )


# ------------------------------------------------------------------------------ files


def drive_kind(data: dict[str, Any], where: str) -> str:
    """The ``[drive] kind`` of a parameter file's table (``pneumatic`` when absent)."""
    drive = data.get("drive")
    if drive is None:
        return "pneumatic"
    if not isinstance(drive, dict) or set(drive) - {"kind"}:
        raise ParameterError(f"{where} [drive] must hold only kind = one of {', '.join(DRIVE_KINDS)}")
    kind = drive.get("kind")
    if kind not in DRIVE_KINDS:
        raise ParameterError(f"{where} [drive] kind {kind!r} must be one of {', '.join(DRIVE_KINDS)}")
    return str(kind)


def _record(cls: Any, data: Any, where: str) -> Any:
    from lugretool.params.files import record_from_dict

    return record_from_dict(cls, data, where)


def force_plant_from_dict(data: dict[str, Any], where: str) -> ForcePlant:
    """The force-driven plant of a parameter file's table; pneumatic groups are errors."""
    unknown = [key for key in data if key not in AXIS_GROUPS]
    if unknown:
        raise ParameterError(
            f"{where}: a force-driven plant has no [{unknown[0]}] group; expected any of: {', '.join(AXIS_GROUPS)}"
        )
    for group in ("mechanics", "friction"):
        if group not in data:
            raise ParameterError(f"{where}: a force-driven plant needs the [{group}] group")
    ident = data.get("identification")
    return ForcePlant(
        mechanics=_record(Mechanics, data["mechanics"], f"{where} [mechanics]"),
        friction=_record(StaticFriction, data["friction"], f"{where} [friction]"),
        identification=None if ident is None else _record(Identification, ident, f"{where} [identification]"),
    )


def read_parameter_table(path: str | Path) -> dict[str, Any]:
    """The TOML table of the parameter file ``path`` (errors name the file)."""
    from lugretool._io import read_toml

    return read_toml(Path(path), error=ParameterError, what="parameter file")


def is_force_plant_file(path: str | Path) -> bool:
    """Whether the parameter file ``path`` describes a force-driven axis (``[drive] kind = "force"``)."""
    return drive_kind(read_parameter_table(path), str(path)) == "force"


def load_force_plant(path: str | Path) -> ForcePlant:
    """Read a force-driven plant file (see the module docstring)."""
    data = read_parameter_table(path)
    if drive_kind(data, str(path)) != "force":
        raise ParameterError(f'{path} is not a force-driven plant file: it needs [drive] kind = "force"')
    return force_plant_from_dict(data, str(path))


def is_position_controller_file(path: str | Path) -> bool:
    """Whether the parameter file ``path`` holds a linear position controller (``kind = "position_pd"``)."""
    controller = read_parameter_table(path).get("controller")
    return isinstance(controller, dict) and controller.get("kind") == "position_pd"


def load_position_controller(path: str | Path) -> PositionController:
    """Read the ``[controller]`` group (``kind = "position_pd"``) of the file ``path``."""
    data = read_parameter_table(path)
    extra = [key for key in data if key != "controller"]
    if extra or "controller" not in data:
        raise ParameterError(f"{path}: a position controller file holds only the [controller] group")
    return _record(PositionController, data["controller"], f"{path} [controller]")


def _emit(lines: list[str], record: Any, sources: dict[str, str], skip_nan: bool = True) -> None:
    from lugretool.params.files import _toml_value

    group = record.GROUP
    lines.append(f"[{group}]")
    for f in dataclasses.fields(record):
        value = getattr(record, f.name)
        if skip_nan and isinstance(value, float) and math.isnan(value):
            continue
        unit = f.metadata.get("unit", "")
        comment = (f"[{unit}] " if unit else "") + f.metadata.get("doc", "")
        source = sources.get(f"{group}.{f.name}", "")
        if source:
            comment += f" ({source})"
        lines.append(f"{f.name} = {_toml_value(value)}  # {comment}")
    lines.append("")


def force_plant_to_toml(plant: ForcePlant, sources: dict[str, str] | None = None, header: str = "") -> str:
    """TOML text of ``plant`` with the unit, meaning and source of each value as comments."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    if lines:
        lines.append("")
    lines += ["[drive]", 'kind = "force"  # a force drives the mass: no cylinder, air or valve', ""]
    for record in (plant.mechanics, plant.friction, plant.identification):
        if record is not None:
            _emit(lines, record, sources or {})
    return "\n".join(lines) + "\n"


def save_force_plant(
    plant: ForcePlant, path: str | Path, sources: dict[str, str] | None = None, header: str = ""
) -> Path:
    """Write ``plant`` to ``path`` atomically; returns ``path``."""
    from lugretool._io import atomic_write_text

    return atomic_write_text(Path(path), force_plant_to_toml(plant, sources, header))

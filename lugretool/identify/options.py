"""The options of each friction identification method, one frozen dataclass per method.

:func:`lugretool.identify.friction.identify_friction` takes the one of its method
(``options=PlateauOptions(loss="soft_l1")``); what every method shares (the moving mass, the
piston area, what drives the piston) stays a keyword of the function.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from lugretool.errors import UsageError


@dataclass(frozen=True)
class PlateauOptions:
    """The paper's static map from constant-velocity plateaus (:mod:`lugretool.identify.plateau`).

    Parameters
    ----------
    asymmetric : bool
        Fit the positive and negative branches separately.
    offset : bool
        Fit a constant force offset.
    loss : str
        ``linear``, ``soft_l1`` or ``huber``: the loss of the map's least squares.
    segments : path, list or dict, optional
        Explicit plateaus instead of the detection: a CSV (``start``, ``stop`` [s], optional
        ``log``), a list of (start, stop) [s] for the first log, or a dict {log index:
        [(start, stop), ...]}.
    min_speed : float
        Slowest plateau. [m/s]
    min_duration : float
        Shortest steady part of a plateau. [s]
    settle : float
        Time left out at the start of a plateau. [s]
    tolerance : float
        Largest deviation of a steady velocity from its plateau's, relative. [-]
    cutoff : float
        Cutoff of the zero-phase filter of the derivatives. [Hz]
    max_variation : float
        Largest velocity ripple of a plateau, std / |mean| (stick-slip plateaus above it are
        left out). [-]
    """

    asymmetric: bool = False
    offset: bool = False
    loss: str = "linear"
    segments: str | Path | Sequence[tuple[float, float]] | dict[int, Any] | None = None
    min_speed: float = 1e-3
    min_duration: float = 0.5
    settle: float = 0.3
    tolerance: float = 0.04
    cutoff: float = 20.0
    max_variation: float = 0.06


@dataclass(frozen=True)
class IdimOptions:
    """Inverse dynamics, linear least squares (:mod:`lugretool.identify.idim`).

    Parameters
    ----------
    asymmetric : bool
        One Coulomb level and viscous slope per direction.
    offset : bool
        Fit a constant force offset.
    cutoff : float, optional
        Cutoff of the zero-phase filter of the derivatives (default: a tenth of the sample
        rate, as published). [Hz]
    min_speed : float, optional
        Slowest sample used (default: every sample, as published). [m/s]
    min_travel : float, optional
        Rows used only from this travel after each velocity reversal, in units of the base's
        Fs/sigma0, and above 2 vs, with Newey-West intervals (the LuGre bristles' transition and
        the Stribeck hump are not Coulomb + viscous friction); 0: every row, as published.
        Default: 8 when the chamber pressures alone drive the piston, else 0. [-]
    """

    asymmetric: bool = False
    offset: bool = False
    cutoff: float | None = None
    min_speed: float | None = None
    min_travel: float | None = None


@dataclass(frozen=True)
class LevelsOptions:
    """One Coulomb level per direction and log (Zillen's O-ring method, :mod:`lugretool.identify.levels`).

    Parameters
    ----------
    drop : int
        Samples left out at the start of each log. [-]
    """

    drop: int = 15


#: method name -> its options
METHOD_OPTIONS: dict[str, type] = {"plateau": PlateauOptions, "idim": IdimOptions, "levels": LevelsOptions}
FrictionOptions = PlateauOptions | IdimOptions | LevelsOptions


def friction_options(method: str, **values: Any) -> FrictionOptions:
    """The options of ``method`` from ``values`` (None: the method's default), e.g. from a
    command line that has one flag for the options of all methods: values of another method's
    options are left out, a name no method takes raises ``TypeError``."""
    if method not in METHOD_OPTIONS:
        raise UsageError(f"unknown method {method!r}; expected one of {', '.join(METHOD_OPTIONS)}")
    known = {f.name for cls in METHOD_OPTIONS.values() for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise TypeError(f"friction_options() got an unexpected keyword argument {unknown[0]!r}")
    cls = METHOD_OPTIONS[method]
    names = {f.name for f in fields(cls)}
    return cls(**{k: v for k, v in values.items() if k in names and v is not None})

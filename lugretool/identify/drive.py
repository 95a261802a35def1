"""The force that drives the piston, from a log's channels (eq. (1) of docs/model.md)."""

from __future__ import annotations

from typing import Any

import numpy as np

from lugretool.errors import LogError, UsageError
from lugretool.model.pneumatics import pneumatic_force

DRIVES = ("auto", "pneumatic", "force", "force+pneumatic")


def check_drive(drive: str) -> None:
    """Raise UsageError when ``drive`` is none of :data:`DRIVES`."""
    if drive not in DRIVES:
        raise UsageError(f"unknown drive {drive!r}; expected one of {', '.join(DRIVES)}")


def drive_force(log: Any, area: float, drive: str = "auto", *, atmospheric_pressure: float) -> tuple[np.ndarray, str]:
    """The force that drives the piston, and a description of it. [N]

    Parameters
    ----------
    log : Log
        Canonical channels (``pressure_1``, ``pressure_2`` [Pa absolute], ``force`` [N]).
    area : float
        Piston area A. [m^2]
    drive : str
        ``pneumatic``: ``A (p1 - p2)`` (:func:`lugretool.model.pneumatics.pneumatic_force`);
        ``force``: the ``force`` channel (a load cell); ``force+pneumatic``: ``force + A (p1 -
        p2)`` with a chamber that has no pressure channel at atmosphere (e.g. Zillen's bench,
        where friction = F - p A: map the gauge pressure to ``pressure_2``); ``auto``:
        ``force`` when the log has one, else ``pneumatic``.
    atmospheric_pressure : float
        P0 of the plant (its air group), the pressure of a chamber without a channel. [Pa]
    """
    check_drive(drive)
    if drive == "auto":
        drive = "force" if "force" in log.columns else "pneumatic"
    if drive == "force":
        log.require("force", command="to take friction from the load cell (drive force)")
        return np.asarray(log["force"], float), "force"
    if drive == "pneumatic":
        log.require("pressure_1", "pressure_2", command="for the pneumatic force A (p1 - p2) (or map a force channel)")
        return pneumatic_force(log["pressure_1"], log["pressure_2"], area), "A (p1 - p2)"
    log.require("force", command="for the drive force + pneumatic")
    if "pressure_1" not in log.columns and "pressure_2" not in log.columns:
        raise LogError(f"{log.source}: drive force+pneumatic needs pressure_1 or pressure_2")
    p1 = log["pressure_1"] if "pressure_1" in log.columns else np.full(len(log), atmospheric_pressure)
    p2 = log["pressure_2"] if "pressure_2" in log.columns else np.full(len(log), atmospheric_pressure)
    return log["force"] + pneumatic_force(p1, p2, area), "force + A (p1 - p2)"

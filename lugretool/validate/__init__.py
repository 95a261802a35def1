"""Validation: how well a plant predicts recorded runs that were not used to identify it.

Three levels, each run when the log has the channels it needs:

- ``inverse`` (:mod:`~lugretool.validate.inverse`): the force M a + f(v) the plant needs for
  the measured motion, against the measured force (a ``force`` channel or A (p1 - p2)); not
  for a blocked piston (position span below :data:`BLOCKED_SPAN`);
- ``pressure`` (:mod:`~lugretool.validate.pressure`): the chamber pressures of eqs. (2)-(3)
  integrated from the measured position and the recorded valve command, against the measured
  pressures;
- ``closed_loop`` (:mod:`~lugretool.validate.closedloop`): the run re-simulated on the plant
  with its reference, controller and schedule, against the recorded position, tracking error,
  pressures and estimates.

Each channel is scored by :func:`lugretool.scores.score` (RMSE, NRMSE, fit %, relative error)
on the samples after an initialization window (``init_window``, default
:data:`DEFAULT_INIT_WINDOW`), which leaves out the start-up transient of integrated states
(pressures, bristle deflection, the re-simulated loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lugretool.errors import LogError, UsageError
from lugretool.params import Setup
from lugretool.progress import Advance
from lugretool.results import ResultMethods
from lugretool.scores import Scores, score

#: seconds at the start of a log left out of the scores [s]
DEFAULT_INIT_WINDOW = 1.0
#: cutoff of the zero-phase low-pass applied to the position before differentiation [Hz]
DEFAULT_CUTOFF = 50.0
LEVELS = ("inverse", "pressure", "closed_loop")
#: identification scenarios of the simulator: not closed-loop tracking runs
_OPEN_SCENARIOS = ("friction-sweep", "valve-test")
#: a piston whose position spans less than this is blocked: the inverse model does not apply [m]
BLOCKED_SPAN = 1e-3

#: channels whose mean is about zero (the tracking error): a fit % or a relative error of them
#: means nothing, so only their RMSE is given
ZERO_MEAN_CHANNELS = ("tracking_error",)

UNITS = {
    "force": "N",
    "pressure_1": "Pa",
    "pressure_2": "Pa",
    "position": "m",
    "tracking_error": "m",
    "sigma0_hat": "N/m",
    "sigma1_hat": "N s/m",
    "sigma2_hat": "N s/m",
    "friction_hat": "N",
}


@dataclass
class LevelResult:
    """One level over one log: measured and predicted channels on the log's time, and scores."""

    name: str
    measured: dict[str, np.ndarray] = field(default_factory=dict)
    predicted: dict[str, np.ndarray] = field(default_factory=dict)
    scores: dict[str, Scores] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    #: why the level did not run (empty when it ran)
    skipped: str = ""

    @property
    def ran(self) -> bool:
        return not self.skipped


@dataclass
class ValidationResult(ResultMethods):
    """Scores of a plant on one log, with the signals they come from.

    ``time`` [s] is from the log's first sample, ``time_ns`` the log's own time stamps.
    """

    source: str
    time_ns: np.ndarray
    time: np.ndarray
    init_window: float
    levels: dict[str, LevelResult]
    notes: list[str] = field(default_factory=list)
    success: bool = True
    message: str = "ok"

    def summary(self) -> str:
        """The score table of this log."""
        from lugretool.validate.table import format_table

        return format_table({self.source: self})

    def rows(self) -> list[dict]:
        """One row per scored channel: level, channel, unit and the four scores."""
        out = []
        for level in self.levels.values():
            for channel, s in level.scores.items():
                out.append({"level": level.name, "channel": channel, "unit": UNITS[channel], **s.to_dict()})
        return out

    def below(self, min_fit: float, channels: tuple[str, ...] | None = None) -> list[dict]:
        """Rows whose fit is below ``min_fit`` [%], or undefined (NaN: the measured channel is
        constant, so no fit can show the prediction is good enough).

        ``channels`` restricts the rows to those named ``<level>.<channel>`` or ``<channel>``
        (every level's); by default every scored channel counts but those of
        :data:`ZERO_MEAN_CHANNELS`, which have no fit.
        """
        return [
            r
            for r in self.rows()
            if (
                (channels is None and r["channel"] not in ZERO_MEAN_CHANNELS)
                or (channels is not None and (r["channel"] in channels or f"{r['level']}.{r['channel']}" in channels))
            )
            and (math.isnan(r["fit_percent"]) or r["fit_percent"] < min_fit)
        ]

    def to_dict(self) -> dict:
        return {
            "log": self.source,
            "samples": int(self.time.size),
            "duration": float(self.time[-1] - self.time[0]) if self.time.size else 0.0,
            "init_window": self.init_window,
            "notes": list(self.notes),
            "levels": {
                name: {"ran": level.ran, "skipped": level.skipped or None, "notes": level.notes}
                for name, level in self.levels.items()
            },
            "channels": self.rows(),
        }

    def to_pandas(self) -> Any:
        """A DataFrame indexed by ``time`` [s]: ``<level>.<channel>.measured`` / ``.predicted``."""
        import pandas as pd

        data = {}
        for level in self.levels.values():
            for channel in level.predicted:
                data[f"{level.name}.{channel}.measured"] = level.measured[channel]
                data[f"{level.name}.{channel}.predicted"] = level.predicted[channel]
        return pd.DataFrame(data, index=pd.Index(self.time, name="time"))


def _missing(columns: Any, names: Any) -> str | None:
    for name in names:
        if name not in columns:
            return name
    return None


def channel_score(channel: str, measured: np.ndarray, predicted: np.ndarray) -> Scores:
    """The scores of one channel: all four, or the RMSE alone for a channel of
    :data:`ZERO_MEAN_CHANNELS` (the others are NaN)."""
    s = score(measured, predicted)
    if channel in ZERO_MEAN_CHANNELS:
        return Scores(s.rmse, math.nan, math.nan, math.nan, s.samples)
    return s


def _score_all(level: LevelResult, keep: np.ndarray) -> None:
    for channel, predicted in level.predicted.items():
        level.scores[channel] = channel_score(channel, level.measured[channel][keep], predicted[keep])


def _inverse(log: Any, setup: Setup, time: Any, friction: str, cutoff: float) -> LevelResult:
    from lugretool.filters.zero_phase import zero_phase_derivatives
    from lugretool.validate.inverse import measured_force, predict_force

    level = LevelResult("inverse")
    columns = log.columns
    span = float(np.ptp(columns["position"]))
    if span < BLOCKED_SPAN:
        level.skipped = (
            f"needs a moving piston: the position spans {1e3 * span:.3g} mm (< {1e3 * BLOCKED_SPAN:g} mm), so the "
            "force is held by the stop, not by M a + friction"
        )
        return level
    if "force" not in columns:
        name = _missing(columns, ("pressure_1", "pressure_2"))
        if name is not None:
            level.skipped = f"needs channel 'force' or {name!r}"
            return level
    _, velocity, acceleration = zero_phase_derivatives(time, columns["position"], cutoff)
    force, where = measured_force(columns, setup.plant)
    predicted = predict_force(
        setup.plant, time, velocity, acceleration, friction, setup.simulation.substeps, source=log.source
    )
    level.measured["force"] = force
    level.predicted["force"] = predicted
    names = {"lugre": "original LuGre model", "continuous": "continuous LuGre model"}
    what = "static map" if friction == "static" else names[setup.plant.friction.model]
    level.notes.append(
        f"M a + friction ({what}) against {where}; velocity and acceleration by central differences "
        f"of the position after a zero-phase {cutoff:g} Hz Butterworth low-pass"
    )
    return level


def _pressure(log: Any, setup: Setup, time: Any) -> LevelResult:
    from lugretool.validate.pressure import predict_pressures

    level = LevelResult("pressure")
    columns = log.columns
    name = _missing(columns, ("valve_command", "pressure_1", "pressure_2"))
    if name is not None:
        level.skipped = f"needs channel {name!r}"
        return level
    p1, p2 = predict_pressures(
        setup.plant,
        time,
        columns["position"],
        columns["valve_command"],
        (columns["pressure_1"][0], columns["pressure_2"][0]),
        setup.simulation.substeps,
        source=log.source,
    )
    for channel, predicted in (("pressure_1", p1), ("pressure_2", p2)):
        level.measured[channel] = np.asarray(columns[channel])
        level.predicted[channel] = predicted
    level.notes.append(
        "Eqs. (2)-(3) from the first measured pressures, the measured position (linear between "
        "samples) and the recorded valve command (held over each sample interval)"
    )
    return level


def _closed_loop(
    log: Any,
    setup: Setup,
    time: Any,
    noise: str,
    schedule_source: str,
    given: tuple[float, float] | None = None,
    advance: Advance | None = None,
) -> LevelResult:
    from lugretool.validate.closedloop import schedule_from_modes, simulate_recorded_run

    level = LevelResult("closed_loop")
    columns = log.columns
    run = (log.parameters or {}).get("run") or {}
    if run.get("scenario") in _OPEN_SCENARIOS:
        level.skipped = f"needs a closed-loop tracking run; the log is a {run['scenario']} run"
        return level
    if "position_ref" not in columns:
        level.skipped = "needs channel 'position_ref'"
        return level
    seed = None
    if noise == "log" and run.get("noise") and isinstance(run.get("seed"), int):
        seed = int(run["seed"])
    period = setup.controller.control_period
    schedule = None
    if given is not None:
        schedule = given
        level.notes.append(f"Schedule given: compensation {given[0]:g} s, adaptation {given[1]:g} s")
    elif "mode" in columns:
        schedule = schedule_from_modes(time, np.asarray(columns["mode"]), period)
        level.notes.append(
            f"Schedule from the log's mode channel: compensation {schedule[0]:g} s, adaptation {schedule[1]:g} s"
        )
    else:
        c = setup.controller
        level.notes.append(
            f"Schedule from the {schedule_source}: compensation {c.compensation_start:g} s, "
            f"adaptation {c.adaptation_start:g} s"
        )
    _, signals, notes = simulate_recorded_run(setup, time, columns, seed, schedule, log.source, advance)
    level.notes.extend(notes)
    level.measured["position"] = np.asarray(columns["position"])
    level.predicted["position"] = signals["position"]
    level.measured["tracking_error"] = np.asarray(columns["position"]) - np.asarray(columns["position_ref"])
    level.predicted["tracking_error"] = signals["position"] - signals["position_ref"]
    for channel in ("pressure_1", "pressure_2", "sigma0_hat", "sigma1_hat", "sigma2_hat", "friction_hat"):
        if channel in columns:
            level.measured[channel] = np.asarray(columns[channel])
            level.predicted[channel] = signals[channel]
    return level


def validate(
    log: Any,
    setup: Setup,
    *,
    levels: tuple[str, ...] | None = None,
    init_window: float = DEFAULT_INIT_WINDOW,
    friction: str = "lugre",
    cutoff: float = DEFAULT_CUTOFF,
    noise: str = "log",
    schedule_source: str = "controller",
    schedule: tuple[float, float] | None = None,
    advance: Advance | None = None,
) -> ValidationResult:
    """Score the plant of ``setup`` on one recorded run.

    Parameters
    ----------
    log : BenchLog
        The recording, in canonical channels (SI). ``position`` is always needed.
    setup : Setup
        The plant being validated, with the controller and simulation settings of the run.
    levels : tuple of str, optional
        Levels to run (of :data:`LEVELS`); by default every level whose channels the log has.
        A level asked for by name whose channels are missing is an error naming the channel.
    init_window : float
        Seconds at the start of the log left out of the scores. [s]
    friction : str
        Friction of the inverse model: ``lugre`` (the plant's dynamic model driven by the
        measured velocity) or ``static`` (its static map).
    cutoff : float
        Cutoff of the zero-phase low-pass before differentiating the position. [Hz]
    noise : str
        Sensor noise of the closed loop: ``log`` (the recording's seed, for a simulated log) or
        ``off``. See :mod:`lugretool.validate.closedloop`.
    schedule_source : str
        Where the controller came from, for the notes.
    schedule : (float, float), optional
        Compensation and adaptation start [s] of the closed loop; by default the log's mode
        channel, else the controller's.
    advance : callable, optional
        Told each level's share of the work as it is done: 1 per level, the closed loop's in
        parts as its simulation advances. It is called on the thread that validates, so it
        only records them (:func:`lugretool.progress.follow`).

    Raises
    ------
    LogError
        If the log lacks ``position`` or no level can run (the message names, per level, the
        first missing channel), or a named level cannot run.
    UsageError
        For an unknown level, a negative window or one that leaves no samples.
    """
    from lugretool.validate.closedloop import NOISE_CHOICES
    from lugretool.validate.inverse import FRICTION_KINDS

    wanted = LEVELS if levels is None else tuple(levels)
    for name in wanted:
        if name not in LEVELS:
            raise UsageError(f"unknown validation level {name!r}; expected any of {', '.join(LEVELS)}")
    if friction not in FRICTION_KINDS:
        raise UsageError(f"unknown friction model {friction!r}; expected {' or '.join(FRICTION_KINDS)}")
    if noise not in NOISE_CHOICES:
        raise UsageError(f"unknown noise choice {noise!r}; expected {' or '.join(NOISE_CHOICES)}")
    if not (math.isfinite(init_window) and init_window >= 0):
        raise UsageError(f"init window {init_window!r} s must be a number >= 0")
    if not (math.isfinite(cutoff) and cutoff > 0):
        raise UsageError(f"cutoff {cutoff!r} Hz must be a positive number")
    if "position" not in log.columns:
        raise LogError(f"{log.source}: validate needs channel 'position' (the measured piston position)")
    time = log.time_s
    if time.size < 4:
        raise LogError(f"{log.source}: {time.size} samples are too few to validate")
    keep = time >= time[0] + init_window
    if np.count_nonzero(keep) < 2:
        raise UsageError(
            f"the init window {init_window:g} s leaves no samples of {log.source} ({time[-1]:g} s long) to score"
        )
    runners = {
        "inverse": lambda: _inverse(log, setup, time, friction, cutoff),
        "pressure": lambda: _pressure(log, setup, time),
        "closed_loop": lambda: _closed_loop(log, setup, time, noise, schedule_source, schedule, advance),
    }
    results: dict[str, LevelResult] = {}
    for name in wanted:
        level = runners[name]()
        if level.ran:
            for channel, values in level.measured.items():
                if not np.all(np.isfinite(values)):
                    row = int(np.flatnonzero(~np.isfinite(values))[0])
                    raise LogError(
                        f"{log.source}: channel {channel!r} of the {name} level is not finite at row {row} "
                        f"(t = {time[row]:.6g} s)"
                    )
            _score_all(level, keep)
        elif levels is not None:
            raise LogError(f"{log.source}: the {name} level {level.skipped}")
        results[name] = level
        if advance is not None and (name != "closed_loop" or not level.ran):  # (the loop said its own)
            advance(1.0)
    if not any(level.ran for level in results.values()):
        reasons = "; ".join(f"the {name} level {level.skipped}" for name, level in results.items())
        raise LogError(f"{log.source}: no validation level can run: {reasons}")
    notes = [f"Scores after an initialization window of {init_window:g} s"]
    return ValidationResult(log.source, np.asarray(log.time_ns), time, init_window, results, notes)

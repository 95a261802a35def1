"""Replay recorded logs through the adaptive friction observer, offline.

The observer-and-adaptation step is :func:`lugretool.control.observer_step`, the very function
the simulated controller calls; so is :func:`lugretool.control.tracking_errors`. Replaying a
log written by ``lugretool simulate`` therefore reproduces the simulator's estimates.

Inputs taken from the log: ``position``, ``position_ref`` (its derivatives from the log or by
central differences), ``velocity`` and ``acceleration`` (from the log, or derived by the
simulator's differentiation filter), ``mode`` (or the controller's schedule), and
``pressure_1``/``pressure_2`` or ``force`` for the measured friction. A log sampled at another
rate than the controller's period, or unevenly, is resampled onto the control grid by linear
interpolation (never extrapolated); the report says so.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lugretool._io import identities_protected, protected_inputs
from lugretool._jit import jit
from lugretool.control import (
    OBSERVER_STATE_SIZE,
    SIGMA0_HAT,
    SIGMA1_HAT,
    SIGMA2_HAT,
    Z_HAT,
    Mode,
    controller_vector,
    initial_observer_state,
    observer_step,
    scheduled_mode,
    tracking_errors,
)
from lugretool.errors import LogError, ParameterError, UsageError
from lugretool.filters import differentiate, differentiator_coefficients
from lugretool.model import pneumatics
from lugretool.params import ADAPTATION_LAWS, Controller, Setup, setup_from_dict
from lugretool.report.metrics import window_edges

ESTIMATES = ("sigma0_hat", "sigma1_hat", "sigma2_hat")
OUTPUTS = ("sigma0_hat", "sigma1_hat", "sigma2_hat", "z_hat", "friction_hat")
#: column of each output in the replay kernel's ``out``
OUT_SIGMA0_HAT = OUTPUTS.index("sigma0_hat")
OUT_SIGMA1_HAT = OUTPUTS.index("sigma1_hat")
OUT_SIGMA2_HAT = OUTPUTS.index("sigma2_hat")
OUT_Z_HAT = OUTPUTS.index("z_hat")
OUT_FRICTION_HAT = OUTPUTS.index("friction_hat")
#: relative tolerance of "the log is sampled at the control period"
RATE_TOLERANCE = 1e-6
#: fewest statistics windows wanted in the adaptive phase; a longer window is shrunk to give them
MIN_ADAPTIVE_WINDOWS = 4
MODE_NAMES = {Mode.NONE: "no compensation", Mode.FIXED: "fixed estimates", Mode.ADAPTIVE: "adaptive"}


class ScheduleError(LogError):
    """A log without a schedule of its own ends before the controller's adaptation starts.

    ``duration`` [s] is the log's span and ``adaptation_start`` [s] the schedule it was
    compared with, so that a caller can say how to give the log a schedule.
    """

    def __init__(self, message: str, source: str, duration: float, adaptation_start: float):
        super().__init__(message)
        self.source = source
        self.duration = duration
        self.adaptation_start = adaptation_start

    def __reduce__(self):  # keeps the fields across process pools
        return (type(self), (str(self), self.source, self.duration, self.adaptation_start))


@jit
def replay_kernel(
    ctrl, modes, position, velocity, acceleration, position_ref, velocity_ref, acceleration_ref, state, out
):
    """Observer and adaptation over a log; ``out`` (n, 5) gets the estimates used at each
    sample (before that sample's update, as the simulator records them) and friction_hat."""
    for k in range(position.shape[0]):
        _, _, _, sliding, sliding_rate = tracking_errors(
            ctrl, position[k], velocity[k], acceleration[k], position_ref[k], velocity_ref[k], acceleration_ref[k]
        )
        out[k, OUT_SIGMA0_HAT] = state[SIGMA0_HAT]
        out[k, OUT_SIGMA1_HAT] = state[SIGMA1_HAT]
        out[k, OUT_SIGMA2_HAT] = state[SIGMA2_HAT]
        out[k, OUT_Z_HAT] = state[Z_HAT]
        friction_hat, _, _ = observer_step(state, ctrl, modes[k], velocity[k], acceleration[k], sliding, sliding_rate)
        out[k, OUT_FRICTION_HAT] = friction_hat


@dataclass
class ReplayInputs:
    """A log brought onto the control grid: what the observer needs, in SI."""

    source: str
    time_ns: np.ndarray
    time: np.ndarray  # [s] from the first sample
    columns: dict[str, np.ndarray]
    modes: np.ndarray
    setup: Setup
    notes: list[str] = field(default_factory=list)


@dataclass
class ReplayResult:
    """Estimates of one law over one log, with the measured friction and diagnostics."""

    law: str
    inputs: ReplayInputs
    estimates: dict[str, np.ndarray]
    measured_friction: np.ndarray | None
    windows: list[dict]
    drift: dict[str, dict]
    #: per compensation mode ("no compensation", "fixed estimates", "adaptive"): samples, span,
    #: rms(friction_hat - measured) [N] (None without a measured friction), change of each estimate
    by_mode: dict[str, dict] = field(default_factory=dict)
    #: the statistics window used [s] (shrunk for a short adaptive phase)
    window: float = 15.0
    notes: list[str] = field(default_factory=list)

    @property
    def time(self) -> np.ndarray:
        return self.inputs.time

    @property
    def friction_rms_gap_adaptive(self) -> float | None:
        """rms(friction_hat - measured) over the adaptive phase [N]; None when the log has no
        measured friction or never adapts."""
        entry = self.by_mode.get(MODE_NAMES[Mode.ADAPTIVE])
        return None if entry is None else entry["friction_rms_gap"]

    def to_pandas(self):
        import pandas as pd

        data = dict(self.estimates)
        if self.measured_friction is not None:
            data["measured_friction"] = self.measured_friction
        data["mode"] = self.inputs.modes.astype(float)
        return pd.DataFrame(data, index=pd.Index(self.time, name="time"))


def _log_setup(log, base: Setup) -> tuple[Setup, bool]:
    """The parameters a log carries (written by simulate), on top of ``base``."""
    parameters = {k: v for k, v in (log.parameters or {}).items() if k != "run"}
    if not parameters:
        return base, False
    try:
        return setup_from_dict(parameters, base, f"{log.source} parameters"), True
    except ParameterError as err:  # a log's parameters are input: report, don't crash
        raise LogError(f"{log.source}: the parameters stored in the log are invalid: {err}") from None


def _central_derivative(values: np.ndarray, dt: float) -> np.ndarray:
    return np.gradient(values, dt)


def prepare_inputs(
    log,
    setup: Setup,
    use_log_parameters: bool = True,
    controller_override: Controller | None = None,
    schedule: tuple[float | None, float | None] | None = None,
) -> ReplayInputs:
    """Check and align a log for replay; raise ``LogError`` naming what is missing.

    The schedule (the compensation mode of each sample) comes, in this order, from
    ``schedule`` = (compensation start, adaptation start) [s], either of which may be None
    (then the compensation start is at most the adaptation start, and the adaptation start at
    least the compensation start, of the controller's schedule); the log's ``mode`` channel;
    the controller parameters the log carries; the first change of the estimates the log
    recorded (``sigma0_hat``, ``sigma1_hat``, ``sigma2_hat``); the controller's schedule.
    A log that has none of its own and ends before the controller's adaptation starts raises
    :class:`ScheduleError`, since it would never adapt.
    """
    notes: list[str] = []
    carried = False
    if use_log_parameters:
        setup, carried = _log_setup(log, setup)
        if carried:
            notes.append("controller and plant parameters taken from the log")
    if controller_override is not None:
        setup = dataclasses.replace(setup, controller=controller_override)
        notes.append("controller parameters from the given controller file")
    given = schedule is not None and any(x is not None for x in schedule)
    if given:
        assert schedule is not None
        c = setup.controller
        compensation, adaptation = schedule
        if adaptation is None:
            adaptation = max(c.adaptation_start, float(compensation))  # type: ignore[arg-type]
        if compensation is None:
            compensation = min(c.compensation_start, adaptation)
        if not 0.0 <= compensation <= adaptation:
            raise UsageError(
                f"the schedule needs 0 <= compensation start ({compensation:g} s) "
                f"<= adaptation start ({adaptation:g} s)"
            )
        controller = dataclasses.replace(c, compensation_start=compensation, adaptation_start=adaptation)
        setup = dataclasses.replace(setup, controller=controller)
    if "position_ref" not in log.columns:
        raise LogError(
            f"{log.source}: replay needs the reference trajectory: no channel "
            "'position_ref' (map a channel onto it: position_ref=<channel>)"
        )
    if "position" not in log.columns:
        raise LogError(f"{log.source}: replay needs the measured position: no channel 'position'")
    period = setup.controller.control_period
    t_ns = np.asarray(log.time_ns, dtype=np.int64)
    if t_ns.size < 3:
        raise LogError(f"{log.source}: {t_ns.size} samples are too few to replay")
    t = (t_ns - t_ns[0]) * 1e-9
    steps = np.diff(t)
    uniform = np.all(np.abs(steps - period) <= RATE_TOLERANCE * period)
    columns = {name: np.asarray(values, dtype=float) for name, values in log.columns.items()}
    if not uniform:
        grid = np.arange(0.0, t[-1] + 0.5 * period, period)
        grid = grid[grid <= t[-1]]
        if grid.size < 3:
            raise LogError(
                f"{log.source}: the log spans {t[-1]:g} s, shorter than three control periods of {period:g} s"
            )
        median = float(np.median(steps))
        notes.append(
            f"resampled from a median interval of {1e3 * median:.4g} ms onto the control "
            f"period {1e3 * period:g} ms by linear interpolation"
        )
        columns = {name: np.interp(grid, t, values) for name, values in columns.items()}
        if "mode" in columns:  # a mode is a level, not a signal: hold the previous value
            index = np.searchsorted(t, grid, side="right") - 1
            columns["mode"] = np.asarray(log.columns["mode"], dtype=float)[index]
        t_ns = t_ns[0] + np.rint(grid * 1e9).astype(np.int64)
        t = grid
        for name in ("velocity", "acceleration"):  # re-derive on the new grid
            columns.pop(name, None)
    sensors = setup.plant.sensors
    if "velocity" not in columns or "acceleration" not in columns:
        coefficients = differentiator_coefficients(
            sensors.differentiator, period, sensors.cutoff_frequency, sensors.damping_ratio
        )
        velocity, acceleration = differentiate(columns["position"], coefficients)
        columns.setdefault("velocity", velocity)
        columns.setdefault("acceleration", acceleration)
        notes.append(
            f"velocity and acceleration derived by the {sensors.differentiator} differentiator of the simulator"
        )
    if "velocity_ref" not in columns:
        columns["velocity_ref"] = _central_derivative(columns["position_ref"], period)
        notes.append("velocity_ref from central differences of position_ref")
    if "acceleration_ref" not in columns:
        columns["acceleration_ref"] = _central_derivative(columns["velocity_ref"], period)
        notes.append("acceleration_ref from central differences of velocity_ref")
    if "mode" in columns and not given:
        mode = columns["mode"]
        known = np.isin(mode, [float(m) for m in Mode])
        if not np.all(known):
            bad = int(np.nonzero(~known)[0][0])
            raise LogError(f"{log.source}: channel 'mode' must hold 0, 1 or 2; row {bad} has {mode[bad]!r}")
        modes = mode.astype(np.int64)
        notes.append("schedule from the log's mode channel")
    else:
        c = setup.controller
        if given:
            origin = "given"
        elif carried:
            origin = "from the controller parameters the log carries"
        else:
            start = _first_adaptation(t, columns)
            if start is not None:
                c = dataclasses.replace(c, compensation_start=min(c.compensation_start, start), adaptation_start=start)
                setup = dataclasses.replace(setup, controller=c)
                origin = "from the first change of the logged estimates"
            else:
                origin = "of the controller"
        if t[-1] < c.adaptation_start:
            raise ScheduleError(
                f"{log.source}: the log spans {t[-1]:.4g} s and ends before adaptation starts at "
                f"{c.adaptation_start:g} s (schedule {origin}; the log has no mode channel): it would never adapt",
                log.source,
                float(t[-1]),
                c.adaptation_start,
            )
        modes = np.array([scheduled_mode(x, c.compensation_start, c.adaptation_start) for x in t], dtype=np.int64)
        notes.append(
            f"schedule {origin}: compensation from {c.compensation_start:g} s, adaptation from {c.adaptation_start:g} s"
        )
    for name in ("position", "velocity", "acceleration", "position_ref", "velocity_ref", "acceleration_ref"):
        bad = ~np.isfinite(columns[name])
        if np.any(bad):
            row = int(np.nonzero(bad)[0][0])
            raise LogError(f"{log.source}: channel {name!r} is not finite at row {row} (t = {t[row]:.6g} s)")
    return ReplayInputs(log.source, t_ns, t, columns, modes, setup, notes)


def _first_adaptation(time: np.ndarray, columns: dict[str, np.ndarray]) -> float | None:
    """Time [s] of the first sample at which a logged estimate differs from its first value.

    The recorded estimates are constant until the controller starts adapting; None when the
    log recorded none, or they never change.
    """
    changes = []
    for name in ESTIMATES:
        if name in columns:
            values = columns[name]
            moved = np.nonzero(np.isfinite(values) & (values != values[0]))[0]
            if moved.size:
                changes.append(int(moved[0]))
    if not changes:
        return None
    # the controller logs the estimate it used, before that sample's update (replay_kernel)
    return float(time[max(min(changes) - 1, 0)])


def measured_friction(inputs: ReplayInputs) -> np.ndarray | None:
    """A (p1 - p2) - M a, or force - M a when the log has a force channel. [N]"""
    cylinder = inputs.setup.plant.cylinder
    c = inputs.columns
    if "force" in c:
        return pneumatics.measured_friction(c["force"], c["acceleration"], cylinder.moving_mass)
    if "pressure_1" in c and "pressure_2" in c:
        drive = pneumatics.pneumatic_force(c["pressure_1"], c["pressure_2"], cylinder.area)
        return pneumatics.measured_friction(drive, c["acceleration"], cylinder.moving_mass)
    return None


def controller_for_law(controller: Controller, law: str, **options) -> Controller:
    """``controller`` with adaptation law ``law`` and any of ``leakage_rate``,
    ``deadzone_width``, ``upper_bounds`` changed."""
    if law not in ADAPTATION_LAWS:
        raise UsageError(f"unknown adaptation law {law!r}; expected one of {', '.join(ADAPTATION_LAWS)}")
    changes = {k: v for k, v in options.items() if v is not None}
    return dataclasses.replace(controller, law=law, **changes)


def window_slopes(time: np.ndarray, values: np.ndarray, edges: list[tuple[int, int]]) -> np.ndarray:
    """Least-squares slope of ``values`` against ``time`` inside each window. [unit/s]"""
    starts = np.array([a for a, _ in edges])
    counts = np.array([b - a for a, b in edges], dtype=float)
    t = time - time[0]
    st, sv = np.add.reduceat(t, starts), np.add.reduceat(values, starts)
    stt, stv = np.add.reduceat(t * t, starts), np.add.reduceat(t * values, starts)
    spread = stt - st * st / counts
    with np.errstate(invalid="ignore", divide="ignore"):
        slopes = (stv - st * sv / counts) / spread
    return np.where(spread > 0, slopes, 0.0)


def mode_runs(modes: np.ndarray) -> list[tuple[int, int, int]]:
    """Runs [start, stop) of constant compensation mode, each with its mode."""
    if modes.size == 0:
        return []
    cuts = np.nonzero(np.diff(modes))[0] + 1
    starts = np.concatenate([[0], cuts])
    stops = np.concatenate([cuts, [modes.size]])
    return [(int(a), int(b), int(modes[a])) for a, b in zip(starts, stops, strict=True)]


def statistics_window(time: np.ndarray, modes: np.ndarray, window: float) -> float:
    """``window`` [s], shrunk when needed so that the longest adaptive phase holds
    :data:`MIN_ADAPTIVE_WINDOWS` windows (floored to three significant digits)."""
    period = float(np.median(np.diff(time))) if time.size > 1 else 0.0
    phases = [(b - a) * period for a, b, m in mode_runs(modes) if m == Mode.ADAPTIVE]
    if not phases or period <= 0:
        return window
    wanted = max(phases) / MIN_ADAPTIVE_WINDOWS
    if window <= wanted or wanted <= 0:
        return window
    exponent = math.floor(math.log10(wanted)) - 2
    return math.floor(wanted / 10.0**exponent * (1 + 1e-12)) * 10.0**exponent


def phase_windows(time: np.ndarray, modes: np.ndarray, window: float) -> list[tuple[int, int, int]]:
    """Windows [start, stop) of ``window`` seconds inside each run of constant mode, with the
    mode: no window straddles a change of mode."""
    out = []
    for a, b, mode in mode_runs(modes):
        out += [(a + x, a + y, mode) for x, y in window_edges(time[a:b], window)]
    return out


def drift_diagnostics(time, values: np.ndarray, modes: np.ndarray, lower: float, upper: float, window: float) -> dict:
    """Slope per window, a monotonic-drift flag, first time at a bound, final vs initial.

    Only windows of the adaptive phases (mode 2) count. The drift is monotonic when the window
    means rise (or fall) from each adaptive window to the next, over at least three windows.
    """
    edges = [(a, b) for a, b, mode in phase_windows(time, modes, window) if mode == Mode.ADAPTIVE]
    slopes = [float(x) for x in window_slopes(time, values, edges)] if edges else []
    means = np.array([values[a:b].mean() for a, b in edges])
    steps = np.diff(means)
    rising = int(np.sum(steps > 0))
    falling = int(np.sum(steps < 0))
    monotonic = bool(steps.size >= 2 and (rising == steps.size or falling == steps.size))
    at_bound = np.nonzero((values <= lower) | (values >= upper))[0]
    initial, final = float(values[0]), float(values[-1])
    return {
        "initial": initial,
        "final": final,
        "change": final - initial,
        "relative_change": (final - initial) / initial if initial != 0 else None,
        "slope_per_window": slopes,
        "monotonic_drift": monotonic,
        "direction": "rising" if rising > falling else ("falling" if falling > rising else "none"),
        "first_time_at_bound": float(time[at_bound[0]]) if at_bound.size else None,
    }


def replay_inputs(inputs: ReplayInputs, law: str | None = None, window: float = 15.0, **law_options) -> ReplayResult:
    """Run the observer over prepared inputs with ``law`` (default: the controller's own)."""
    controller = inputs.setup.controller
    if law is not None or law_options:
        controller = controller_for_law(controller, law or controller.law, **law_options)
    ctrl = controller_vector(controller)
    c = inputs.columns
    n = inputs.time.size
    out = np.empty((n, len(OUTPUTS)))
    state = initial_observer_state(controller)
    assert state.size == OBSERVER_STATE_SIZE
    replay_kernel(
        ctrl,
        inputs.modes,
        c["position"],
        c["velocity"],
        c["acceleration"],
        c["position_ref"],
        c["velocity_ref"],
        c["acceleration_ref"],
        state,
        out,
    )
    if not np.all(np.isfinite(out)):
        first = int(np.nonzero(~np.all(np.isfinite(out), axis=1))[0][0])
        raise LogError(
            f"{inputs.source}: the observer diverged at t = {inputs.time[first]:.6g} s "
            f"with the {controller.law} law; check the controller parameters"
        )
    estimates = {name: out[:, i] for i, name in enumerate(OUTPUTS)}
    measured = measured_friction(inputs)
    modes = inputs.modes
    asked = window
    window = statistics_window(inputs.time, modes, window)
    notes = []
    if window < asked:
        longest = max((b - a) for a, b, m in mode_runs(modes) if m == Mode.ADAPTIVE) * controller.control_period
        notes.append(
            f"statistics window shrunk from {asked:g} s to {window:g} s so that the adaptive phase "
            f"({longest:.4g} s) holds {MIN_ADAPTIVE_WINDOWS} windows"
        )
    gap = estimates["friction_hat"] - measured if measured is not None else None
    windows = []
    for a, b, mode in phase_windows(inputs.time, modes, window):
        stats: dict[str, Any] = {"start": float(inputs.time[a]), "stop": float(inputs.time[b - 1]), "mode": mode}
        for name in ESTIMATES:
            v = estimates[name][a:b]
            stats[name] = {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max())}
        if gap is not None:
            stats["friction_rms_gap"] = _rms(gap[a:b])
        windows.append(stats)
    by_mode = {}
    for mode in Mode:
        selected = modes == mode
        if not np.any(selected):
            continue
        index = np.nonzero(selected)[0]
        entry: dict = {
            "name": MODE_NAMES[mode],
            "samples": int(index.size),
            "start": float(inputs.time[index[0]]),
            "stop": float(inputs.time[index[-1]]),
            "friction_rms_gap": _rms(gap[selected]) if gap is not None else None,
        }
        for name in ESTIMATES:
            values = estimates[name][selected]
            entry[f"{name}_change"] = float(values[-1] - values[0])
        by_mode[MODE_NAMES[mode]] = entry
    # the paper law projects onto the lower bounds only (observer_step), so only they count
    uppers = (np.inf,) * 3 if controller.law == "paper" else controller.upper_bounds
    drift = {
        name: drift_diagnostics(
            inputs.time, estimates[name], inputs.modes, controller.lower_bounds[i], uppers[i], window
        )
        for i, name in enumerate(ESTIMATES)
    }
    return ReplayResult(controller.law, inputs, estimates, measured, windows, drift, by_mode, window, notes)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values * values)))


@dataclass
class ReplayOutcome:
    results: dict[str, dict[str, ReplayResult]]  # log path -> law -> result
    overview: list[dict]
    files: list[Path]


def _replay_one(args):
    (path, mapping, setup, controller_override, laws, law_options, window, out, use_log, schedule, guarded) = args
    from lugretool.logs import read_log
    from lugretool.report.replayreport import write_replay_outputs

    with identities_protected(guarded):  # in a worker process too: no output onto an input
        log = read_log(path, mapping, required=("position", "position_ref"))
        inputs = prepare_inputs(log, setup, use_log, controller_override, schedule)
        results = {}
        for law in laws:
            result = replay_inputs(inputs, law, window, **law_options)
            results[result.law] = result
        files = write_replay_outputs(results, Path(out))
    return str(path), results, files


def output_directories(paths: Sequence[str | Path], out: str | Path) -> list[Path]:
    """Where the outputs of each log go: ``out`` for one log, ``out/<log stem>`` for several
    (numbered when two logs share a stem)."""
    out = Path(out)
    stems = [Path(p).stem for p in paths]
    if len(set(stems)) != len(stems):
        stems = [f"{i + 1}_{stem}" for i, stem in enumerate(stems)]
    return [out if len(paths) == 1 else out / stem for stem in stems]


def result_logs(paths: Sequence[str | Path], out: str | Path, laws: Sequence[str | None]) -> list[Path]:
    """The results logs :func:`replay_logs` will write (a ``None`` law: the controller's own)."""
    from lugretool.report.replayreport import results_log_name

    named = [law or "own" for law in laws]
    return [d / results_log_name(law, len(named)) for d in output_directories(paths, out) for law in named]


def replay_logs(
    paths: Sequence[Path],
    out: Path,
    setup: Setup,
    laws: Sequence[str] | None = None,
    controller_override: Controller | None = None,
    mapping=None,
    window: float = 15.0,
    jobs: int = 1,
    use_log_parameters: bool = True,
    schedule: tuple[float | None, float | None] | None = None,
    **law_options,
) -> ReplayOutcome:
    """Replay each log with each law; write per-log reports and one overview.

    With one log the outputs go to ``out``; with several, to ``out/<log stem>/`` each, and
    ``out/overview.md`` / ``overview.json`` compare them.
    """
    if not paths:
        raise UsageError("give at least one log to replay")
    if jobs < 1:
        raise UsageError(f"jobs = {jobs} must be >= 1")
    law_list = list(laws) if laws else [None]
    for law in law_list:
        if law is not None and law not in ADAPTATION_LAWS:
            raise UsageError(f"unknown adaptation law {law!r}; expected one of {', '.join(ADAPTATION_LAWS)}")
    if window <= 0:
        raise UsageError(f"window {window:g} s must be > 0")
    out = Path(out)
    guarded = protected_inputs()
    tasks = []
    for path, target in zip(paths, output_directories(paths, out), strict=True):
        tasks.append(
            (
                path,
                mapping,
                setup,
                controller_override,
                law_list,
                law_options,
                window,
                target,
                use_log_parameters,
                schedule,
                guarded,
            )
        )
    results: dict[str, dict[str, ReplayResult]] = {}
    files: list[Path] = []
    if jobs > 1 and len(tasks) > 1:
        from lugretool.executor import executor

        with executor("local", min(jobs, len(tasks))) as ex:
            outputs = ex.map(_replay_one, tasks, names=[str(p) for p in paths])
    else:  # in this process, errors as they are
        outputs = [_replay_one(task) for task in tasks]
    for index, (source, per_law, written) in enumerate(outputs):
        # the same file given twice still gets two entries
        label = source if source not in results else f"{source}#{index + 1}"
        results[label] = per_law
        files.extend(written)
    overview = []
    for label, per_law in results.items():
        for law, result in per_law.items():
            row: dict[str, Any] = {"log": label, "law": law, "samples": int(result.time.size)}
            for name in ESTIMATES:
                d = result.drift[name]
                row[f"{name}_initial"] = d["initial"]
                row[f"{name}_final"] = d["final"]
                row[f"{name}_monotonic"] = d["monotonic_drift"]
                row[f"{name}_at_bound"] = d["first_time_at_bound"]
            row["friction_rms_gap_adaptive"] = result.friction_rms_gap_adaptive
            row["adaptive_samples"] = result.by_mode.get(MODE_NAMES[Mode.ADAPTIVE], {}).get("samples", 0)
            overview.append(row)
    if len(paths) > 1:
        from lugretool.report.replayreport import write_overview

        files.extend(write_overview(overview, out))
    return ReplayOutcome(results, overview, files)


def needs_compile() -> bool:
    """Whether the next replay compiles its kernel first (a cold numba cache)."""
    from lugretool._jit import needs_compile as _needs_compile

    return _needs_compile(replay_kernel)

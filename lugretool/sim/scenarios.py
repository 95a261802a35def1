"""Scenarios of the simulated bench: reference trajectories and command programmes.

A scenario yields, on the control grid, the four reference columns (position, velocity,
acceleration and jerk), the controller kind the loop runs, and the initial plant state.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lugretool.errors import UsageError
from lugretool.sim.kernel import CASCADE, N_COLUMNS, OPEN_LOOP, PRESSURE_LOOP, VELOCITY_PI

SCENARIOS = ("tracking", "friction-sweep", "valve-test", "presliding")
TRAJECTORIES = ("sine", "step", "csv")

#: memory of one simulated sample [bytes]: the recorded columns, the references (scenario and
#: result), noise draws, mode and time, 8 bytes each
BYTES_PER_SAMPLE = 8 * (N_COLUMNS + 2 * 4 + 3 + 1 + 2)
#: a run may take at most this share of the machine's memory
MEMORY_SHARE = 0.5


def _physical_memory() -> int | None:
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None


def _size(n: float) -> str:
    for unit, scale in (("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n / 1e3:.3g} kB"


def check_run_size(samples: float, period: float) -> None:
    """Refuse a run whose arrays would not fit: ``samples`` control periods of ``period`` [s]
    need about ``BYTES_PER_SAMPLE`` bytes each, checked against ``MEMORY_SHARE`` of the
    machine's memory before anything is allocated."""
    needed = samples * BYTES_PER_SAMPLE
    memory = _physical_memory()
    if memory is not None and needed > MEMORY_SHARE * memory:
        raise UsageError(
            f"a run of {samples:.4g} control periods of {period:g} s ({samples * period:.4g} s) would need "
            f"{_size(needed)} of memory, more than half of this machine's {_size(memory)}: shorten the run "
            "or lengthen the control period"
        )


@dataclass(frozen=True)
class Scenario:
    """A programme for the bench loop on a uniform grid ``times``. [s]"""

    name: str
    times: np.ndarray
    references: np.ndarray  # (n, 4): position_ref [m], velocity_ref [m/s], accel [m/s^2], jerk
    kind: int
    initial_position: float
    #: (kp [N s/m], ki [N/m]) of the velocity loop, for friction sweeps
    pi_gains: tuple[float, float] = (0.0, 0.0)
    description: str = ""
    #: samples at which a plateau of constant reference speed begins and ends (friction sweep)
    segments: list[tuple[int, int]] = field(default_factory=list)
    #: signal names under which the four reference columns are logged ("" = not logged)
    reference_columns: tuple[str, str, str, str] = ("position_ref", "velocity_ref", "acceleration_ref", "jerk_ref")
    #: length of one cycle of the reference [s], for plots of the first and last cycles (tracking)
    cycle: float | None = None


def _grid(duration: float, period: float) -> np.ndarray:
    if not (duration > 0 and math.isfinite(duration)):
        raise UsageError(f"duration {duration!r} s must be a positive number")
    if not (period > 0 and math.isfinite(period)):
        raise UsageError(f"control period {period!r} s must be a positive number")
    check_run_size(duration / period, period)
    n = int(round(duration / period))
    if n < 2:
        raise UsageError(f"duration {duration:g} s is shorter than two control periods")
    return np.arange(n) * period


def sine_trajectory(
    times: Any, offset: float = 0.5, amplitude: float = 0.4, angular_frequency: float = 2.0
) -> np.ndarray:
    """The paper's test, y_ref = 0.5 + 0.4 sin(2 t) [m], with its analytic derivatives."""
    w = angular_frequency
    s, c = np.sin(w * times), np.cos(w * times)
    return np.column_stack([offset + amplitude * s, amplitude * w * c, -amplitude * w * w * s, -amplitude * w**3 * c])


def smoothed_steps(times: Any, levels: Any, hold_time: Any, bandwidth: Any, start: Any = None) -> np.ndarray:
    """Steps between ``levels`` [m], each held ``hold_time`` [s], filtered by ``w^4/(s+w)^4``.

    The filter output has continuous position, velocity and acceleration and a bounded jerk
    (the paper asks a reference with bounded jerk). Exact discretization for the piecewise
    constant step input; the four filter states are position and its first three derivatives.
    """
    from scipy.linalg import expm

    levels = np.asarray(levels, dtype=float)
    w = float(bandwidth)
    a = np.zeros((4, 4))
    a[0, 1] = a[1, 2] = a[2, 3] = 1.0
    a[3] = [-(w**4), -4 * w**3, -6 * w**2, -4 * w]
    b = np.array([0.0, 0.0, 0.0, w**4])
    period = times[1] - times[0]
    augmented = np.zeros((5, 5))
    augmented[:4, :4] = a * period
    augmented[:4, 4] = b * period
    phi = expm(augmented)
    ad, bd = phi[:4, :4], phi[:4, 4]
    first = levels[0] if start is None else float(start)
    state = np.array([first, 0.0, 0.0, 0.0])
    out = np.empty((times.size, 4))
    for k, t in enumerate(times):
        target = levels[min(int(t // hold_time), levels.size - 1)]
        out[k] = state
        state = ad @ state + bd * target
    return out


def _read_trajectory(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Time [s] and position_ref [m] of a trajectory CSV, checked."""
    import pandas as pd

    from lugretool.errors import LogError

    try:
        frame = pd.read_csv(path, sep=None, engine="python")
    except (OSError, ValueError, pd.errors.ParserError) as err:
        raise LogError(f"cannot read trajectory {path}: {err}") from None
    columns = {c.split("[")[0].strip(): c for c in frame.columns}
    for name in ("time", "position_ref"):
        if name not in columns:
            raise LogError(f"trajectory {path} has no column {name!r}; columns: {', '.join(map(str, frame.columns))}")
    t = frame[columns["time"]].to_numpy(float)
    y = frame[columns["position_ref"]].to_numpy(float)
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise LogError(f"trajectory {path} holds non-numeric or missing values")
    if t.size < 6 or np.any(np.diff(t) <= 0):
        raise LogError(f"trajectory {path}: time must increase strictly, with at least 6 rows")
    return t, y


def csv_duration(path: Path, period: float) -> float:
    """The longest duration [s] on the control grid of ``period`` [s] that a trajectory CSV
    covers: the default duration of a CSV trajectory."""
    t, _ = _read_trajectory(Path(path))
    return (math.floor((t[-1] - t[0]) / period + 1e-9) + 1) * period


def csv_trajectory(times: Any, path: Path) -> np.ndarray:
    """A reference read from a CSV with ``time`` [s] and ``position_ref`` [m] columns.

    Derivatives come from a quintic interpolating spline (bounded jerk). The trajectory is
    not extrapolated: the requested duration must lie within the file's time span.
    """
    from scipy.interpolate import make_interp_spline

    t, y = _read_trajectory(Path(path))
    if times[-1] > t[-1] - t[0] + 1e-12:
        raise UsageError(f"duration {times[-1]:g} s exceeds the trajectory {path} ({t[-1] - t[0]:g} s)")
    spline = make_interp_spline(t - t[0], y, k=5)
    return np.column_stack([spline(times, nu) for nu in range(4)])


def tracking(
    duration: float = 300.0,
    period: float = 1e-3,
    trajectory: str = "sine",
    csv_path: Any = None,
    step_levels: Any = (0.3, 0.7),
    step_hold: float = 3.0,
    step_bandwidth: float = 8.0,
) -> Scenario:
    """Closed-loop position tracking with the cascade controller."""
    times = _grid(duration, period)
    if trajectory == "sine":
        references = sine_trajectory(times)
        text = "y_ref = 0.5 + 0.4 sin(2 t) m (the paper's test)"
        cycle = math.pi  # the period of sin(2 t)
    elif trajectory == "step":
        levels = np.resize(np.asarray(step_levels, float), int(duration // step_hold) + 1)
        references = smoothed_steps(times, levels, step_hold, step_bandwidth)
        text = f"smoothed steps between {step_levels} m every {step_hold:g} s"
        cycle = len(step_levels) * step_hold
    elif trajectory == "csv":
        if csv_path is None:
            raise UsageError("the csv trajectory needs a trajectory file (time [s], position_ref [m])")
        references = csv_trajectory(times, Path(csv_path))
        text = f"trajectory from {csv_path}"
        cycle = min(10.0, times[-1] / 2)  # no known period: the first and last 10 s at most
    else:
        raise UsageError(f"unknown trajectory {trajectory!r}; expected one of {', '.join(TRAJECTORIES)}")
    return Scenario("tracking", times, references, CASCADE, float(references[0, 0]), description=text, cycle=cycle)


DEFAULT_SWEEP_SPEEDS = (0.004, 0.008, 0.015, 0.025, 0.04, 0.07, 0.12, 0.2, 0.35)


def friction_sweep(
    speeds: Any = DEFAULT_SWEEP_SPEEDS,
    period: float = 1e-3,
    travel: float = 0.6,
    max_plateau: float = 4.0,
    pause: float = 1.0,
    kp: float = 550.0,
    ki: float = 15000.0,
    start: float = 0.2,
) -> Scenario:
    """Constant-speed plateaus in both directions under a velocity PI loop (static map test).

    For each speed, the piston runs up at +v over ``travel`` [m] (or ``max_plateau`` [s],
    whichever is shorter), pauses, runs back at -v and pauses again.
    """
    speeds = [float(v) for v in speeds]
    if not speeds or any(not (v > 0 and math.isfinite(v)) for v in speeds):
        raise UsageError(f"sweep speeds {speeds} must be positive numbers [m/s]")
    if not (period > 0 and math.isfinite(period)):
        raise UsageError(f"control period {period!r} s must be a positive number")
    check_run_size(sum(2.0 * (min(travel / v, max_plateau) + pause) for v in speeds) / period, period)
    pieces, segments, k = [], [], int(round(pause / period))
    pieces.append(np.zeros(k))
    for v in speeds:
        run = min(travel / v, max_plateau)
        m = int(round(run / period))
        for direction in (1.0, -1.0):
            segments.append((k, k + m))
            pieces.append(np.full(m, direction * v))
            pieces.append(np.zeros(int(round(pause / period))))
            k += m + int(round(pause / period))
    velocity_ref = np.concatenate(pieces)
    times = np.arange(velocity_ref.size) * period
    references = np.zeros((times.size, 4))
    references[:, 1] = velocity_ref
    references[:, 0] = start + np.concatenate([[0.0], np.cumsum(velocity_ref[:-1]) * period])
    return Scenario(
        "friction-sweep",
        times,
        references,
        VELOCITY_PI,
        start,
        (kp, ki),
        description=f"velocity plateaus at +-{', '.join(f'{v:g}' for v in speeds)} m/s",
        segments=segments,
    )


DEFAULT_VALVE_COMMANDS = (0.12, 0.18, 0.25, 0.35, 0.5, 0.7, 1.0)


#: level pairs of the valve test's spool block: each toggled a, b, a, b at + then at -, every
#: ``spool_hold``; the small pair stays under a rate limit of 25 /s, the large one saturates it
DEFAULT_SPOOL_STEPS = ((0.3, 0.4), (0.25, 0.55), (0.2, 0.9))


def spool_block(period: float, steps: Any = DEFAULT_SPOOL_STEPS, hold: float = 0.02, repeats: int = 8) -> np.ndarray:
    """Fast command changes between open-valve levels: the spool's dynamics and the loop delay. [-]

    0.2 s closed, then for each level pair (a, b) ``repeats`` times a, b, a, b at + and at -,
    each held ``hold`` [s], then 0.2 s closed: the pressures stay mid-range while the spool
    moves ``2 * 4 * repeats`` times per pair (192 changes in 4.8 s by default).
    """
    pairs = [(float(a), float(b)) for a, b in steps]
    if any(not (0 < abs(u) <= 1) for pair in pairs for u in pair):
        raise UsageError(f"spool-step levels {pairs} must lie in (0, 1]")
    if not (hold >= period) or repeats < 1:
        raise UsageError(f"spool steps need a hold of at least one period ({hold!r} s) and repeats >= 1 ({repeats})")
    m = int(round(hold / period))
    closed = np.zeros(int(round(0.2 / period)))
    parts = [closed]
    for a, b in pairs:
        for _ in range(repeats):
            for sign in (1.0, -1.0):
                parts += [np.full(m, sign * level) for level in (a, b, a, b)]
    parts.append(closed)
    return np.concatenate(parts)


def valve_test(
    commands: Any = DEFAULT_VALVE_COMMANDS,
    period: float = 1e-3,
    step_time: float = 1.2,
    position: float = 0.5,
    spool_steps: Any = DEFAULT_SPOOL_STEPS,
    spool_hold: float = 0.02,
    spool_repeats: int = 8,
) -> Scenario:
    """Blocked piston, stepped commands +u then -u for each magnitude: flow identification;
    then (unless ``spool_steps`` is empty) :func:`spool_block`, for the spool's dynamics.

    Each step starts from the pressures the previous one left, so the chambers sweep the whole
    range between atmosphere and supply at several command magnitudes. The block comes after the
    steps, so the steps and their noise draws are those of a test without it.
    """
    commands = [float(u) for u in commands]
    if not commands or any(not (0 < u <= 1) for u in commands):
        raise UsageError(f"valve-test commands {commands} must lie in (0, 1]")
    if not (period > 0 and math.isfinite(period)):
        raise UsageError(f"control period {period!r} s must be a positive number")
    check_run_size((0.25 + 2 * len(commands)) * step_time / period, period)
    m = int(round(step_time / period))
    program = [np.zeros(m // 4)]
    for u in commands:
        program += [np.full(m, u), np.full(m, -u)]
    steps = list(spool_steps or ())
    if steps:
        program.append(spool_block(period, steps, spool_hold, spool_repeats))
    command = np.concatenate(program)
    check_run_size(command.size, period)
    times = np.arange(command.size) * period
    references = np.zeros((times.size, 4))
    references[:, 0] = command
    block = f", then {8 * spool_repeats * len(steps)} spool steps held {spool_hold:g} s" if steps else ""
    return Scenario(
        "valve-test",
        times,
        references,
        OPEN_LOOP,
        position,
        description=f"blocked piston at {position:g} m, command steps +-{commands}{block}",
    )


#: pre-sliding amplitudes of the presliding test, as fractions of the static friction Fs
DEFAULT_PRESLIDING_LEVELS = (0.3, 0.6, 0.9)


def _ramps(corners: list[float], rate: float, period: float) -> tuple[np.ndarray, np.ndarray]:
    """A piecewise-linear signal through ``corners`` at slope +-``rate`` and its slope."""
    values, slopes = [np.array([corners[0]])], [np.array([0.0])]
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        m = max(1, int(round(abs(b - a) / rate / period)))
        step = np.linspace(a, b, m + 1)[1:]
        values.append(step)
        slopes.append(np.full(m, (b - a) / (m * period)))
    return np.concatenate(values), np.concatenate(slopes)


def presliding(
    static_friction: float,
    area: float,
    period: float = 1e-3,
    levels: Any = DEFAULT_PRESLIDING_LEVELS,
    cycles: int = 3,
    breakaway: float = 1.1,
    ramp_time: float = 0.5,
    hold: float = 0.5,
    position: float = 0.5,
) -> Scenario:
    """Slow force ramps below and through break-away, with reversals: the dynamic friction test.

    A differential-pressure loop (:mod:`lugretool.sim.pressure_loop`) makes the force
    A (p1 - p2) follow triangles of amplitude ``levels`` x Fs (``cycles`` each: 0, +a, -a, 0),
    then one ramp to +``breakaway`` x Fs and back to 0 and one to -``breakaway`` x Fs and back,
    each followed by a hold, and a last pre-sliding triangle at the middle level from the state
    the slip left. Below Fs the piston moves only by its pre-sliding displacement (at most
    Fs/sigma0); beyond it, it breaks away and slides until the force falls under Fc.

    Parameters
    ----------
    static_friction : float
        Fs of the bench (the ramps are scaled by it). [N]
    area : float
        Piston area A. [m^2]
    period : float
        Control period. [s]
    levels : sequence of float
        Pre-sliding amplitudes as fractions of Fs, each in (0, 1). [1]
    cycles : int
        Triangles per level.
    breakaway : float
        Peak of the break-away ramps as a fraction of Fs (> 1). [1]
    ramp_time : float
        Time a ramp takes to change the force by Fs. [s]
    hold : float
        Rest at zero force at the start and after each break-away. [s]
    position : float
        Where the piston starts. [m]
    """
    levels = [float(a) for a in levels]
    if not levels or any(not (0.0 < a < 1.0) for a in levels):
        raise UsageError(f"presliding levels {levels} must lie in (0, 1) (fractions of the static friction)")
    if not (breakaway > 1.0 and math.isfinite(breakaway)):
        raise UsageError(f"presliding break-away peak {breakaway!r} must be a number > 1 (a fraction of Fs)")
    for name, value in (("static friction", static_friction), ("area", area), ("ramp time", ramp_time)):
        if not (value > 0.0 and math.isfinite(value)):
            raise UsageError(f"presliding {name} {value!r} must be a positive number")
    if int(cycles) < 1:
        raise UsageError(f"presliding cycles {cycles!r} must be >= 1")
    rate = 1.0 / ramp_time  # [Fs/s]
    corners = [0.0]
    for a in levels:
        corners += [a, -a, 0.0] * int(cycles)
    pieces, rates = [], []

    def add(corner_list: list[float], rest: float) -> None:
        values, slopes = _ramps(corner_list, rate, period)
        pieces.append(values)
        rates.append(slopes)
        n = int(round(rest / period))
        pieces.append(np.full(n, corner_list[-1]))
        rates.append(np.zeros(n))

    add([0.0], hold)
    add(corners, 0.0)
    add([0.0, breakaway, 0.0], hold)
    add([0.0, -breakaway, 0.0], hold)
    middle = levels[len(levels) // 2]
    add([0.0, middle, -middle, 0.0], hold)
    force = np.concatenate(pieces) * static_friction  # [N]
    force_rate = np.concatenate(rates) * static_friction  # [N/s]
    return force_programme(
        force,
        area,
        period,
        position,
        description=(
            f"force ramps of +-{', '.join(f'{a:g}' for a in levels)} Fs and through break-away "
            f"(+-{breakaway:g} Fs), {ramp_time:g} s per Fs, piston free"
        ),
        force_rate=force_rate,
    )


def force_programme(
    force: Any,
    area: float,
    period: float = 1e-3,
    position: float = 0.5,
    description: str = "force programme, piston free",
    force_rate: Any = None,
) -> Scenario:
    """Any force programme on the free piston: the pressure loop makes A (p1 - p2) follow it.

    Parameters
    ----------
    force : array_like
        The force A (p1 - p2) at each control period. [N]
    area : float
        Piston area A. [m^2]
    period : float
        Control period. [s]
    position : float
        Where the piston starts. [m]
    description : str
        Text of the run log's scenario description.
    force_rate : array_like, optional
        The force's rate, the loop's feed-forward (default: ``numpy.gradient`` of ``force``). [N/s]
    """
    force = np.asarray(force, float)
    if force.ndim != 1 or force.size < 2 or not np.all(np.isfinite(force)):
        raise UsageError("a force programme must be a finite sequence of at least 2 forces [N]")
    if not (area > 0.0 and math.isfinite(area)):
        raise UsageError(f"force programme area {area!r} must be a positive number")
    rate = np.gradient(force, period) if force_rate is None else np.asarray(force_rate, float)
    references = np.zeros((force.size, 4))
    references[:, 0] = force / area
    references[:, 1] = rate / area
    return Scenario(
        "presliding",
        np.arange(force.size) * period,
        references,
        PRESSURE_LOOP,
        position,
        description=description,
        reference_columns=("differential_pressure_ref", "", "", ""),
    )

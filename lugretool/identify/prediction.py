"""Command-driven prediction error of a recorded run: the objective of the grey-box fits.

A closed-loop re-simulation of a recorded run is not a smooth function of the plant's
parameters: the loop's saturating commands and the valve inversion's switches make it chaotic,
and a relative change of 1e-6 in a friction coefficient moves the re-simulated piston by tenths
of a millimetre after a few seconds. Comparing it with the record measures the noise, not the
parameters. The prediction here has no controller: the plant
(:func:`lugretool.sim.command_driven.command_driven`, the simulator's own step) is driven by
the *recorded* valve command, shifted by the loop delay, over segments of :data:`HORIZON`
reset to the recorded position and pressures (velocity, bristle and spool carried over). Its
residuals (recorded minus predicted position and pressures at every sample but the resets) are
divided by each channel's white-noise level (:func:`noise_level`) and grouped in blocks of
:data:`BLOCK_SEGMENTS` segments for the intervals
(:func:`lugretool.identify.lsqfit.block_covariance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lugretool.errors import LugretoolError, SimulationError
from lugretool.params import Setup

#: channels the prediction is compared with, in the log's names
CHANNELS = ("position", "pressure_1", "pressure_2")
#: length of a segment of a running log (between two resets to the record) [s]
HORIZON = 0.1
#: segments per block of the interval's sandwich (0.5 s of a running log)
BLOCK_SEGMENTS = 5


@dataclass
class PredictionRun:
    """One recorded run prepared for the command-driven prediction."""

    source: str
    setup: Setup  #: controller (its control period: the samples') and simulation of the log
    command: np.ndarray  #: recorded valve command [-]
    measured: dict[str, np.ndarray]  #: recorded channels fitted [m, Pa]
    scales: dict[str, float]  #: their white-noise levels [m, Pa]
    starts: np.ndarray  #: first sample of each segment
    keep: np.ndarray  #: bool (n,): samples compared (all but the resets)
    blocks: np.ndarray  #: block of each compared sample
    blocked: bool  #: the piston is held (a valve test)
    velocity: float  #: velocity at the first sample [m/s]
    resets: np.ndarray  #: (3, segments): position [m] and pressures [Pa] each segment starts from
    #: bool (n,): samples whose plant is stepped (elsewhere only the spool moves); None: all
    active: np.ndarray | None = None

    @property
    def size(self) -> int:
        """Number of residuals of the run."""
        return int(self.keep.sum()) * len(self.measured)


def noise_level(values: np.ndarray) -> float:
    """White-noise level of a recorded channel from its second differences. [its unit]

    The second difference of white noise of standard deviation s has variance 6 s^2, and a
    smooth signal sampled fast adds little to it; the median absolute deviation (times 1.4826,
    its ratio to the standard deviation of a normal law) ignores the few samples where the
    signal itself changes fast.
    """
    d2 = np.diff(np.asarray(values, float), 2)
    if d2.size == 0:
        return 0.0
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    return 1.4826 * mad / math.sqrt(6.0)


def initial_velocity(position: np.ndarray, period: float, samples: int = 10) -> float:
    """Least-squares slope of the first ``samples`` positions [m] sampled every ``period`` [s]. [m/s]"""
    y = np.asarray(position[:samples], float)
    if y.size < 2:
        return 0.0
    t = np.arange(y.size) * period
    return float(np.polyfit(t, y, 1)[0])


def prepare_prediction(
    source: str,
    setup: Setup,
    command: np.ndarray,
    channels: dict[str, np.ndarray],
    *,
    blocked: bool = False,
    horizon: float = HORIZON,
    block_segments: int = BLOCK_SEGMENTS,
) -> PredictionRun:
    """A recorded run (its valve ``command`` and the ``channels`` of :data:`CHANNELS` it has)
    cut into segments of ``horizon`` [s], with each channel's noise level as its weight.

    A channel whose noise level is zero (a noise-free or a constant record) is weighed by a
    millionth of its spread; a constant one is left out. A held piston (``blocked``) stays at
    the median recorded position (mid-stroke without one) and its position is not compared;
    missing pressures start every segment at mid pressure.
    """
    period = setup.controller.control_period
    n = int(np.asarray(command).size)
    length = max(2, int(round(horizon / period)))
    starts = np.arange(0, max(n - 1, 1), length, dtype=np.int64)
    keep = np.ones(n, bool)
    keep[starts] = False
    segment = np.cumsum(~keep) - 1
    measured, scales = {}, {}
    for name in CHANNELS:
        if name not in channels or (blocked and name == "position"):
            continue
        values = np.asarray(channels[name], float)
        spread = float(np.std(values))
        scale = max(noise_level(values), 1e-6 * spread)
        if scale > 0.0:
            measured[name], scales[name] = values, scale
    position = channels.get("position")
    velocity = 0.0 if blocked or position is None else initial_velocity(position, period)
    air = setup.plant.air
    middle = 0.5 * (air.supply_pressure + air.atmospheric_pressure)
    resets = np.empty((3, starts.size))
    if position is None:
        resets[0] = 0.5 * setup.plant.cylinder.stroke
    else:
        resets[0] = float(np.median(position)) if blocked else np.asarray(position, float)[starts]
    for row, name in ((1, "pressure_1"), (2, "pressure_2")):
        resets[row] = np.asarray(channels[name], float)[starts] if name in channels else middle
    return PredictionRun(
        source,
        setup,
        np.asarray(command, float),
        measured,
        scales,
        starts,
        keep,
        (segment // block_segments)[keep],
        blocked,
        velocity,
        resets,
    )


def predict(plant_setup: Setup, run: PredictionRun, delay: int) -> dict[str, np.ndarray]:
    """The prediction of ``run`` on ``plant_setup``'s plant with a loop ``delay`` [samples]:
    position [m], velocity [m/s], pressures [Pa] and spool [-] at every sample.

    Raises
    ------
    SimulationError
        If the prediction leaves the pressures' range [0, 2 Ps] or becomes non-finite.
    """
    from lugretool.sim.command_driven import PREDICTED, applied_command, command_driven
    from lugretool.sim.inputs import kernel_inputs

    setup = run.setup.replace(plant=plant_setup.plant)
    pv, _, (max_flow, fp, fu), _, _ = kernel_inputs(setup, noise=False)
    n = run.command.size
    out = np.empty((len(PREDICTED), n))
    bad = command_driven(
        pv,
        max_flow,
        fp,
        fu,
        setup.simulation.substeps,
        setup.controller.control_period,
        applied_command(run.command, delay),
        run.blocked,
        run.starts,
        np.ascontiguousarray(run.resets[0]),
        np.ascontiguousarray(run.resets[1]),
        np.ascontiguousarray(run.resets[2]),
        run.velocity,
        np.ones(n, bool) if run.active is None else run.active,
        out,
    )
    if bad >= 0:
        raise SimulationError(
            f"{run.source}: the prediction left the pressures' range at sample {bad} "
            f"(t = {bad * setup.controller.control_period:.4f} s)"
        )
    return dict(zip(PREDICTED, out, strict=True))


def prediction_residuals(plant_setup: Setup, run: PredictionRun, delay: int) -> np.ndarray:
    """Recorded minus predicted channels at the compared samples, each over its noise level,
    concatenated channel after channel. [-]"""
    predicted = predict(plant_setup, run, delay)
    return np.concatenate(
        [((values - predicted[name]) / run.scales[name])[run.keep] for name, values in run.measured.items()]
    )


def residual_blocks(runs: list[PredictionRun]) -> np.ndarray:
    """The block of every residual of ``runs`` (as :func:`prediction_residuals` orders them,
    run after run), numbered across the runs."""
    out, offset = [], 0
    for run in runs:
        count = int(run.blocks.max(initial=-1)) + 1
        out.append(np.tile(run.blocks + offset, len(run.measured)))
        offset += count
    return np.concatenate(out) if out else np.zeros(0, dtype=np.int64)


def safe_residuals(plant_setup: Setup, runs: list[PredictionRun], delay: int) -> np.ndarray:
    """:func:`prediction_residuals` of every run, or inf everywhere where the plant is invalid or
    the prediction fails (the optimizer steps back)."""
    try:
        return np.concatenate([prediction_residuals(plant_setup, r, delay) for r in runs])
    except LugretoolError:
        return np.full(sum(r.size for r in runs), np.inf)

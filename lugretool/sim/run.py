"""The simulate API: one contract for every scenario, and a result object with ``to_pandas()``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from lugretool._jit import needs_compile_for
from lugretool.control import (
    initial_observer_state,
)
from lugretool.errors import SimulationError, UsageError
from lugretool.filters import STATE_SIZE
from lugretool.model.valve import PROCESSES, cubic_values
from lugretool.params import Setup
from lugretool.progress import SILENT, Progress
from lugretool.results import ResultMethods
from lugretool.sim.inputs import full_plant_state, initial_plant_state, kernel_inputs
from lugretool.sim.kernel import (
    CASCADE,
    COL_FRICTION_HAT,
    COL_SIGMA0_HAT,
    COL_SIGMA1_HAT,
    COL_SIGMA2_HAT,
    COL_Z_HAT,
    COLUMNS,
    DIVERGED,
    N_COLUMNS,
    VELOCITY_PI,
    closed_loop,
    spool_factors,
)
from lugretool.sim.scenarios import Scenario, tracking

#: simulated time per kernel call, so that progress can be reported on long runs [s]
CHUNK_SECONDS = 10.0
#: the estimates have diverged once |friction_hat| exceeds this many times the largest force
#: the supply pressure can put on the piston, A Ps. Not a tight bound: in the paper's own
#: protocol the observer integrates -mu0 s of the large errors of the uncompensated window and
#: friction_hat reaches about 1.2e5 N (400 A Ps; z_hat 27 m) with gain set 1 before it settles.
ESTIMATE_FORCE_FACTOR = 1e6


@dataclass
class SimulationResult(ResultMethods):
    """Labelled output of :func:`simulate`.

    ``data`` maps every canonical signal name of the run to a float array on ``time`` [s]:
    measured (``position``, ``velocity``, ``acceleration``, ``pressure_1``, ``pressure_2``),
    the command, the references, the estimates and the true plant state.
    """

    setup: Setup
    scenario: Scenario
    seed: int
    noise: bool
    time: np.ndarray
    data: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.time if name == "time" else self.data[name]

    def summary(self) -> str:
        """The run in one line: scenario, length, seed and the tracking error."""
        period = self.setup.controller.control_period
        text = (
            f"{self.scenario.name}: {self.time.size * period:g} s simulated, seed {self.seed}, "
            f"sensor noise {'on' if self.noise else 'off'}"
        )
        if "position_ref" in self.data:
            error = self.tracking_error
            peak, rms = float(np.max(np.abs(error))), float(np.sqrt(np.mean(error**2)))
            text += f"; peak |error| {1e3 * peak:.3g} mm, rms {1e3 * rms:.3g} mm"
        return text

    def to_pandas(self) -> Any:
        """A DataFrame indexed by ``time`` [s], one column per signal."""
        import pandas as pd

        frame = pd.DataFrame(self.data, index=pd.Index(self.time, name="time"))
        return frame

    @property
    def tracking_error(self) -> np.ndarray:
        """Measured position minus reference. [m]"""
        return self.data["position"] - self.data["position_ref"]


def validate_run(setup: Setup, scenario: Scenario) -> None:
    """Refuse setups the bench cannot run, before anything is allocated.

    Every valve process must open within the command range (fu(1) > 0) and pass flow at some
    pressure (fp > 0 somewhere in [0, 1]); the piston must start, and a position reference
    stay, within the stroke.

    Raises
    ------
    SimulationError
        Naming the parameter, its value and what was expected.
    """
    valve = setup.plant.valve
    grid = np.linspace(0.0, 1.0, 1001)
    for name in PROCESSES:
        process = getattr(valve, name)
        opened = float(cubic_values(process.command_cubic, 1.0))
        if not opened > 0.0:
            raise SimulationError(
                f"valve.{name}.command_cubic gives fu(1) = {opened:.4g}: the process never opens at any "
                "command in [0, 1] (expected a cubic that rises above 0 within [0, 1])"
            )
        if not np.max(cubic_values(process.pressure_cubic, grid)) > 0.0:
            raise SimulationError(
                f"valve.{name}.pressure_cubic is <= 0 over the whole pressure range [0, 1]: the process never "
                "passes any flow"
            )
    stroke = setup.plant.cylinder.stroke
    start = scenario.initial_position
    if not 0.0 <= start <= stroke:
        raise SimulationError(
            f"the {scenario.name} scenario starts the piston at {start:g} m, outside the stroke [0, {stroke:g}] m "
            "(cylinder.stroke)"
        )
    if scenario.kind in (CASCADE, VELOCITY_PI) and scenario.references.size:
        low, high = float(scenario.references[:, 0].min()), float(scenario.references[:, 0].max())
        if low < 0.0 or high > stroke:
            raise SimulationError(
                f"the {scenario.name} scenario's position reference spans [{low:g}, {high:g}] m, beyond the "
                f"stroke [0, {stroke:g}] m (cylinder.stroke)"
            )


def _check_estimates(out: np.ndarray, start: int, stop: int, times: np.ndarray, setup: Setup) -> None:
    """Stop when the observer's estimates have left every physical scale (or are not finite)."""
    limit = ESTIMATE_FORCE_FACTOR * setup.plant.cylinder.area * setup.plant.air.supply_pressure
    rows = out[[COL_FRICTION_HAT, COL_Z_HAT, COL_SIGMA0_HAT, COL_SIGMA1_HAT, COL_SIGMA2_HAT], start:stop]
    bad = ~np.all(np.isfinite(rows), axis=0) | (np.abs(rows[0]) > limit)
    if np.any(bad):
        k = int(np.nonzero(bad)[0][0])
        f, z, s0, s1, s2 = rows[:, k]
        raise SimulationError(
            f"estimates diverged at t = {times[start + k]:.4f} s: friction_hat {f:.4g} N (more than "
            f"{ESTIMATE_FORCE_FACTOR:g} A Ps = {limit:.4g} N), z_hat {z:.4g} m, sigma0_hat {s0:.4g} N/m, "
            f"sigma1_hat {s1:.4g} N s/m, sigma2_hat {s2:.4g} N s/m; check observer_gain and the adaptation gains"
        )


#: largest wn h for a spool the RK4 stages resolve: the spool moves exactly, but the stages
#: see its opening only at 0, h/2 and h of a step, so a spool that settles within a step is
#: not resolved (1000 Hz at 2 substeps, wn h = 3.1: 6e-5 m off the reference in 0.3 s)
SPOOL_STEP_LIMIT = 2.5


def _check_spool_step(setup: Setup, omega: float) -> None:
    """A spool too fast for the RK4 step would be integrated wrongly: say how many substeps it needs."""
    period, substeps = setup.controller.control_period, setup.simulation.substeps
    if omega * period / substeps > SPOOL_STEP_LIMIT:
        needed = int(np.ceil(omega * period / SPOOL_STEP_LIMIT))
        raise SimulationError(
            f"valve.spool_frequency {setup.plant.valve.spool_frequency:g} Hz is too fast for {substeps} RK4 "
            f"substeps per {period:g} s period; set simulation.substeps to at least {needed}"
        )


#: said before a run that compiles the closed loop for other types than those it has code for
#: (the spool's dynamics after the instant valve's, or the other way round)
COMPILING_VARIANT = "compiling the model for {} (first run only)"


def needs_compile() -> bool:
    """Whether the next :func:`simulate` compiles the simulator first (a cold numba cache)."""
    from lugretool._jit import needs_compile as _needs_compile

    return _needs_compile(closed_loop)


def simulate(
    setup: Setup,
    scenario: Scenario,
    *,
    seed: int = 0,
    noise: bool = True,
    progress: Progress | None = None,
    initial_state: np.ndarray | None = None,
    sensor_noise: np.ndarray | None = None,
) -> SimulationResult:
    """Run ``scenario`` on the simulated bench of ``setup``.

    Parameters
    ----------
    setup : Setup
        Bench (true friction, sensors), controller and numerical settings.
    scenario : Scenario
        Programme on the control grid (see :mod:`lugretool.sim.scenarios`).
    seed : int
        Seed of the sensor-noise generator; a run is deterministic for a given seed.
    noise : bool
        False gives ideal sensors (no noise, no quantization).
    progress : Progress, optional
        Told the phase "simulating" of ``n`` control periods [s], advanced after each chunk
        (:mod:`lugretool.progress`).
    initial_state : array (5,) or (7,), optional
        Plant state (y [m], v [m/s], p1 [Pa], p2 [Pa], z [m], and optionally the spool position
        [-] and rate [1/s], else at rest, closed) at the first sample (default: at rest at the
        scenario's initial position with both chambers at mid pressure).
    sensor_noise : array (n, 3), optional
        Noise added to the sensed position [m], pressure_1 and pressure_2 [Pa] at each sample,
        instead of drawn noise (no quantization); e.g. the noise of a recording.

    The bench realism terms of the parameters apply: spool dynamics (``valve.spool_*``), the
    loop delay (``sensors.loop_delay``) and the pressure quantization
    (``sensors.pressure_resolution``, like the position one off with ``noise=False``).

    Raises
    ------
    SimulationError
        If the setup cannot run (:func:`validate_run`), the plant state becomes non-finite or
        a pressure leaves [0, 2 Ps], or the estimates diverge (|friction_hat| above
        ``ESTIMATE_FORCE_FACTOR`` A Ps); the message gives the simulated time and the state.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise UsageError(f"seed {seed!r} must be an integer >= 0")
    period = setup.controller.control_period
    times = scenario.times
    if times.size > 1 and not np.isclose(times[1] - times[0], period, rtol=1e-9, atol=0.0):
        raise SimulationError(f"scenario grid {times[1] - times[0]:g} s differs from the control period {period:g} s")
    validate_run(setup, scenario)
    pv, cv, (max_flow, fp, fu), filt, (pos_noise, resolution, p_noise, p_resolution) = kernel_inputs(setup, noise)
    _check_spool_step(setup, pv.spool_omega)
    n = times.size
    rng = np.random.default_rng(seed)
    draws = rng.standard_normal((n, 3)) if noise else np.zeros((n, 3))
    if sensor_noise is not None:
        draws = np.ascontiguousarray(sensor_noise, dtype=float).reshape(n, 3)
        pos_noise, resolution, p_noise, p_resolution = 1.0, 0.0, 1.0, 0.0
    modes = np.full(n, -1, dtype=np.int64)
    out = np.empty((N_COLUMNS, n))  # one contiguous row per signal: no copies afterwards
    if initial_state is None:
        plant_state = initial_plant_state(setup, scenario.initial_position)
    else:
        plant_state = full_plant_state(initial_state)
    observer_state = initial_observer_state(setup.controller)
    filter_state = np.zeros(STATE_SIZE)
    loop_state = np.zeros(1)
    delay = setup.plant.sensors.loop_delay
    delay_buffer = np.zeros(max(delay, 1))
    gains = np.array(scenario.pi_gains, dtype=float)
    # the velocity loop is the mechanical law with lambda = 0 and KD = kp (kernel docstring)
    velocity_cv = cv._replace(sliding_gain=0.0, damping_gain=float(gains[0]))
    spool = spool_factors(pv, period, setup.simulation.substeps)

    def arguments(start: int, stop: int) -> tuple[Any, ...]:
        """The closed loop's arguments for the samples ``start:stop``."""
        return (
            pv,
            cv,
            velocity_cv,
            max_flow,
            fp,
            fu,
            filt,
            scenario.kind,
            gains,
            setup.simulation.substeps,
            *spool,
            pos_noise,
            resolution,
            p_noise,
            p_resolution,
            delay,
            times[start:stop],
            scenario.references[start:stop],
            modes[start:stop],
            draws[start:stop],
            plant_state,
            observer_state,
            filter_state,
            loop_state,
            delay_buffer,
            out,
            start,
        )

    chunk = max(1, int(round(CHUNK_SECONDS / period)))
    if needs_compile():
        from lugretool.sim.compile import compile_closed_loop

        compile_closed_loop(spool[0] is not None)  # on two cores where it can, for this valve model
    elif needs_compile_for(closed_loop, *arguments(0, min(chunk, n))):
        # compiled for other types (the instant valve's), not these: the command line, which
        # asks for any code of the closed loop, has not said it
        kind = "the valve's spool dynamics" if spool[0] is not None else "an instant valve"
        (progress or SILENT).status(COMPILING_VARIANT.format(kind))
    done = 0.0  # simulated time reported so far [s]
    with (progress or SILENT).phase("simulating", n * period, "s") as advance:
        for start in range(0, n, chunk):
            stop = min(start + chunk, n)
            status, index = closed_loop(*arguments(start, stop))
            if status == DIVERGED:
                _check_estimates(out, start, start + index, times, setup)  # the cause, when it was the observer
                k = start + index
                t = times[k] if k < n else times[-1] + period
                y, v, p1, p2, z = plant_state[:5]
                raise SimulationError(
                    f"simulation diverged at t = {t:.4f} s: position {y:.6g} m, velocity {v:.6g} m/s, "
                    f"pressure_1 {p1:.6g} Pa, pressure_2 {p2:.6g} Pa, z {z:.6g} m (pressures must stay "
                    f"within [0, {2 * setup.plant.air.supply_pressure:g}] Pa); try more substeps or "
                    "smaller gains"
                )
            _check_estimates(out, start, stop, times, setup)
            advance(times[stop - 1] + period - done)
            done = times[stop - 1] + period
    data = dict(zip(COLUMNS, out, strict=True))
    for i, name in enumerate(scenario.reference_columns):
        if name:
            data[name] = scenario.references[:, i].copy()
    for name, values in data.items():
        if not np.all(np.isfinite(values)):  # the state checks above should make this impossible
            raise SimulationError(f"simulation produced non-finite values in {name}")
    return SimulationResult(setup=setup, scenario=scenario, seed=seed, noise=noise, time=times.copy(), data=data)


def compile_simulator(setup: Setup, progress: Progress | None = None) -> None:
    """Compile the simulator here (or load it from numba's cache) for the types ``setup`` gives,
    by simulating three control periods: before tasks run it on a cluster, so that its threads
    find it compiled and its processes load it from the shared cache, instead of each of them
    compiling it. ``progress`` hears the status line of a compile for other types than those
    compiled (:data:`COMPILING_VARIANT`)."""
    period = setup.controller.control_period
    simulate(setup, tracking(duration=3 * period, period=period), noise=False, progress=_status_only(progress))


def _status_only(progress: Progress | None) -> Progress:
    """``progress``'s status lines without its phases (the three periods of a compile are not a
    phase of the job)."""
    if progress is None:
        return SILENT
    parent = progress

    class StatusOnly(Progress):
        def status(self, message: str) -> None:
            parent.status(message)

    return StatusOnly()


def replace_substeps(setup: Setup, substeps: int) -> Setup:
    return dataclasses.replace(setup, simulation=dataclasses.replace(setup.simulation, substeps=substeps))

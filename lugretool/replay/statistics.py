"""One law over prepared inputs: the estimates, window and per-mode statistics, drift diagnostics."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lugretool.control import OBSERVER_STATE_SIZE, Mode, controller_vector, initial_observer_state
from lugretool.errors import LogError
from lugretool.params import Controller
from lugretool.replay.inputs import ReplayInputs, measured_friction
from lugretool.replay.kernel import ESTIMATES, OUTPUTS, controller_for_law, replay_kernel
from lugretool.replay.schedule import MIN_ADAPTIVE_WINDOWS, MODE_NAMES, mode_runs, phase_windows, statistics_window
from lugretool.results import ResultMethods


@dataclass
class ReplayResult(ResultMethods):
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

    def summary(self) -> str:
        """The law, the final estimates and which of them drift monotonically."""
        finals = ", ".join(f"{n} {d['final']:.5g}" for n, d in self.drift.items())
        drifting = [n for n, d in self.drift.items() if d["monotonic_drift"]]
        return f"{self.inputs.source} [{self.law}]: final {finals}; monotonic drift: {', '.join(drifting) or 'none'}"

    @property
    def friction_rms_gap_adaptive(self) -> float | None:
        """rms(friction_hat - measured) over the adaptive phase [N]; None when the log has no
        measured friction or never adapts."""
        entry = self.by_mode.get(MODE_NAMES[Mode.ADAPTIVE])
        return None if entry is None else entry["friction_rms_gap"]

    @property
    def friction_rms_gap_missing(self) -> str | None:
        """Why :attr:`friction_rms_gap_adaptive` is None (None when it is not)."""
        if self.friction_rms_gap_adaptive is not None:
            return None
        if self.measured_friction is None:
            return (
                "the log has neither force nor pressure_1 and pressure_2, so no measured friction "
                "(force - M a, or A (p1 - p2) - M a) to compare with"
            )
        return "the run never reaches the adaptive phase"

    def to_pandas(self) -> Any:
        import pandas as pd

        data = dict(self.estimates)
        if self.measured_friction is not None:
            data["measured_friction"] = self.measured_friction
        data["mode"] = self.inputs.modes.astype(float)
        return pd.DataFrame(data, index=pd.Index(self.time, name="time"))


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


def drift_diagnostics(
    time: Any, values: np.ndarray, modes: np.ndarray, lower: float, upper: float, window: float
) -> dict:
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


def replay_inputs(
    inputs: ReplayInputs, law: str | None = None, window: float = 15.0, **law_options: Any
) -> ReplayResult:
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
    return replay_result(inputs, controller, out, window)


def replay_result(inputs: ReplayInputs, controller: Controller, out: np.ndarray, window: float = 15.0) -> ReplayResult:
    """The result of the replay kernel's ``out`` (n, 5) over ``inputs`` with ``controller`` (its
    law already chosen): window and per-mode statistics and drift diagnostics, as
    :func:`replay_inputs` gives them. Raises ``LogError`` when the observer diverged."""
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

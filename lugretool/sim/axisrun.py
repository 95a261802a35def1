"""``simulate`` on a force-driven plant: its position controller tracking a reference, written
as a bench log and ``metrics.json`` (:func:`simulate_axis_run`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from lugretool.params.axis import ForcePlant, PositionController
from lugretool.sim.axisloop import DEFAULT_AXIS_SUBSTEPS, AxisLoopResult, simulate_axis_loop

#: simulated seconds of a force-driven run when none is given [s]
DEFAULT_AXIS_DURATION = 30.0


def axis_metrics(run: AxisLoopResult, description: str, controller: PositionController) -> dict[str, Any]:
    """RMS and peak tracking error [m], peak command [V] and force [N], and the saturated share."""
    error = run.position - run.position_ref
    saturated = np.abs(run.command) >= controller.command_limit
    return {
        "reference": description,
        "samples": int(run.time.size),
        "duration": float(run.time[-1]),
        "rms_error": float(np.sqrt(np.mean(error**2))),
        "peak_error": float(np.max(np.abs(error))),
        "peak_command": float(np.max(np.abs(run.command))),
        "peak_force": float(np.max(np.abs(run.force))),
        "saturated_fraction": float(np.mean(saturated)),
    }


def simulate_axis_run(
    plant: ForcePlant,
    controller: PositionController,
    out: Path,
    *,
    trajectory: str = "sine",
    duration: float | None = None,
    trajectory_file: Path | None = None,
    log_format: str = "mcap",
    substeps: int = DEFAULT_AXIS_SUBSTEPS,
    labels: tuple[str, str] = ("", ""),
) -> tuple[list[Path], dict[str, Any], AxisLoopResult]:
    """Run the force-driven loop on a tracking reference and write ``<out>/log.<format>`` and
    ``<out>/metrics.json``; returns the files, the metrics and the run.

    The reference is one of :func:`lugretool.sim.scenarios.tracking`'s (``sine``, ``step``,
    ``csv``), ``duration`` [s] long (default :data:`DEFAULT_AXIS_DURATION`, a csv file's own);
    the axis starts at rest on it. ``labels`` are where the plant and the controller came from,
    stored in the log's run table.
    """
    from lugretool._io import write_json
    from lugretool.logs import write_log
    from lugretool.sim.protocol import LOG_FORMATS, log_path
    from lugretool.sim.scenarios import csv_duration, tracking

    period = controller.control_period
    if duration is None:
        csv = trajectory == "csv" and trajectory_file is not None
        duration = csv_duration(Path(str(trajectory_file)), period) if csv else DEFAULT_AXIS_DURATION
    scenario = tracking(duration, period, trajectory, trajectory_file)
    reference = scenario.references[:, 0]
    run = simulate_axis_loop(plant, controller, reference, substeps=substeps, start=float(reference[0]))
    columns = {
        "time": run.time,
        "position": run.position,
        "velocity": run.velocity,
        "acceleration": run.acceleration,
        "position_ref": run.position_ref,
        "force": run.force,
    }
    description = f"force-driven axis ({labels[0] or 'plant'}), position controller ({labels[1] or 'controller'}), "
    description += scenario.description
    parameters = {"run": {"scenario": "tracking", "description": description, "noise": False}}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _, encoding, float_type = LOG_FORMATS[log_format]
    mcap = log_format.startswith("mcap")
    path = write_log(
        columns,
        log_path(out, log_format),
        parameters,
        message_encoding=(encoding or "cdr") if mcap else "cdr",
        float_type=float_type if mcap else "float64",
    )
    metrics = axis_metrics(run, scenario.description, controller)
    if not all(math.isfinite(v) for v in metrics.values() if isinstance(v, float)):  # pragma: no cover
        raise ValueError("the force-driven run diverged")
    files = [path, write_json(metrics, out / "metrics.json")]
    return files, metrics, run

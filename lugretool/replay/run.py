"""Replay of several logs with several laws: the results and their overview.

The outputs (per log a report, ``replay.json`` and the results MCAP; with several logs an
overview) are written from the outcome by :func:`lugretool.report.replayreport.write_replay_report`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lugretool.control import Mode
from lugretool.errors import LugretoolError, UsageError
from lugretool.executor import SERIAL, executor
from lugretool.params import ADAPTATION_LAWS, Controller, Setup
from lugretool.progress import SILENT, Progress
from lugretool.replay.inputs import prepare_inputs
from lugretool.replay.kernel import ESTIMATES
from lugretool.replay.schedule import MODE_NAMES
from lugretool.replay.statistics import ReplayResult, replay_inputs
from lugretool.results import ResultMethods


@dataclass
class ReplayOutcome(ResultMethods):
    """What :func:`replay_logs` found: the result of each log and law, and one overview row each."""

    results: dict[str, dict[str, ReplayResult]]  # log path -> law -> result
    overview: list[dict]
    #: the files written for it (:func:`lugretool.report.replayreport.write_replay_report`)
    files: list[Path]
    #: what the reader found suspicious in each log (:attr:`lugretool.logs.BenchLog.notices`),
    #: once per log, in the order of the logs
    notices: list = field(default_factory=list)
    #: the logs replayed, in the order given (a log given twice is here twice)
    paths: list[Path] = field(default_factory=list)

    def summary(self) -> str:
        """One line per log and law: the final estimates and which drift monotonically."""
        lines = []
        for row in self.overview:
            drifting = [n for n in ESTIMATES if row[f"{n}_monotonic"]]
            lines.append(
                f"{row['log']} [{row['law']}]: final sigma0_hat {row['sigma0_hat_final']:.5g} N/m, "
                f"sigma1_hat {row['sigma1_hat_final']:.5g} N s/m, sigma2_hat "
                f"{row['sigma2_hat_final']:.5g} N s/m; monotonic drift: {', '.join(drifting) or 'none'}"
            )
        return "\n".join(lines)

    def to_pandas(self) -> Any:
        """The overview: one row per log and law."""
        import pandas as pd

        return pd.DataFrame(self.overview)


def _replay_law(args: Any) -> tuple[ReplayResult, tuple]:
    """Read one log and replay it with one law (one task of :func:`replay_logs`); returns the
    result and the log's notices."""
    (path, mapping, setup, controller_override, law, law_options, window, use_log, schedule, ignore_crc) = args
    from lugretool.logs import read_log

    log = read_log(path, mapping, required=("position", "position_ref"), ignore_crc=ignore_crc)
    try:
        inputs = prepare_inputs(log, setup, use_log, controller_override, schedule)
        return replay_inputs(inputs, law, window, **law_options), log.notices
    except LugretoolError as err:
        err.notices = log.notices  # they may explain it
        raise


def replay_logs(
    logs: Sequence[str | Path],
    setup: Setup,
    *,
    laws: Sequence[str] | None = None,
    controller: str | Path | Controller | None = None,
    mapping: Any = None,
    window: float = 15.0,
    use_log_parameters: bool = True,
    schedule: tuple[float | None, float | None] | None = None,
    leakage_rate: float | None = None,
    deadzone_width: float | None = None,
    upper_bounds: tuple[float, float, float] | None = None,
    scheduler: str = SERIAL,
    workers: int | None = None,
    ignore_crc: bool = False,
    progress: Progress | None = None,
) -> ReplayOutcome:
    """Replay each log with each law; return the results and an overview row per log and law.

    Each log with each law is one task on ``scheduler``. The results are the same on every
    scheduler. Nothing is written: :func:`lugretool.report.replayreport.write_replay_report`
    writes the reports.

    Parameters
    ----------
    logs : sequence of paths
        Recorded logs (MCAP, CSV, Parquet) with ``position`` and ``position_ref``.
    setup : Setup
        Parameters for what a log does not carry (and, with ``use_log_parameters`` False, for
        everything).
    laws : sequence of str, optional
        Adaptation laws to replay each log with (:data:`lugretool.params.ADAPTATION_LAWS`;
        default: the controller's own).
    controller : path or Controller, optional
        A controller parameter file, or a :class:`~lugretool.params.Controller`, that replaces
        the controller the logs carry.
    mapping : optional
        Channel mapping for :func:`lugretool.logs.read_log`.
    window : float
        Window of the statistics (shrunk on a short log). [s]
    use_log_parameters : bool
        Use the parameters a log carries.
    schedule : (float or None, float or None), optional
        Compensation and adaptation start [s] of a log without a ``mode`` channel.
    leakage_rate : float, optional
        Rate of the leakage law. [1/s]
    deadzone_width : float, optional
        Width of the deadzone law on ``|s|``. [m/s]
    upper_bounds : (float, float, float), optional
        Upper bounds of sigma0_hat [N/m], sigma1_hat and sigma2_hat [N s/m] (projection law).
    scheduler : str
        ``serial`` (the default, in this process), ``local`` (a Dask cluster of ``workers``
        threads here) or ``tcp://HOST:PORT`` (see :func:`lugretool.executor.executor`; a single
        task always runs in this process).
    workers : int, optional
        Worker threads of the local cluster (default: the cores).
    ignore_crc : bool
        Read MCAP logs past CRC mismatches and damaged records (:func:`lugretool.logs.read_log`).
    progress : Progress, optional
        Told the phase "replaying" of one unit per log and law, advanced as each ends (:mod:`lugretool.progress`).
    """
    paths = [Path(p) for p in logs]
    law_options = {
        k: v
        for k, v in (("leakage_rate", leakage_rate), ("deadzone_width", deadzone_width), ("upper_bounds", upper_bounds))
        if v is not None
    }
    if isinstance(controller, str | Path):
        from lugretool.params import load_setup

        controller = load_setup(controller, base=setup).controller
    if not paths:
        raise UsageError("give at least one log to replay")
    law_list = list(laws) if laws else [None]
    for law in law_list:
        if law is not None and law not in ADAPTATION_LAWS:
            raise UsageError(f"unknown adaptation law {law!r}; expected one of {', '.join(ADAPTATION_LAWS)}")
    if window <= 0:
        raise UsageError(f"window {window:g} s must be > 0")
    tasks, names = [], []
    for path in paths:
        for law in law_list:
            tasks.append(
                (
                    path,
                    mapping,
                    setup,
                    controller,
                    law,
                    law_options,
                    window,
                    use_log_parameters,
                    schedule,
                    ignore_crc,
                )
            )
            names.append(str(path))  # an error about the log names it, whichever law ran
    # a local cluster of threads: it starts at once, where worker processes take seconds
    with executor(scheduler, workers, tasks=len(tasks), threads=True) as ex:
        with (progress or SILENT).phase("replaying", len(tasks), "runs") as advance:
            outputs = ex.map(_replay_law, tasks, names=names, keep_errors=True, progress=advance)
    results: dict[str, dict[str, ReplayResult]] = {}
    notices: list = []
    for index, path in enumerate(paths):
        of_log = outputs[index * len(law_list) : (index + 1) * len(law_list)]
        per_law = {result.law: result for result, _ in of_log}
        notices.extend(of_log[0][1])  # each law read the same log
        source = str(path)
        # the same file given twice still gets two entries
        label = source if source not in results else f"{source}#{index + 1}"
        results[label] = per_law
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
            row["friction_rms_gap_missing"] = result.friction_rms_gap_missing
            row["adaptive_samples"] = result.by_mode.get(MODE_NAMES[Mode.ADAPTIVE], {}).get("samples", 0)
            overview.append(row)
    return ReplayOutcome(results, overview, [], notices, paths)

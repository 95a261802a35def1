"""``lugretool monitor``: a recording in progress through the adaptive observer, from the
command's option values."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

from lugretool.commands._paths import output_directory, output_file, writing
from lugretool.commands.replay import observer_options, schedule_error
from lugretool.errors import UsageError
from lugretool.monitor.rules import load_rules
from lugretool.monitor.run import SILENT, MonitorOutcome, MonitorView, monitor_log
from lugretool.replay import ScheduleError
from lugretool.report.replayreport import output_files, write_monitor_report

#: exit status of a monitor after which an alarm fired
ALARM_EXIT = 1
#: exit status after Ctrl-C (the outputs of what was read are written)
INTERRUPTED_EXIT = 130


def _never() -> bool:
    return False


def monitor_command(
    log: Path,
    out: str | Path = "monitor-out",
    *,
    rules_file: Path | None = None,
    alarms_file: Path | None = None,
    idle: float | None = None,
    preset_name: str = "sobczyk2016",
    plant_file: Path | None = None,
    controller_file: Path | None = None,
    law: str | None = None,
    compare: str | None = None,
    leakage_rate: float | None = None,
    deadzone_width: float | None = None,
    upper_bounds: str | None = None,
    window: float = 15.0,
    mapping: Sequence[str] = (),
    units: Sequence[str] = (),
    mapping_file: Path | None = None,
    use_log_parameters: bool = True,
    compensation_start: float | None = None,
    adaptation_start: float | None = None,
    ignore_crc: bool = False,
    figures: str = "none",
    view: MonitorView = SILENT,
    stop: Callable[[], bool] = _never,
) -> MonitorOutcome:
    """Everything ``lugretool monitor`` does, from its option values (those it shares with
    ``lugretool replay`` mean what they mean there); the outputs are written under ``out``
    when the recording ends. ``stop`` is asked between polls (the first Ctrl-C).
    ``figures`` (none, png, svg) adds static figures to the report, as replay's."""
    from lugretool.report.reportpage import check_figures

    check_figures(figures)
    o = observer_options(
        preset_name,
        plant_file,
        controller_file,
        law,
        compare,
        leakage_rate,
        deadzone_width,
        upper_bounds,
        window,
        mapping,
        units,
        mapping_file,
        compensation_start,
        adaptation_start,
    )
    if idle is not None and not (math.isfinite(idle) and idle > 0):
        raise UsageError(f"--idle {idle:g} s must be a finite number > 0")
    rules = load_rules(rules_file) if rules_file is not None else []
    out = output_directory(out, "--out")
    if alarms_file is not None:
        output_file(alarms_file, "--alarms")
    recording = Path(log).absolute()
    for option, path in (("--out", Path(out)), ("--alarms", alarms_file)):
        if path is not None and recording in path.absolute().parents:
            # a rosbag2 directory may not exist yet: an output inside it would become part of it
            raise UsageError(f"{option} {path} lies inside the recording {log}; choose another output")
    inputs = [log, plant_file, controller_file, rules_file, mapping_file]
    with writing(inputs, [*output_files([log], out, o.laws or [None]), alarms_file]):
        try:
            outcome = monitor_log(
                log,
                o.setup,
                laws=o.laws,
                controller=o.controller,
                mapping=o.mapping,
                window=window,
                use_log_parameters=use_log_parameters,
                schedule=o.schedule,
                leakage_rate=leakage_rate,
                deadzone_width=deadzone_width,
                upper_bounds=o.upper_bounds,
                ignore_crc=ignore_crc,
                rules=rules,
                alarms=alarms_file,
                idle=idle,
                view=view,
                stop=stop,
            )
        except ScheduleError as err:
            raise schedule_error(err, "recording") from None
        view.phase(f"writing the outputs under {out}")
        write_monitor_report(outcome, out, figures)
        return outcome


def summary_lines(outcome: MonitorOutcome, log: Path) -> list[str]:
    """What the command prints at the end: the recording's state, the final estimates, the
    alarms, the notes."""
    lines = [outcome.recording]
    for r in outcome.results.values():
        drifting = [n for n in ("sigma0_hat", "sigma1_hat", "sigma2_hat") if r.drift[n]["monotonic_drift"]]
        lines.append(
            f"{log} [{r.law}]: final sigma0_hat {r.drift['sigma0_hat']['final']:.5g} N/m, sigma1_hat "
            f"{r.drift['sigma1_hat']['final']:.5g} N s/m, sigma2_hat {r.drift['sigma2_hat']['final']:.5g} N s/m; "
            f"monotonic drift: {', '.join(drifting) or 'none'}"
        )
        if r.friction_rms_gap_adaptive is not None:
            lines.append(f"  rms(friction_hat - measured) over the adaptive phase: {r.friction_rms_gap_adaptive:.4g} N")
    count = len(outcome.alarms)
    lines.append(f"{count} alarm{'' if count == 1 else 's'} fired" if count else "no alarm fired")
    if not outcome.live:
        lines.append("note: the observer ran again over the whole recording at the end (see the notes)")
    notes = [note for r in outcome.results.values() for note in r.inputs.notes + r.notes]
    for note in dict.fromkeys(notes):
        lines.append(f"note: {note}")
    if outcome.interrupted:
        lines.append("interrupted: the outputs cover every message read before Ctrl-C")
    return lines


def exit_code(outcome: MonitorOutcome) -> int:
    """130 after Ctrl-C, 1 when an alarm fired, else 0."""
    if outcome.interrupted:
        return INTERRUPTED_EXIT
    return ALARM_EXIT if outcome.alarms else 0

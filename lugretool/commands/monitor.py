"""``lugretool monitor``: a recording in progress through the adaptive observer, from the
command's option values."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

from lugretool.commands._paths import output_directory, output_file, writing
from lugretool.errors import LogError, UsageError
from lugretool.logs import mapping_from_options
from lugretool.monitor.rules import load_rules
from lugretool.monitor.run import SILENT, MonitorOutcome, MonitorView, monitor_log
from lugretool.params import load_setup, preset
from lugretool.replay import ScheduleError
from lugretool.report.replayreport import output_files, write_monitor_report

#: exit status of a monitor after which an alarm fired
ALARM_EXIT = 1
#: exit status after Ctrl-C (the outputs of what was read are written)
INTERRUPTED_EXIT = 130


def _nonnegative(value: float | None, option: str, unit: str) -> None:
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise UsageError(f"{option} {value:g} {unit} must be a finite number >= 0")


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
    setup = preset(preset_name)
    if plant_file is not None:
        setup = load_setup(plant_file, base=setup)
    override = load_setup(controller_file, base=setup).controller if controller_file else None
    if law is not None and compare is not None:
        raise UsageError("give either --law or --compare, not both")
    laws = [part.strip() for part in compare.split(",") if part.strip()] if compare else ([law] if law else None)
    bounds = None
    if upper_bounds is not None:
        try:
            bounds = tuple(float(part) for part in upper_bounds.split(","))
        except ValueError:
            raise UsageError(f"--upper-bounds {upper_bounds!r} must be three numbers") from None
        if len(bounds) != 3 or any(math.isnan(b) for b in bounds):
            raise UsageError(f"--upper-bounds {upper_bounds!r} must be three numbers")
    _nonnegative(leakage_rate, "--leakage-rate", "1/s")
    _nonnegative(deadzone_width, "--deadzone-width", "m/s")
    _nonnegative(compensation_start, "--compensation-start", "s")
    _nonnegative(adaptation_start, "--adaptation-start", "s")
    if compensation_start is not None and adaptation_start is not None and compensation_start > adaptation_start:
        raise UsageError(
            f"the schedule needs --compensation-start ({compensation_start:g} s) <= "
            f"--adaptation-start ({adaptation_start:g} s)"
        )
    schedule = None
    if compensation_start is not None or adaptation_start is not None:
        schedule = (compensation_start, adaptation_start)
    if not (math.isfinite(window) and window > 0):
        raise UsageError(f"--window {window:g} s must be > 0")
    if idle is not None and not (math.isfinite(idle) and idle > 0):
        raise UsageError(f"--idle {idle:g} s must be a finite number > 0")
    mapping_spec = mapping_from_options(mapping, units, mapping_file)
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
    with writing(inputs, [*output_files([log], out, laws or [None]), alarms_file]):
        try:
            outcome = monitor_log(
                log,
                setup,
                laws=laws,
                controller=override,
                mapping=mapping_spec,
                window=window,
                use_log_parameters=use_log_parameters,
                schedule=schedule,
                leakage_rate=leakage_rate,
                deadzone_width=deadzone_width,
                upper_bounds=(bounds[0], bounds[1], bounds[2]) if bounds is not None else None,
                ignore_crc=ignore_crc,
                rules=rules,
                alarms=alarms_file,
                idle=idle,
                view=view,
                stop=stop,
            )
        except ScheduleError as err:
            error = LogError(
                f"{err.source}: the recording spans {err.duration:.4g} s and ends before adaptation starts at "
                f"{err.adaptation_start:g} s, so it would never adapt (it has no mode channel); give the schedule "
                "of the run with --compensation-start and --adaptation-start [s]"
            )
            error.notices = err.notices
            raise error from None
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

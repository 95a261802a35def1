"""``lugretool replay``: recorded logs through the adaptive observer, from the command's option values."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from lugretool.errors import UsageError
from lugretool.logs import mapping_from_options
from lugretool.params import load_setup, preset
from lugretool.replay import ReplayOutcome, replay_logs

#: what :func:`replay_command` returns
ReplaySummary = ReplayOutcome


def replay_command(
    logs: Sequence[Path],
    out: Path,
    preset_name: str = "sobczyk2016",
    plant_file: Path | None = None,
    controller_file: Path | None = None,
    law: str | None = None,
    compare: str | None = None,
    leakage_rate: float | None = None,
    deadzone_width: float | None = None,
    upper_bounds: str | None = None,
    window: float = 15.0,
    mapping=(),
    units=(),
    jobs: int = 1,
    use_log_parameters: bool = True,
    compensation_start: float | None = None,
    adaptation_start: float | None = None,
) -> ReplaySummary:
    """Everything ``lugretool replay`` does, from its option values.

    ``compare`` is comma-separated law names, ``upper_bounds`` three comma-separated numbers,
    ``mapping`` and ``units`` the ``name=channel`` and ``name=unit`` strings of the command.
    """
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
        if len(bounds) != 3:
            raise UsageError(f"--upper-bounds {upper_bounds!r} must be three numbers")
    mapping_spec = mapping_from_options(mapping, units)
    options = {"leakage_rate": leakage_rate, "deadzone_width": deadzone_width, "upper_bounds": bounds}
    schedule = None
    if compensation_start is not None or adaptation_start is not None:
        if compensation_start is None or adaptation_start is None:
            raise UsageError("give both --compensation-start and --adaptation-start")
        if not 0.0 <= compensation_start <= adaptation_start:
            raise UsageError(
                f"the schedule needs 0 <= --compensation-start "
                f"({compensation_start:g} s) <= --adaptation-start "
                f"({adaptation_start:g} s)"
            )
        schedule = (compensation_start, adaptation_start)
    if jobs < 1:
        raise UsageError(f"--jobs {jobs} must be >= 1")
    if window <= 0:
        raise UsageError(f"--window {window:g} s must be > 0")
    return replay_logs(
        [Path(p) for p in logs],
        out,
        setup,
        laws,
        override,
        mapping_spec,
        window,
        jobs,
        use_log_parameters,
        schedule,
        **{k: v for k, v in options.items() if v is not None},
    )

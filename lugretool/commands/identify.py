"""``lugretool identify friction``, ``valve``, ``dynamic`` and ``greybox``: option checks that
name the command line flags, then one library call each
(:func:`lugretool.identify.friction.identify_friction`,
:func:`lugretool.identify.valve.identify_valve`, :func:`lugretool.identify.dynamic.identify_dynamic`,
:func:`lugretool.identify.greybox.identify_greybox`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from lugretool.commands._scheduler import scheduler_options
from lugretool.errors import IdentificationError, UsageError


def _positive(flag: str, value: float | None, unit: str) -> None:
    if value is not None and not (value > 0 and math.isfinite(value)):
        raise UsageError(f"{flag} {value:g} {unit} must be a positive number")


def _guarded(call, report_files, logs, mapping, *args, **options):
    """Run ``call(logs, *args, mapping, **options)`` with its outputs checked: ``--out`` is a
    writable file and ``--report`` a directory, and neither ``--out`` nor any file
    ``report_files(report)`` lists is a log (or its sidecar), the mapping file or the
    ``--plant`` or ``--controller`` file; while it runs, no atomic write may replace one of those
    inputs.

    ``--out`` may name the ``--plant`` file: identification reads the base plant completely
    before it writes, and the documented workflow updates one plant file step by step.
    """
    from lugretool.commands._paths import output_directory, output_file, refuse_inputs_as_outputs, writing

    out, report = options.get("out"), options.get("report")
    if out is not None:
        options["out"] = output_file(out, "--out")
    if report is not None:
        options["report"] = output_directory(report, "--report")
    inputs = [*logs, mapping if isinstance(mapping, str | Path) else None]
    bases = [options.get(key) for key in ("plant_file", "controller_file")]
    planned = report_files(options["report"]) if report is not None else []
    refuse_inputs_as_outputs(bases, planned)
    refuse_inputs_as_outputs([options.get("controller_file")], [options.get("out")])
    with writing(inputs, [options.get("out"), *planned]):
        return call(logs, *args, mapping, **options)


def _stated_units(call, report_files, logs, *args, **options):
    """Run ``call`` (guarded, its report's files listed by ``report_files``); a channel whose
    unit the tool will not guess gets the flag that states it.

    ``scheduler`` and ``workers`` among ``options`` are the ``--scheduler`` and ``--workers``
    values (None: a local cluster of the machine's cores), checked here.
    """
    from lugretool.identify.plantfile import UnitGuessError

    options["scheduler"], options["workers"] = scheduler_options(options.get("scheduler"), options.get("workers"))
    *middle, mapping = args
    try:
        return _guarded(call, report_files, logs, mapping, *middle, **options)
    except UnitGuessError as err:
        raise UnitGuessError(
            err.channel, err.unit, f"{err} (on the command line: --unit {err.channel}={err.unit})"
        ) from None


def friction_command(logs: list[Path], mapping, **options: Any):
    """Check the options of ``identify friction`` and run the identification.

    ``options`` are the keyword arguments of
    :func:`lugretool.identify.friction.identify_friction`. Returns its
    :class:`~lugretool.identify.friction.FrictionIdentification`.
    """
    from lugretool.identify.friction import identify_friction
    from lugretool.report.identifyreport import friction_report_files

    _positive("--mass", options.get("mass"), "kg")
    _positive("--area", options.get("area"), "m^2")
    _positive("--min-speed", options.get("min_speed"), "m/s")
    _positive("--cutoff", options.get("cutoff"), "Hz")
    _positive("--max-variation", options.get("max_variation"), "(std / |mean|)")
    if options.get("asymmetric") and options.get("offset"):
        raise UsageError(
            "--asymmetric and --offset cannot be combined: the offset is confounded with two Coulomb levels"
        )
    from lugretool.identify.friction import UndeterminedError
    from lugretool.identify.idim import NotAFrictionError

    try:
        return _stated_units(identify_friction, friction_report_files, logs, mapping, **options)
    except NotAFrictionError as err:
        raise NotAFrictionError(
            str(err).replace("try the drive force+pneumatic", "try --drive force+pneumatic")
        ) from None
    except UndeterminedError as err:
        text = str(err).replace("keep_undetermined writes", "--keep-undetermined writes")
        raise IdentificationError(text) from None


def valve_command(logs: list[Path], mapping, **options: Any):
    """Check the options of ``identify valve`` and run the identification.

    ``options`` are the keyword arguments of :func:`lugretool.identify.valve.identify_valve`.
    """
    from lugretool.identify.valve import identify_valve
    from lugretool.report.identifyreport import valve_report_files

    _positive("--cutoff", options.get("cutoff"), "Hz")
    _positive("--max-motion", options.get("max_motion"), "m")
    if options.get("min_samples") is not None and options["min_samples"] < 1:
        raise UsageError(f"--min-samples {options['min_samples']} must be at least 1")
    try:
        return _stated_units(identify_valve, valve_report_files, logs, mapping, **options)
    except IdentificationError as err:
        if "keep_undetermined writes" not in str(err):
            raise
        raise IdentificationError(str(err).replace("keep_undetermined writes", "--keep-undetermined writes")) from None


def dynamic_command(logs: list[Path], mapping, **options: Any):
    """Run ``identify dynamic``: keyword arguments of :func:`lugretool.identify.dynamic.identify_dynamic`."""
    from lugretool.identify.dynamic import identify_dynamic
    from lugretool.report.dynamicreport import dynamic_report_files

    return _stated_units(identify_dynamic, dynamic_report_files, logs, mapping, **options)


def greybox_command(logs: list[Path], fit: list[str], mapping, **options: Any):
    """Run ``identify greybox``: keyword arguments of :func:`lugretool.identify.greybox.identify_greybox`."""
    from lugretool.identify.greybox import identify_greybox
    from lugretool.report.dynamicreport import greybox_report_files

    return _stated_units(identify_greybox, greybox_report_files, logs, fit, mapping, **options)

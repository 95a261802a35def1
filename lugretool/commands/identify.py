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
from lugretool.identify.outcome import UndeterminedError


def _positive(flag: str, value: float | None, unit: str) -> None:
    if value is not None and not (value > 0 and math.isfinite(value)):
        raise UsageError(f"{flag} {value:g} {unit} must be a positive number")


def _guarded(call: Any, writer: tuple, logs: Any, mapping: Any, *args: Any, **options: Any) -> Any:
    """Run ``call(logs, *args, mapping, **options)`` with its outputs checked, then write its
    report: ``--out`` is a writable file and ``--report`` a directory, and neither ``--out`` nor
    any file of the report (``writer`` is ``(write_report, report_files, report_first)``) is a
    log (or its sidecar), the mapping file or the ``--plant`` or ``--controller`` file; while it
    runs, no atomic write may replace one of those inputs.

    ``figures`` among ``options`` (``--figures``: none, png, svg) says which static figures the
    report gets. The report is written from the result, or from the ``result`` of the
    :class:`~lugretool.errors.IdentificationError` of a fit that refuses (it shows why);
    ``report_first`` puts its files before the plant file in the result's ``files``.

    ``progress`` among ``options`` (:class:`lugretool.progress.Progress`) is told the phases
    "identifying" and "writing the report", each of unknown size.

    ``--out`` may name the ``--plant`` file: identification reads the base plant completely
    before it writes, and the documented workflow updates one plant file step by step.
    """
    from lugretool.commands._paths import output_directory, output_file, refuse_inputs_as_outputs, writing
    from lugretool.progress import SILENT
    from lugretool.report.reportpage import check_figures

    write_report, report_files, report_first = writer
    figures = check_figures(options.pop("figures", "none"))
    progress = options.pop("progress", None) or SILENT
    out, directory = options.get("out"), options.pop("report", None)
    if out is not None:
        options["out"] = output_file(out, "--out")
    if directory is not None:
        directory = output_directory(directory, "--report")
    inputs = [*logs, mapping if isinstance(mapping, str | Path) else None]
    bases = [options.get(key) for key in ("plant", "controller")]
    planned = report_files(directory) if directory is not None else []
    refuse_inputs_as_outputs(bases, planned)
    refuse_inputs_as_outputs([options.get("controller")], [options.get("out")])
    with writing(inputs, [options.get("out"), *planned]):
        try:
            with progress.phase("identifying", 0):
                result = call(logs, *args, mapping, **options)
        except IdentificationError as err:
            if directory is None or err.result is None:
                raise
            with progress.phase("writing the report", 0):
                write_report(err.result, directory, figures)
            if isinstance(err, UndeterminedError):  # its message says where the report is
                raise UndeterminedError(err.estimates, err.names, directory, result=err.result) from None
            raise
        if directory is not None:
            with progress.phase("writing the report", 0):
                files = write_report(result, directory, figures)
            result.files = [*files, *result.files] if report_first else [*result.files, *files]
        return result


def _stated_units(call: Any, writer: tuple, logs: Any, *args: Any, **options: Any) -> Any:
    """Run ``call`` (guarded, with its report ``writer`` as :func:`_guarded` takes it); a channel whose
    unit the tool will not guess gets the flag that states it.

    ``scheduler`` and ``workers`` among ``options`` are the ``--scheduler`` and ``--workers``
    values (None: a local cluster of the machine's cores), checked here.
    """
    from lugretool.identify.inputs import UnitGuessError

    options["scheduler"], options["workers"] = scheduler_options(options.get("scheduler"), options.get("workers"))
    *middle, mapping = args
    try:
        return _guarded(call, writer, logs, mapping, *middle, **options)
    except UnitGuessError as err:
        raise UnitGuessError(
            err.channel, err.unit, f"{err} (on the command line: --unit {err.channel}={err.unit})"
        ) from None


def friction_command(logs: list[Path], mapping: Any, **options: Any) -> Any:
    """Check the options of ``identify friction`` and run the identification.

    ``options`` are the keyword arguments of
    :func:`lugretool.identify.friction.identify_friction`, with the method's own options
    (``asymmetric``, ``offset``, ``loss``, ``segments``, ``min_speed``, ``max_variation``,
    ``cutoff``) as keywords of their own, made into its options dataclass here
    (:func:`lugretool.identify.options.friction_options`). Returns its
    :class:`~lugretool.identify.friction.FrictionIdentification`.
    """
    from lugretool.identify.friction import identify_friction
    from lugretool.identify.options import friction_options
    from lugretool.report.identifyreport import friction_report_files, write_friction_report

    _positive("--mass", options.get("mass"), "kg")
    _positive("--area", options.get("area"), "m^2")
    _positive("--min-speed", options.get("min_speed"), "m/s")
    _positive("--cutoff", options.get("cutoff"), "Hz")
    _positive("--max-variation", options.get("max_variation"), "(std / |mean|)")
    travel = options.get("min_travel")
    if travel is not None and not (travel >= 0 and math.isfinite(travel)):
        raise UsageError(f"--min-travel {travel!r} must be a number >= 0 (in units of Fs/sigma0)")
    if options.get("asymmetric") and options.get("offset"):
        raise UsageError(
            "--asymmetric and --offset cannot be combined: the offset is confounded with two Coulomb levels"
        )
    from lugretool.identify.idim import NotAFrictionError

    own = {
        k: options.pop(k)
        for k in ("asymmetric", "offset", "loss", "segments", "min_speed", "min_travel", "max_variation", "cutoff")
        if k in options
    }
    options["options"] = friction_options(options.get("method", "plateau"), **own)
    try:
        return _stated_units(
            identify_friction, (write_friction_report, friction_report_files, False), logs, mapping, **options
        )
    except NotAFrictionError as err:
        raise NotAFrictionError(
            str(err).replace("try the drive force+pneumatic", "try --drive force+pneumatic")
        ) from None
    except UndeterminedError as err:
        text = str(err).replace("keep_undetermined writes", "--keep-undetermined writes")
        raise IdentificationError(text) from None


def valve_command(logs: list[Path], mapping: Any, **options: Any) -> Any:
    """Check the options of ``identify valve`` and run the identification.

    ``options`` are the keyword arguments of :func:`lugretool.identify.valve.identify_valve`.
    """
    from lugretool.identify.valve import identify_valve
    from lugretool.report.valvereport import valve_report_files, write_valve_report

    _positive("--cutoff", options.get("cutoff"), "Hz")
    _positive("--max-motion", options.get("max_motion"), "m")
    if options.get("min_samples") is not None and options["min_samples"] < 1:
        raise UsageError(f"--min-samples {options['min_samples']} must be at least 1")
    try:
        return _stated_units(identify_valve, (write_valve_report, valve_report_files, False), logs, mapping, **options)
    except IdentificationError as err:
        if "keep_undetermined writes" not in str(err):
            raise
        raise IdentificationError(str(err).replace("keep_undetermined writes", "--keep-undetermined writes")) from None


def dynamic_command(logs: list[Path], mapping: Any, **options: Any) -> Any:
    """Run ``identify dynamic``: keyword arguments of :func:`lugretool.identify.dynamic.identify_dynamic`."""
    from lugretool.identify.dynamic import identify_dynamic
    from lugretool.report.dynamicreport import dynamic_report_files, write_dynamic_report

    writer = (write_dynamic_report, dynamic_report_files, True)
    return _stated_units(identify_dynamic, writer, logs, mapping, **options)


def greybox_command(logs: list[Path], fit: list[str], mapping: Any, **options: Any) -> Any:
    """Run ``identify greybox``: keyword arguments of :func:`lugretool.identify.greybox.identify_greybox`."""
    from lugretool.identify.greybox import identify_greybox
    from lugretool.report.dynamicreport import greybox_report_files, write_greybox_report

    writer = (write_greybox_report, greybox_report_files, True)
    return _stated_units(identify_greybox, writer, logs, fit, mapping, **options)

"""``lugretool identify``: friction and valve identification from bench logs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from lugretool.cli import options
from lugretool.cli.console import ConsoleProgress, announce_compile, echo, reports_errors, say, to_stdout, warn
from lugretool.cli.options import Logs, Map, MappingFile, OutFile, Preset, Report, Unit, Workers
from lugretool.cli.usage import Group, complete_drive, complete_method

identify_app = typer.Typer(
    cls=Group,
    help="Identify friction (static map, sigma0 and sigma1), valve flows and grey-box plant parameters "
    "from bench logs; write a plant parameter file "
    "for 'lugretool simulate --plant'.",
    no_args_is_help=True,
)

_Plant = Annotated[
    Path | None,
    options.plant(
        "the base: every value not identified is kept from it (before the log's own parameters and the "
        "preset); values it marks identified stay marked"
    ),
]
_KeepUndetermined = Annotated[
    bool,
    typer.Option(
        "--keep-undetermined",
        help="Write the plant file even when the data do not determine some parameters; "
        "those keep the base values (default: exit 1 naming them).",
    ),
]
_Scheduler = Annotated[str | None, options.scheduler("logs")]


def _mapping(mapping_file: str | Path | None, mapping: Any, units: Any) -> Any:
    from lugretool.logs import mapping_from_options

    return mapping_from_options(mapping, units, mapping_file)


def _print(result: Any) -> None:
    """Warnings, the summary and the files written; on stderr when the plant file went to
    standard output (``--out -``), so that it can be piped."""
    from lugretool.identify.plantfile import Note

    for message in result.warnings:
        if isinstance(message, Note):
            say(f"note: {message}")
        else:
            warn(message)
    piped = to_stdout(result.files)
    line = say if piped else echo
    text = result.summary()
    if text:
        line(text)
    for path in result.files:
        if not to_stdout([path]):
            line(f"wrote {path}")


@identify_app.command("friction")
@reports_errors
def friction(
    logs: Logs,
    out: OutFile,
    mapping: Map = None,
    units: Unit = None,
    mapping_file: MappingFile = None,
    method: Annotated[
        str,
        typer.Option(
            autocompletion=complete_method,
            help="plateau: static map from constant-velocity plateaus (the paper's); idim: inverse "
            "dynamics, linear least squares (Coulomb, viscous, offset, mass) to the published EMPS "
            "recipe, over the rows away from reversals with a pneumatic drive (--min-travel); "
            "levels: one Coulomb level per direction and log, the mean of the friction "
            "samples above and below their mean (Zillen's O-ring method; use with "
            "--drive force+pneumatic)",
        ),
    ] = "plateau",
    asymmetric: Annotated[
        bool, typer.Option("--asymmetric", help="fit the positive and negative branches separately")
    ] = False,
    offset: Annotated[bool, typer.Option("--offset", help="fit a constant force offset")] = False,
    loss: Annotated[str, typer.Option(help="linear, soft_l1 or huber (plateau fit)")] = "linear",
    segments: Annotated[
        Path | None,
        typer.Option(
            help="CSV of plateaus: start, stop (seconds since each log's start), optional log "
            "(name or index); skips the detection"
        ),
    ] = None,
    mass: Annotated[
        float | None,
        typer.Option(help="moving mass in kg (default: base setup; idim fits it when not given)"),
    ] = None,
    area: Annotated[
        float | None,
        typer.Option(help="piston area in m^2 (default: base setup)"),
    ] = None,
    drive: Annotated[
        str,
        typer.Option(
            autocompletion=complete_drive,
            help="force driving the piston: auto (force channel if mapped, else A (p1 - p2)), "
            "pneumatic, force, force+pneumatic (force + A (p1 - p2), a missing chamber at "
            "atmosphere)",
        ),
    ] = "auto",
    min_speed: Annotated[
        float | None,
        typer.Option(help="slowest plateau / idim sample in m/s (default 1e-3; idim: no limit, as published)"),
    ] = None,
    min_travel: Annotated[
        float | None,
        typer.Option(
            help="idim: use rows only from this travel after each velocity reversal, in units of "
            "Fs/sigma0, and above 2 vs, with Newey-West intervals; 0: every row, as published "
            "(default 8 with the pneumatic drive A (p1 - p2), else 0)"
        ),
    ] = None,
    max_variation: Annotated[
        float,
        typer.Option(
            help="largest velocity ripple of a plateau, std / |mean| (stick-slip plateaus above it are left out)"
        ),
    ] = 0.06,
    cutoff: Annotated[
        float | None,
        typer.Option(
            help="zero-phase filter cutoff of the derivatives in Hz (plateau 20; idim a tenth of the sample rate)"
        ),
    ] = None,
    keep_undetermined: _KeepUndetermined = False,
    plant: _Plant = None,
    preset: Preset = "sobczyk2016",
    report: Report = None,
    figures: options.Figures = "none",
    scheduler: _Scheduler = None,
    workers: Workers = None,
) -> None:
    """Identify friction (static map, inverse dynamics or Coulomb levels) and write a plant
    file. A parameter the data do not determine is not written: exit 1 naming it, why, and
    what data would determine it (--keep-undetermined keeps the base values instead)."""
    from lugretool.commands.identify import friction_command

    announce_compile("identify friction")
    result = friction_command(
        logs,
        _mapping(mapping_file, mapping, units),
        method=method,
        out=out,
        report=report,
        figures=figures,
        plant=plant,
        preset=preset,
        asymmetric=asymmetric,
        offset=offset,
        loss=loss,
        segments=segments,
        mass=mass,
        area=area,
        drive=drive,
        min_speed=min_speed,
        min_travel=min_travel,
        max_variation=max_variation,
        cutoff=cutoff,
        keep_undetermined=keep_undetermined,
        scheduler=scheduler,
        workers=workers,
        progress=ConsoleProgress(),
    )
    _print(result)


@identify_app.command("valve")
@reports_errors
def valve(
    logs: Logs,
    out: OutFile,
    mapping: Map = None,
    units: Unit = None,
    mapping_file: MappingFile = None,
    cutoff: Annotated[float, typer.Option(help="zero-phase filter cutoff for the pressure rates in Hz")] = 40.0,
    max_motion: Annotated[
        float, typer.Option(help="largest piston motion accepted in m; within it the motion term is used")
    ] = 1e-3,
    min_samples: Annotated[int, typer.Option(help="fewest usable samples per process")] = 200,
    blocked_position: Annotated[
        float | None,
        typer.Option(help="piston position in m when the log has no position channel"),
    ] = None,
    plant: _Plant = None,
    preset: Preset = "sobczyk2016",
    keep_undetermined: _KeepUndetermined = False,
    report: Report = None,
    figures: options.Figures = "none",
    scheduler: _Scheduler = None,
    workers: Workers = None,
) -> None:
    """Identify the servovalve flow cubics from blocked-piston logs and write a plant file;
    exit 1 when the data do not determine a process (its qmax interval, or the fit's R^2)."""
    from lugretool.commands.identify import valve_command

    announce_compile("identify valve")
    result = valve_command(
        logs,
        _mapping(mapping_file, mapping, units),
        out=out,
        report=report,
        figures=figures,
        plant=plant,
        preset=preset,
        cutoff=cutoff,
        max_motion=max_motion,
        min_samples=min_samples,
        blocked_position=blocked_position,
        keep_undetermined=keep_undetermined,
        scheduler=scheduler,
        workers=workers,
        progress=ConsoleProgress(),
    )
    _print(result)


@identify_app.command("dynamic")
@reports_errors
def dynamic(
    logs: Logs,
    out: OutFile,
    mapping: Map = None,
    units: Unit = None,
    mapping_file: MappingFile = None,
    drive: Annotated[
        str,
        typer.Option(
            autocompletion=complete_drive,
            help="force driving the piston: auto (force channel if mapped, else A (p1 - p2)), pneumatic, force",
        ),
    ] = "auto",
    plant: Annotated[
        Path | None, options.plant("the base (static map, mass, area); else the logs' parameters, else --preset")
    ] = None,
    preset: Preset = "sobczyk2016",
    keep_undetermined: _KeepUndetermined = False,
    report: Report = None,
    figures: options.Figures = "none",
    scheduler: _Scheduler = None,
    workers: Workers = None,
) -> None:
    """Identify the bristle stiffness sigma0 and damping sigma1 from pre-sliding logs (e.g.
    'simulate --scenario presliding'); exit 1 when the data do not determine them."""
    from lugretool.commands.identify import dynamic_command

    announce_compile("identify dynamic")
    result = dynamic_command(
        logs,
        _mapping(mapping_file, mapping, units),
        out=out,
        report=report,
        figures=figures,
        plant=plant,
        preset=preset,
        drive=drive,
        keep_undetermined=keep_undetermined,
        scheduler=scheduler,
        workers=workers,
        progress=ConsoleProgress(),
    )
    _print(result)


@identify_app.command("greybox")
@reports_errors
def greybox(
    logs: Logs,
    out: OutFile,
    fit: Annotated[
        str,
        typer.Option(
            help="plant parameters to fit, by TOML name, comma separated, e.g. sigma0,valve.fill_1.max_flow "
            "(sensors.loop_delay: profiled over whole periods)"
        ),
    ],
    mapping: Map = None,
    units: Unit = None,
    mapping_file: MappingFile = None,
    plant: Annotated[
        Path | None, options.plant("the base (start values, everything not fitted); else the logs' parameters")
    ] = None,
    controller: Annotated[
        Path | None, options.controller("the controller that ran the logs (default: the logs' own)")
    ] = None,
    preset: Preset = "sobczyk2016",
    keep_undetermined: _KeepUndetermined = False,
    report: Report = None,
    figures: options.Figures = "none",
    scheduler: _Scheduler = None,
    workers: Workers = None,
) -> None:
    """Fit plant parameters to recorded runs by predicting them from their recorded valve
    command (0.1 s segments reset to the record; sensors.loop_delay is profiled); exit 1 when
    the data do not determine a parameter."""
    from lugretool.commands.identify import greybox_command

    announce_compile("identify greybox")
    result = greybox_command(
        logs,
        [name for name in fit.split(",") if name.strip()],
        _mapping(mapping_file, mapping, units),
        out=out,
        report=report,
        figures=figures,
        plant=plant,
        controller=controller,
        preset=preset,
        keep_undetermined=keep_undetermined,
        scheduler=scheduler,
        workers=workers,
        progress=ConsoleProgress(),
    )
    _print(result)

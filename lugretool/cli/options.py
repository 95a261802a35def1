"""Every option the commands share, defined once (as pip's ``cmdoptions`` does).

An option is an ``Annotated`` alias: a command names its parameter and gives the alias as its
type, e.g. ``mapping: Map = None``. The aliases fix the option's flags, its type and its help;
where the help must say what a command does with the value (what its ``--out`` directory
holds, what its tasks are), a function builds the option from that text, for the command's
``Annotated[type, option]``. ``--out`` is a
directory for every command but ``identify``, where it is the plant file written
(:data:`OutFile`); the help says which.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from lugretool.cli import usage

# ------------------------------------------------------------------------------ logs and channels

Logs = Annotated[list[Path], typer.Argument(metavar="LOG", help="Bench logs (CSV/TSV/TXT, Parquet, MCAP).")]
Map = Annotated[
    list[str] | None,
    typer.Option(
        "--map",
        "-m",
        metavar="NAME=CHANNEL",
        help="Channel of a signal, name=channel (or name=unit), e.g. position=/joint_states.position[0] (repeatable).",
    ),
]
Unit = Annotated[
    list[str] | None,
    typer.Option(
        "--unit", metavar="NAME=UNIT", help="Unit of a channel, name=unit, e.g. pressure_1=bar_gauge (repeatable)."
    ),
]
MappingFile = Annotated[Path | None, typer.Option("--mapping", help="TOML mapping file (instead of --map/--unit).")]
IgnoreCrc = Annotated[
    bool, typer.Option("--ignore-crc", help="Read MCAP logs past CRC mismatches and damaged records.")
]

# ------------------------------------------------------------------------------ parameters

Preset = Annotated[
    str,
    typer.Option(
        "--preset",
        autocompletion=usage.complete_preset,
        help="Built-in parameter set for what the files and the logs do not give.",
    ),
]


def plant(text: str) -> Any:
    """``--plant FILE`` (``Path | None``): a plant parameter file (TOML); ``text`` says what the
    command does with it."""
    return typer.Option("--plant", help=f"Plant parameter file (TOML): {text}.")


def controller(text: str) -> Any:
    """``--controller FILE`` (``Path | None``): a controller parameter file (TOML); ``text`` says
    what it is for."""
    return typer.Option("--controller", help=f"Controller parameter file (TOML): {text}.")


# ------------------------------------------------------------------------------ the observer (replay, monitor)

Law = Annotated[
    str | None,
    typer.Option(
        "--law",
        autocompletion=usage.complete_law,
        help="Adaptation law: paper (eq. 25, estimates >= lower bounds), projection (lower and upper bounds), "
        "leakage (sigma-modification toward the nominal values at --leakage-rate), deadzone (no adaptation "
        "while |s| < --deadzone-width). Every law but paper also holds the estimates under the upper bounds.",
    ),
]
Compare = Annotated[
    str | None,
    typer.Option(
        "--compare", autocompletion=usage.complete_laws, help="Several laws side by side, e.g. paper,leakage,deadzone."
    ),
]
LeakageRate = Annotated[float | None, typer.Option("--leakage-rate", help="Leakage law rate [1/s].")]
DeadzoneWidth = Annotated[float | None, typer.Option("--deadzone-width", help="Deadzone law width on |s| [m/s].")]
UpperBounds = Annotated[
    str | None,
    typer.Option(
        "--upper-bounds",
        help="Projection law upper bounds: sigma0 [N/m], sigma1, sigma2 [N s/m], e.g. 2e4,500,200.",
    ),
]
Window = Annotated[float, typer.Option("--window", help="Window of the statistics [s].")]
IgnoreLogParameters = Annotated[
    bool, typer.Option("--ignore-log-parameters", help="Do not use the parameters a log carries.")
]
#: the schedule of a closed loop (``replay``, ``monitor``, ``validate``): replaces the log's mode channel
CompensationStart = Annotated[
    float | None,
    typer.Option(
        "--compensation-start",
        help="Schedule: compensation from this time [s]; with --adaptation-start it replaces the log's mode channel.",
    ),
]
AdaptationStart = Annotated[
    float | None, typer.Option("--adaptation-start", help="Schedule: adaptation from this time [s].")
]

# ------------------------------------------------------------------------------ outputs


def out_directory(contents: str, default: str | None = None) -> Any:
    """``--out DIR``/``-o DIR`` (``Path``): the directory a command writes ``contents`` into."""
    said = f"; default {default}" if default is not None else ""
    return typer.Option("--out", "-o", metavar="DIR", help=f"Output directory ({contents}){said}.", show_default=False)


#: ``identify``'s ``--out``: the plant file it writes
OutFile = Annotated[
    Path,
    typer.Option("--out", "-o", metavar="FILE", help="Plant parameter file to write (TOML; - for standard output)."),
]
Report = Annotated[
    Path | None,
    typer.Option(
        "--report",
        metavar="DIR",
        help="Directory for the report (interactive HTML, Markdown, JSON; static figures with --figures).",
    ),
]

Figures = Annotated[
    str,
    typer.Option(
        "--figures",
        metavar="png|svg|none",
        help="Static figures beside the report, for papers: png, svg or none. The interactive HTML "
        "report is always written; the Markdown report shows the static figures.",
    ),
]

# ------------------------------------------------------------------------------ where the tasks run


def scheduler_help(what: str, default: str | None = None) -> str:
    """The help of ``--scheduler`` for a command whose tasks are ``what`` (e.g. "logs"); ``default``
    for an option whose default typer does not show."""
    said = f"; default {default}" if default is not None else ""
    return (
        f"Scheduler for the {what}: local (a Dask cluster on this machine), serial (in this process) or "
        f"tcp://HOST:PORT (an existing Dask cluster){said}. A batch of one always runs in this process. "
        "The results are the same on each."
    )


def scheduler(what: str, default: str = "local") -> Any:
    """``--scheduler`` (``str | None``): where the command's tasks (``what``) run; None is ``default``."""
    return typer.Option("--scheduler", autocompletion=usage.complete_scheduler, help=scheduler_help(what, default))


Workers = Annotated[
    int | None,
    typer.Option(
        "--workers",
        help="Workers of the local cluster (default: the cores); at most one per task and 4 threads or "
        "2 processes per core.",
    ),
]
Jobs = Annotated[
    int | None,
    typer.Option(
        "--jobs", help="Shorthand: --jobs N is --scheduler local --workers N; --jobs 1 is --scheduler serial."
    ),
]

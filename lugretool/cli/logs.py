"""``lugretool logs``: inspect, convert and recover bench logs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from lugretool.cli.console import echo, reports_errors, warn, warn_notices
from lugretool.cli.options import IgnoreCrc, Map, MappingFile
from lugretool.cli.usage import Group

logs_app = typer.Typer(
    cls=Group, help="Inspect, convert and recover bench logs (CSV, Parquet, MCAP).", no_args_is_help=True
)


@logs_app.command("info")
@reports_errors
def info(
    file: Annotated[Path, typer.Argument(help="CSV/TSV/TXT, Parquet or MCAP log")],
    ignore_crc: IgnoreCrc = False,
) -> None:
    """Channels, encodings, message counts, rates, duration, gaps and the implied mapping."""
    from lugretool.logs import format_info, log_info

    echo(format_info(log_info(file, ignore_crc=ignore_crc)))


@logs_app.command("convert")
@reports_errors
def convert(
    src: Annotated[Path, typer.Argument(metavar="IN", help="log to read")],
    dst: Annotated[Path, typer.Argument(metavar="OUT", help="log to write; format by suffix")],
    mapping: Map = None,
    mapping_file: MappingFile = None,
    rate: Annotated[
        float | None,
        typer.Option("--rate", help="resample onto a fixed rate [Hz]"),
    ] = None,
) -> None:
    """Convert between CSV, Parquet and MCAP (mapped to canonical signals in SI)."""
    import math

    from lugretool.commands._paths import output_file, refuse_inputs_as_outputs, refuse_shared_sidecar
    from lugretool.errors import UsageError
    from lugretool.logs import convert_log

    if rate is not None and not (math.isfinite(rate) and rate > 0):
        raise UsageError(f"--rate {rate:g} Hz must be a positive number")
    output_file(dst, "OUT")
    refuse_inputs_as_outputs([src, mapping_file], [dst])
    refuse_shared_sidecar(dst)
    spec = mapping_file if mapping_file is not None else (mapping or None)
    notices: list = []
    out = convert_log(src, dst, spec, rate=rate, notices=notices)
    warn_notices(notices)
    echo(f"wrote {out}")
    from lugretool.logs.csv import params_path

    sidecar = params_path(out)
    if out.suffix.lower() in (".csv", ".tsv", ".txt") and sidecar.exists():
        echo(f"wrote {sidecar} (the log's parameters, read back with the CSV)")


@logs_app.command("recover")
@reports_errors
def recover(
    src: Annotated[Path, typer.Argument(metavar="IN", help="cut-off MCAP recording")],
    dst: Annotated[Path, typer.Argument(metavar="OUT", help="finished MCAP to write")],
    ignore_crc: IgnoreCrc = False,
) -> None:
    """Rewrite a crashed MCAP recording as a valid indexed file."""
    from lugretool.commands._paths import output_file, refuse_inputs_as_outputs
    from lugretool.logs import recover_mcap

    output_file(dst, "OUT")
    refuse_inputs_as_outputs([src], [dst])
    r = recover_mcap(src, dst, ignore_crc=ignore_crc)
    for w in r["warnings"]:
        warn(w)
    state = r["state"]
    echo(
        f"{src}: {state}; recovered {r['messages']} messages from {r['chunks']} chunks "
        f"(readable up to byte {r['end_offset']} of {r['file_size']}); wrote {dst}"
    )

"""``lugretool replay``: recorded logs through the adaptive friction observer."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from lugretool.cli import options
from lugretool.cli.console import ConsoleProgress, announce_compile, echo, reports_errors, warn_notices
from lugretool.cli.options import IgnoreCrc, Jobs, Map, MappingFile, Preset, Unit, Workers


@reports_errors
def replay(
    logs: Annotated[list[Path], typer.Argument(metavar="LOG", help="Bench logs (MCAP, CSV, Parquet) to replay.")],
    out: Annotated[str, options.out_directory("report, replay.json, results MCAP", "replay-out")] = "replay-out",
    controller: Annotated[Path | None, options.controller("overrides the log's own")] = None,
    plant: Annotated[Path | None, options.plant("area, mass and sensors for logs that carry none")] = None,
    preset: Preset = "sobczyk2016",
    law: options.Law = None,
    compare: options.Compare = None,
    leakage_rate: options.LeakageRate = None,
    deadzone_width: options.DeadzoneWidth = None,
    upper_bounds: options.UpperBounds = None,
    window: options.Window = 15.0,
    map_: Map = None,
    unit: Unit = None,
    mapping: MappingFile = None,
    jobs: Jobs = None,
    scheduler: Annotated[str | None, options.scheduler("logs (one task per log and law)")] = None,
    workers: Workers = None,
    ignore_log_parameters: options.IgnoreLogParameters = False,
    compensation_start: options.CompensationStart = None,
    adaptation_start: options.AdaptationStart = None,
    ignore_crc: IgnoreCrc = False,
    figures: options.Figures = "none",
) -> None:
    """Run recorded logs through the adaptive LuGre friction observer and report how the
    estimates sigma0_hat, sigma1_hat, sigma2_hat drift."""
    from lugretool.commands.replay import replay_command

    announce_compile("replay")
    outcome = replay_command(
        logs,
        out,
        preset_name=preset,
        plant_file=plant,
        controller_file=controller,
        law=law,
        compare=compare,
        leakage_rate=leakage_rate,
        deadzone_width=deadzone_width,
        upper_bounds=upper_bounds,
        window=window,
        mapping=map_ or [],
        units=unit or [],
        mapping_file=mapping,
        jobs=jobs,
        use_log_parameters=not ignore_log_parameters,
        compensation_start=compensation_start,
        adaptation_start=adaptation_start,
        scheduler=scheduler,
        figures=figures,
        workers=workers,
        ignore_crc=ignore_crc,
        progress=ConsoleProgress(),
    )
    warn_notices(outcome.notices)
    for row in outcome.overview:
        drifting = [n for n in ("sigma0_hat", "sigma1_hat", "sigma2_hat") if row[f"{n}_monotonic"]]
        echo(
            f"{row['log']} [{row['law']}]: final sigma0_hat {row['sigma0_hat_final']:.5g} N/m, "
            f"sigma1_hat {row['sigma1_hat_final']:.5g} N s/m, sigma2_hat "
            f"{row['sigma2_hat_final']:.5g} N s/m; monotonic drift: {', '.join(drifting) or 'none'}"
        )
        gap = row.get("friction_rms_gap_adaptive")
        if gap is not None:
            echo(f"  rms(friction_hat - measured) over the adaptive phase: {gap:.4g} N")
        else:
            echo(f"  rms(friction_hat - measured): not computed: {row['friction_rms_gap_missing']}")
    notes = [
        note
        for per_law in outcome.results.values()
        for r in per_law.values()
        for note in [*(n for n in r.inputs.notes if n.startswith("controller: ")), *r.notes]
    ]
    for note in dict.fromkeys(notes):
        echo(f"note: {note}")
    echo(f"wrote {len(outcome.files)} files under {out}")

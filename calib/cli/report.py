"""``calib report LOG -o report.pdf``: the paper's figures for a recorded run."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Annotated

import typer

from calib.cli.common import (
    LogArg,
    NoChecks,
    Quiet,
    Strict,
    Verbose,
    echo_json,
    log_command,
    save_figure,
)
from calib.cli.robot_options import resolve_for, with_robot_options
from calib.loading import load_run
from calib.report import build_report
from calib.robot_config import RobotOptions
from formats.atomic import atomic_write, output_folder
from formats.gains import read_gains

__all__ = ["report"]


@with_robot_options
def report(
    log: LogArg,
    output: Annotated[Path, typer.Option("--output", "-o", help="PDF file to write.")],
    robot: RobotOptions,
    gains: Annotated[
        Path | None, typer.Option(help="Gain file for the calibrated path (default: estimate).")
    ] = None,
    png: Annotated[
        Path | None,
        typer.Option(help="Also write each page as PNG into this folder (created if missing)."),
    ] = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object (what was written).")
    ] = False,
    no_checks: NoChecks = False,
    strict: Strict = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Write a multi-page PDF report (and PNGs) of a calibration run."""
    with log_command(log, quiet, verbose, "report") as progress:
        resolved = resolve_for(log, robot)
        description = resolved.robot
        run = load_run(log, description, progress, checks=not no_checks, strict=strict)
        built = build_report(run, description, read_gains(gains) if gains else None)
        from matplotlib.backends.backend_pdf import PdfPages  # noqa: PLC0415

        def write_pdf(tmp: Path) -> None:
            with PdfPages(tmp) as pdf:
                for _, figure in built.pages:
                    pdf.savefig(figure)

        # PNGs first, the PDF last; a failure removes the new files and created folders.
        pngs = (
            []
            if png is None
            else [png / f"{i:02d}-{n}.png" for i, (n, _) in enumerate(built.pages, 1)]
        )
        with output_folder(png) if png is not None else contextlib.nullcontext():
            new_files: list[Path] = []
            try:
                for target, (_, figure) in zip(pngs, built.pages, strict=False):
                    if not os.path.lexists(target):
                        new_files.append(target)
                    save_figure(figure, target)
                atomic_write(output, write_pdf)
            except BaseException:
                for path in new_files:
                    with contextlib.suppress(OSError):
                        path.unlink()
                raise
    if as_json:
        echo_json(
            {
                "output": str(output),
                "pages": [name for name, _ in built.pages],
                "png": [str(p) for p in pngs],
                "robot_file": str(resolved.path) if resolved.path else None,
                "geometry_source": resolved.geometry_source,
            }
        )
    elif not quiet:
        typer.echo(f"report written to {output} ({len(built.pages)} pages)")

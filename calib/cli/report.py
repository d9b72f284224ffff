"""``calib report LOG -o report.pdf``: the paper's figures for a recorded run.

``-o`` by suffix: ``.pdf`` writes one multi-page PDF; ``.png`` writes one PNG per page (a
PNG holds one image): the first page as the named file, the others beside it as
``<stem>-2.png``, ``<stem>-3.png`` ...; any other suffix is a usage error (exit 2).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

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
from formats.atomic import atomic_write, output_folder

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from calib.robot_config import RobotOptions

__all__ = ["page_files", "report"]

SUFFIXES = (".pdf", ".png")


def page_files(output: Path, count: int) -> list[Path]:
    """The PNG files of ``-o NAME.png`` for ``count`` pages: NAME.png, NAME-2.png, ..."""
    return [output] + [output.with_name(f"{output.stem}-{i}.png") for i in range(2, count + 1)]


def _check_output(output: Path) -> None:
    if output.suffix.lower() not in SUFFIXES:
        raise typer.BadParameter(
            f"{output}: unknown suffix {output.suffix or '(none)'!r}: use .pdf for the "
            "multi-page report, or .png for one PNG per page (NAME.png, NAME-2.png, ...)",
            param_hint="'-o' / '--output'",
        )


def _write_all(
    pages: tuple[tuple[str, Figure], ...], output: Path, png: Path | None
) -> list[Path]:
    """PNGs of ``--png`` first, then ``-o``; a failure removes the new files and folders."""
    from matplotlib.backends.backend_pdf import PdfPages  # noqa: PLC0415

    def write_pdf(tmp: Path) -> None:
        with PdfPages(tmp) as pdf:
            for _, figure in pages:
                pdf.savefig(figure)

    pngs: list[tuple[Path, Figure]] = []
    if png is not None:
        pngs += [(png / f"{i:02d}-{n}.png", f) for i, (n, f) in enumerate(pages, 1)]
    as_png = output.suffix.lower() == ".png"
    if as_png:
        pngs += list(zip(page_files(output, len(pages)), (f for _, f in pages), strict=True))
    new_files: list[Path] = []
    with output_folder(png) if png is not None else contextlib.nullcontext():
        try:
            for target, figure in pngs:
                if not os.path.lexists(target):
                    new_files.append(target)
                save_figure(figure, target)
            if not as_png:
                atomic_write(output, write_pdf)
        except BaseException:
            for path in new_files:
                with contextlib.suppress(OSError):
                    path.unlink()
            raise
    return page_files(output, len(pages)) if as_png else [output]


@with_robot_options
def report(
    log: LogArg,
    output: Annotated[
        Path,
        typer.Option(
            "--output",
            "-o",
            help="Report file: NAME.pdf (multi-page PDF) or NAME.png (one PNG per page: "
            "NAME.png, NAME-2.png, ...).",
        ),
    ],
    robot: RobotOptions,
    gains: Annotated[
        Path | None, typer.Option(help="Gain file for the calibrated path (default: estimate).")
    ] = None,
    png: Annotated[
        Path | None,
        typer.Option(help="Also write each page as PNG into this folder (created if missing)."),
    ] = None,
    save_results: Annotated[
        Path | None,
        typer.Option(
            "--save-results",
            metavar="DIR",
            help="Also write the report's numbers (JSON), its pages (PNG) and the "
            "dead-reckoned trajectories (TUM and CSV) into DIR.",
        ),
    ] = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object (what was written).")
    ] = False,
    no_checks: NoChecks = False,
    strict: Strict = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Write a multi-page PDF report (or one PNG per page) of a calibration run."""
    from calib.loading import load_run  # noqa: PLC0415 - lazy
    from calib.report import build_report  # noqa: PLC0415 - lazy
    from formats.gains import read_gains  # noqa: PLC0415 - lazy

    _check_output(output)
    with log_command(log, quiet, verbose, "report") as progress:
        resolved = resolve_for(log, robot)
        description = resolved.robot
        run = load_run(log, description, progress, checks=not no_checks, strict=strict)
        built = build_report(
            run,
            description,
            read_gains(gains) if gains else None,
            wheelbase_source=resolved.key_sources.get("wheelbase", "defaults"),
        )
        written = _write_all(built.pages, output, png)
        if save_results is not None:
            from calib.results_dir import report_results  # noqa: PLC0415 - lazy matplotlib

            report_results(save_results, log, built)
    if as_json:
        pngs = [png / f"{i:02d}-{n}.png" for i, (n, _) in enumerate(built.pages, 1)] if png else []
        echo_json(
            {
                "output": str(output),
                "files": [str(p) for p in written],
                "pages": [name for name, _ in built.pages],
                "png": [str(p) for p in pngs],
                "save_results": str(save_results) if save_results is not None else None,
                "robot_file": str(resolved.path) if resolved.path else None,
                "geometry_source": resolved.geometry_source,
            }
        )
    elif not quiet:
        where = f"{written[0]} .. {written[-1].name}" if len(written) > 1 else f"{output}"
        typer.echo(f"report written to {where} ({len(built.pages)} pages)")

"""``calib export GAINS``: the calibrated gains in the file the robot loads."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from calib.cli.common import Quiet, Verbose, reported_errors, reported_warnings, timed

__all__ = ["ExportFormat", "export"]


class ExportFormat(StrEnum):
    """Export formats."""

    NATIVE = "native"
    ROS2_CONTROL = "ros2-control"
    ROS1 = "ros1"
    JSON = "json"


def export(
    gains: Annotated[Path, typer.Argument(help="Gain file written by calib estimate -o.")],
    fmt: Annotated[ExportFormat, typer.Option("--format", help="Export format.")] = (
        ExportFormat.ROS2_CONTROL
    ),
    into: Annotated[
        Path | None,
        typer.Option(
            help="Update this controller YAML in place: only the two radius multipliers "
            "change; the original is kept as FILE.bak (later: FILE.<UTC time>.bak)."
        ),
    ] = None,
    controller: Annotated[
        str | None, typer.Option(help="Controller name (default: the one with wheel_radius).")
    ] = None,
    keep_left: Annotated[
        bool,
        typer.Option(help="Keep the left multiplier (1.0 in a new file), the ratio on the right."),
    ] = False,
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="Write here instead of stdout.")
    ] = None,
    force: Annotated[
        bool,
        typer.Option(
            help="Export anyway (with a warning) a gain that did not converge, multipliers "
            "outside 0.8..1.25, or into a file changed since the recording."
        ),
    ] = False,
    dry_run: Annotated[
        bool,
        typer.Option(
            help="Print a unified diff of what --into or -o would change; write nothing."
        ),
    ] = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Export the gains as diff_drive_controller parameters, JSON or our own YAML."""
    from calib.exporting import ExportJob, run_export  # noqa: PLC0415 - lazy

    with reported_errors(), reported_warnings(), timed(verbose, "export of " + str(gains)):
        done = run_export(
            ExportJob(
                gains=gains,
                fmt=fmt.value,
                into=into,
                controller=controller,
                keep_left=keep_left,
                output=output,
                force=force,
                dry_run=dry_run,
            )
        )
    target = into or output
    if done.diff is not None:
        if done.diff:
            typer.echo(done.diff, nl=False)
        elif not quiet:
            typer.echo(f"{target}: no change")
    elif done.unchanged and not quiet:
        typer.echo(f"{target} already holds these multipliers; not changed")
    elif done.backup is not None and not quiet:
        typer.echo(f"updated {done.written} (original kept as {done.backup})")
    elif done.written is not None and not quiet:
        typer.echo(f"written to {done.written}")
    elif done.text is not None:
        typer.echo(done.text, nl=False)

"""``calib inspect LOG``: what a log holds and how the importer would map it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from calib.cli.common import HeadingOpt, Quiet, Verbose, reported_errors, timed
from calib.robot_config import resolve_robot
from formats.inspect import inspect_log

__all__ = ["inspect"]


def inspect(
    log: Annotated[Path, typer.Argument(help="Log: CSV, MCAP, ROS 1 bag or ROS 2 bag.")],
    robot: Annotated[
        Path | None,
        typer.Option(help="Robot file (default: <log>.robot.yaml or robot.yaml beside the log)."),
    ] = None,
    heading: HeadingOpt = None,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Show the log's format, topics, rates, the topic mapping and warnings."""
    with reported_errors(), timed(verbose, "inspection of " + str(log)):
        description, robot_path = resolve_robot(log, robot, heading=heading)
        report = inspect_log(log, description)
    typer.echo(
        f"log: {report.path}  ({report.fmt}, {report.size_bytes / 1e6:.2f} MB, "
        f"{report.duration_s:.2f} s)"
    )
    typer.echo(f"robot: {robot_path or 'defaults (no robot file found)'}")
    typer.echo("topics:")
    for t in report.topics:
        rate = "-" if math.isnan(t.rate_hz) else f"{t.rate_hz:.1f} Hz"
        typer.echo(f"  {t.name}  [{t.msgtype}]  {t.count} messages, {rate}")
    if report.mapping:
        typer.echo("mapping:")
        for role, topic, why in report.mapping:
            typer.echo(f"  {role}: {topic}  ({why})" if why else f"  {role}: {topic}")
    if report.messages and not quiet:
        typer.echo("imported: " + ", ".join(f"{topic} {n}" for topic, n in report.messages))
    for remark in report.warnings:
        typer.echo(f"warning: {remark}")
    for note in report.notes:  # "no wheel source: ..." (exit 0), ignored topics, no CRCs
        typer.echo(note if note.startswith("no wheel source") else f"note: {note}")
    if report.error:
        typer.echo(f"calib: error: {report.error}", err=True)
        raise typer.Exit(3)

"""``calib inspect LOG``: what a log holds and how the importer would map it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from calib.cli.common import (
    LogArg,
    Quiet,
    Verbose,
    echo_json,
    reported_errors,
    robot_line,
    timed,
)
from calib.cli.robot_options import resolve_for, with_robot_options
from calib.errors import ExitCode

if TYPE_CHECKING:
    from calib.robot_config import ResolvedRobot, RobotOptions
    from formats.inspect import LogInspection
    from formats.robot import Robot

__all__ = ["inspect", "inspect_log"]


def inspect_log(path: Path, robot: Robot | None = None) -> LogInspection:
    """:func:`formats.inspect.inspect_log`, imported on first use (tests patch this name)."""
    from formats.inspect import inspect_log as inspecting  # noqa: PLC0415 - lazy

    return inspecting(path, robot)


@with_robot_options
def inspect(
    log: LogArg,
    robot: RobotOptions,
    as_json: Annotated[
        bool,
        typer.Option(
            "--json", help="Print JSON Lines: one 'topic' line per topic, then a 'summary' line."
        ),
    ] = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Show the log's format, topics, rates, the topic mapping and warnings."""
    with reported_errors(), timed(verbose, "inspection of " + str(log)):
        resolved = resolve_for(log, robot)
        report = inspect_log(log, resolved.robot)
    if as_json:
        _print_json(report, resolved)
    else:
        _print_text(report, resolved, quiet)
    if report.error:
        typer.echo(f"calib: error: {' '.join(report.error.split())}", err=True)
        raise typer.Exit(int(ExitCode.INVALID_INPUT))


def _print_json(report: LogInspection, resolved: ResolvedRobot) -> None:
    for t in report.topics:
        rate = None if math.isnan(t.rate_hz) else t.rate_hz
        echo_json(
            {"name": t.name, "msgtype": t.msgtype, "count": t.count, "rate_hz": rate},
            kind="topic",
        )
    echo_json(
        {
            "path": str(report.path),
            "format": report.fmt,
            "size_bytes": report.size_bytes,
            "duration_s": report.duration_s if math.isfinite(report.duration_s) else None,
            "robot_file": str(resolved.path) if resolved.path else None,
            "geometry_source": resolved.geometry_source,
            "mapping": [{"role": r, "topic": t, "why": w} for r, t, w in report.mapping],
            "messages": dict(report.messages),
            "warnings": [*resolved.warnings, *report.warnings],
            "notes": list(report.notes),
            "wheel_source": report.wheel_source,
            "ignored": [t.name for t in report.topics if t.ignored],
            "error": report.error or None,
        },
        kind="summary",
    )


def _print_text(report: LogInspection, resolved: ResolvedRobot, quiet: bool) -> None:
    typer.echo(
        f"log: {report.path}  ({report.fmt}, {report.size_bytes / 1e6:.2f} MB, "
        + (f"{report.duration_s:.2f} s)" if math.isfinite(report.duration_s) else "- s)")
    )
    typer.echo(robot_line(resolved.path, resolved.geometry_source))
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

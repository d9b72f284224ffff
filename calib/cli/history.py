"""``calib history --robot-id ID``: a robot's ratio over time, as a table, JSON or a plot."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from calib.cli.common import (
    Quiet,
    Verbose,
    echo_json,
    reported_errors,
    reported_warnings,
    save_figure,
    timed,
)
from calib.cli.drift import (
    DEFAULT_BOUND,
    BoundOpt,
    DbOpt,
    FalseAlarmOpt,
    MethodOpt,
    ParamsOpt,
    change_text,
)

if TYPE_CHECKING:
    from calib.fleet_drift import RobotDrift

__all__ = ["history"]


def _verdict(d: RobotDrift, index: int) -> str:
    row = d.series.rows[index]
    if row in d.outliers:
        return "outlier"
    return row.verdict


def _print_text(d: RobotDrift) -> None:
    s = d.series
    typer.echo(
        f"robot {s.robot_id}: {len(s.rows)} calibrations of method {s.method} "
        f"(params {s.params}), {len(s.usable)} converged"
    )
    typer.echo(f"{'date':<20}  {'ratio':>8}  {'95 % interval':>20}  {'verdict':<13}  reason / log")
    for i, r in enumerate(s.rows):
        ratio = f"{r.ratio:.6f}" if math.isfinite(r.ratio) else "-"
        ci = (
            f"{r.ratio_low:.6f} .. {r.ratio_high:.6f}"
            if math.isfinite(r.ratio_low) and math.isfinite(r.ratio_high)
            else "-"
        )
        where = f"{r.reason}: {r.log_path}" if r.reason else r.log_path
        typer.echo(
            f"{r.date or 'undated':<20}  {ratio:>8}  {ci:>20}  {_verdict(d, i):<13}  {where}"
        )
    base = d.baseline
    if base is not None:
        typer.echo(
            f"baseline: {base.ratio:.6f} ({base.date}, "
            f"{'set with --set-baseline' if d.baseline_source == 'set' else 'first converged'})"
        )
    typer.echo(f"change: {change_text(d)}")
    b = d.bound
    if b is not None:
        typer.echo(
            f"latest - baseline: {b.difference:+.2e} \N{PLUS-MINUS SIGN} "
            f"{1.96 * b.difference_sigma:.1e} (95 %): "
            + (f"beyond the bound {b.bound:g}" if b.beyond else f"within the bound {b.bound:g}")
        )
    for note in d.notes:
        typer.echo(f"note: {note}")


def history(
    robot_id: Annotated[str, typer.Option("--robot-id", metavar="ID", help="The robot.")],
    db: DbOpt = Path("calib.db"),
    json_out: Annotated[
        bool,
        typer.Option(
            "--json", help="JSON Lines: a calibration line per log, then a summary line."
        ),
    ] = False,
    plot: Annotated[
        Path | None,
        typer.Option(
            metavar="FILE.png",
            help="Write the plot: ratio and interval against the log's date, baseline and "
            "bound shaded, failures and the detected change marked.",
        ),
    ] = None,
    bound: BoundOpt = DEFAULT_BOUND,
    false_alarm: FalseAlarmOpt = 0.01,
    method: MethodOpt = None,
    params: ParamsOpt = None,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Show a robot's calibrations over time with their intervals (table, JSON or plot)."""
    from calib.drift import DriftConfig  # noqa: PLC0415 - lazy numpy
    from calib.fleet_drift import (  # noqa: PLC0415 - lazy numpy
        analyse,
        history_document,
        row_document,
    )
    from calib.fleet_history import robot_series  # noqa: PLC0415 - lazy
    from calib.fleet_store import open_store  # noqa: PLC0415 - lazy

    with reported_errors(), reported_warnings(), timed(verbose, f"history of {robot_id}"):
        config = DriftConfig(false_alarm=false_alarm)
        with open_store(db, "read") as conn:
            series = robot_series(conn, robot_id, method, params)
        d = analyse(series, bound, config)
        if plot is not None:
            from calib.fleet_plots import history_figure  # noqa: PLC0415 - matplotlib

            save_figure(history_figure(d, bound), plot)
    if json_out:
        for r in series.rows:
            doc = row_document(r)
            doc["outlier"] = r in d.outliers
            echo_json(doc, kind="calibration")
        echo_json(history_document(d), kind="summary")
    else:
        _print_text(d)
        if plot is not None and not quiet:
            typer.echo(f"plot written to {plot}")

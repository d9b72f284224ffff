"""``calib drift``: per robot, change detection on its ratio series and its drift bound."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from calib.cli.common import Quiet, Verbose, echo_json, reported_errors, reported_warnings, timed
from calib.errors import ExitCode

if TYPE_CHECKING:
    from calib.drift import DriftConfig
    from calib.fleet_drift import RobotDrift

DEFAULT_BOUND = 0.002
"""Default ``--bound`` (the value of :data:`calib.fleet_drift.DEFAULT_BOUND`, kept here so
that ``calib --help`` loads no numpy; a test checks the two agree)."""

__all__ = [
    "BoundOpt",
    "DbOpt",
    "FalseAlarmOpt",
    "MethodOpt",
    "ParamsOpt",
    "change_text",
    "drift",
]

DbOpt = Annotated[
    Path, typer.Option("--db", metavar="FILE", help="Results store written by calib batch.")
]


def _positive(value: float) -> float:
    if not value > 0.0:
        raise typer.BadParameter(f"{value:g} is not positive")
    return value


BoundOpt = Annotated[
    float,
    typer.Option(
        callback=_positive,
        help="Largest allowed change of the ratio from the baseline, beyond its interval.",
    ),
]
FalseAlarmOpt = Annotated[
    float,
    typer.Option(
        "--false-alarm",
        metavar="RATE",
        min=1e-4,
        max=0.2,
        help="Probability that a steady robot is reported with a change (per robot).",
    ),
]
MethodOpt = Annotated[
    str | None,
    typer.Option(
        help="Only calibrations of this method (default: auto, else the robot's latest)."
    ),
]
ParamsOpt = Annotated[
    str | None,
    typer.Option(
        metavar="JSON",
        help="Only calibrations with these parameters (default: the method's latest).",
    ),
]


def change_text(d: RobotDrift) -> str:
    """The change in words: ``trend +3.0e-03 +- 1.2e-04 over the period since DATE``."""
    c, at = d.change, d.change_row
    if c.kind == "shift" and c.shift is not None and at is not None:
        return (
            f"shift {c.shift.size:+.2e} \N{PLUS-MINUS SIGN} {c.shift.size_sigma:.1e} "
            f"from {at.date}"
        )
    if c.kind == "trend" and c.trend is not None and at is not None:
        return (
            f"trend {c.trend.total:+.2e} \N{PLUS-MINUS SIGN} {c.trend.total_sigma:.1e} "
            f"since {at.date}"
        )
    return "none" if c.n_used >= 3 else "none (too few calibrations)"


def _print_table(drifts: list[RobotDrift], bound: float, false_alarm: float) -> None:
    typer.echo(
        f"{'robot':<12} {'logs':>4} {'used':>4} {'baseline':>9} {'latest':>9} "
        f"{'difference':>11} {'excess':>9}  {'bound':<6}  change"
    )
    for d in drifts:
        b = d.bound
        base = f"{d.baseline.ratio:.6f}" if d.baseline is not None else "-"
        last = f"{d.latest.ratio:.6f}" if d.latest is not None else "-"
        diff = f"{b.difference:+.2e}" if b is not None else "-"
        excess = f"{b.excess:+.1e}" if b is not None else "-"
        state = "-" if b is None else ("BEYOND" if b.beyond else "ok")
        typer.echo(
            f"{d.series.robot_id:<12} {len(d.series.rows):>4} {d.change.n_used:>4} {base:>9} "
            f"{last:>9} {diff:>11} {excess:>9}  {state:<6}  {change_text(d)}"
        )
    for d in drifts:
        for row, z in zip(d.outliers, d.change.outlier_z, strict=True):
            typer.echo(
                f"outlier: {d.series.robot_id} {row.date} ratio {row.ratio:.6f} "
                f"({z:+.1f} sigma off the fit; not used): {row.log_path}"
            )
        for note in d.notes:
            typer.echo(f"note: {note}")
    beyond = [d.series.robot_id for d in drifts if d.beyond]
    changed = [d for d in drifts if d.change.kind != "none"]
    typer.echo(
        f"{len(drifts)} robot{'' if len(drifts) == 1 else 's'}; "
        f"{len(beyond)} beyond the bound {bound:g}"
        + (f" ({', '.join(beyond)})" if beyond else "")
        + f"; {len(changed)} with a change (false-alarm rate {false_alarm:g} per robot)"
    )


def _set_baselines(db: Path, specs: list[str], method: str | None, quiet: bool) -> None:
    from calib.fleet_history import robot_series, set_baseline  # noqa: PLC0415 - lazy
    from calib.fleet_store import open_store  # noqa: PLC0415 - lazy

    with open_store(db, "write") as conn:
        for spec in specs:
            robot_id, _, sha = spec.partition("=")
            if not robot_id:
                raise typer.BadParameter(
                    f"{spec!r}: expected ROBOT_ID or ROBOT_ID=LOG_SHA256",
                    param_hint="--set-baseline",
                )
            series = robot_series(conn, robot_id, method)
            row = set_baseline(conn, series, sha or None, time.time_ns())
            if not quiet:
                typer.echo(
                    f"calib: baseline of {robot_id} set to its calibration of {row.date} "
                    f"(ratio {row.ratio:.6f}, {row.log_path})",
                    err=True,
                )


def _analyse_all(
    db: Path, method: str | None, params: str | None, bound: float, config: DriftConfig
) -> list[RobotDrift]:
    from calib.fleet_drift import analyse  # noqa: PLC0415 - lazy numpy
    from calib.fleet_history import robot_ids, robot_series  # noqa: PLC0415 - lazy
    from calib.fleet_store import NotInStoreError, open_store  # noqa: PLC0415 - lazy

    drifts = []
    with open_store(db, "read") as conn:
        for robot_id in robot_ids(conn):
            try:
                series = robot_series(conn, robot_id, method, params)
            except NotInStoreError:
                if method is None and params is None:
                    raise
                continue  # the robot has no calibration of the method asked
            drifts.append(analyse(series, bound, config))
    if not drifts and (method is not None or params is not None):
        raise NotInStoreError(
            f"{db}: no robot has calibrations of the method and parameters asked"
        )
    return drifts


def _beyond_line(d: RobotDrift) -> str:
    b, base, last = d.bound, d.baseline, d.latest
    if b is None or base is None or last is None:  # not beyond: no bound check
        return f"calib: drift: {d.series.robot_id}: no bound check"
    return (
        f"calib: drift: {d.series.robot_id}: latest ratio {last.ratio:.6f} ({last.date}) "
        f"differs from the baseline {base.ratio:.6f} ({base.date}) by {b.difference:+.2e} "
        f"\N{PLUS-MINUS SIGN} {1.96 * b.difference_sigma:.1e}: beyond the bound {b.bound:g} "
        f"by {b.excess - b.bound:.1e}"
    )


def drift(
    bound: BoundOpt = DEFAULT_BOUND,
    db: DbOpt = Path("calib.db"),
    json_out: Annotated[
        bool,
        typer.Option("--json", help="JSON Lines: a robot line per robot, then a summary line."),
    ] = False,
    baseline: Annotated[
        list[str] | None,
        typer.Option(
            "--set-baseline",
            metavar="ROBOT_ID[=LOG_SHA256]",
            help="First make this calibration (a SHA-256 prefix of 8+ characters; default: "
            "the robot's latest converged one) its baseline; repeatable.",
        ),
    ] = None,
    false_alarm: FalseAlarmOpt = 0.01,
    method: MethodOpt = None,
    params: ParamsOpt = None,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Detect changes in each robot's ratio; exit 5 when one drifted beyond the bound."""
    from calib.drift import DriftConfig  # noqa: PLC0415 - lazy numpy
    from calib.fleet_drift import drift_document, summary_document  # noqa: PLC0415 - lazy

    with reported_errors(), reported_warnings(), timed(verbose, f"drift of {db}"):
        config = DriftConfig(false_alarm=false_alarm)
        if baseline:
            _set_baselines(db, baseline, method, quiet)
        drifts = _analyse_all(db, method, params, bound, config)
    if json_out:
        for d in drifts:
            echo_json(drift_document(d), kind="robot")
        echo_json(summary_document(drifts, bound, false_alarm), kind="summary")
    else:
        _print_table(drifts, bound, false_alarm)
    beyond = [d for d in drifts if d.beyond]
    for d in beyond:
        typer.echo(_beyond_line(d), err=True)
    if beyond:
        raise typer.Exit(int(ExitCode.DRIFT))

"""``calib validate GAINS LOG``: a calibration checked on a held-out run of the same robot."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from calib.cli.common import (
    NoChecks,
    Quiet,
    SaveResultsOpt,
    Strict,
    Verbose,
    echo_json,
    log_command,
    robot_line,
)
from calib.cli.robot_options import with_robot_options
from calib.errors import ExitCode

if TYPE_CHECKING:
    from calib.robot_config import RobotOptions
    from calib.validation import Comparison, ValidationOutcome

__all__ = ["validate"]

_NAMES = {
    "final_heading": "final heading error",
    "lateral_drift": "lateral drift",
    "final_position": "final position error",
}


@with_robot_options
def validate(
    gains: Annotated[Path, typer.Argument(help="Gain file written by calib estimate -o.")],
    log: Annotated[
        Path,
        typer.Argument(help="Held-out log of the same robot (not the one the gains came from)."),
    ],
    robot: RobotOptions,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object instead of text.")
    ] = False,
    save_results: SaveResultsOpt = None,
    no_checks: NoChecks = False,
    strict: Strict = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Dead-reckon a held-out run with nominal and calibrated parameters; compare the errors."""
    from calib.validation import ValidationJob, run_validation  # noqa: PLC0415 - lazy

    with log_command(log, quiet, verbose, "validation") as progress:
        done = run_validation(
            ValidationJob(
                gains=gains,
                log=log,
                robot=robot,
                progress=progress,
                checks=not no_checks,
                strict=strict,
                save_results=save_results,
            )
        )
    for note in done.robot_warnings:
        typer.echo(f"calib: warning: {note}", err=True)
    if as_json:
        echo_json(done.summary())
    else:
        _print_text(done)
    for note in done.warnings:
        typer.echo(f"calib: warning: {note}", err=True)
    if done.validation.worse:
        worse = next(c for c in done.validation.comparisons if c.worse)
        typer.echo(
            f"calib: worse: {log}: the calibration makes the held-out run worse "
            f"({_NAMES[worse.quantity]} x{worse.factor:.3g}, 95 % interval up to "
            f"{worse.factor_ci95[1]:.3g})",
            err=True,
        )
        raise typer.Exit(int(ExitCode.NOT_CONVERGED))


def _factor(value: float) -> str:
    return f"{value:.3g}" if math.isfinite(value) else "inf"


def _line(c: Comparison) -> str:
    return (
        f"{_NAMES[c.quantity]}: nominal {c.nominal:+.4g} {c.unit}, calibrated "
        f"{c.calibrated:+.4g} {c.unit} (sd {c.sigma:.2g} {c.unit}): improvement "
        f"x{_factor(c.factor)} (95 % interval {_factor(c.factor_ci95[0])} .. "
        f"{_factor(c.factor_ci95[1])})"
    )


def _print_text(done: ValidationOutcome) -> None:
    from formats.gains import method_name  # noqa: PLC0415 - lazy

    v, g = done.validation, done.gains
    wheelbase = f", wheelbase {v.wheelbase:.6g} m" if v.wheelbase_estimated else ""
    typer.echo(
        f"gains: {method_name(g.method)}, ratio {v.ratio:.6f}{wheelbase} (from {g.source_file})"
    )
    typer.echo(
        f"held-out log: {done.source_file}  ({v.n_measurements} {v.kind} measurements from "
        f"{v.sensor} over {v.span_m:.2f} m)"
    )
    typer.echo(robot_line(done.robot_path, done.geometry_source))
    for c in v.comparisons:
        typer.echo(_line(c))
    if v.worse:
        verdict = "the calibration makes the held-out run worse"
    elif all(c.factor_ci95[0] > 1.0 for c in v.comparisons):
        verdict = "the calibration improves the held-out run"
    else:
        verdict = "no clear improvement: the errors are within their uncertainty"
    typer.echo(f"verdict: {verdict}")

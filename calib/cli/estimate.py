"""``calib estimate LOG``: the encoder compensation gain of a recorded calibration run."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from calib.cli.common import LogArg, NoChecks, Quiet, RobotOpt, Strict, Verbose, log_command
from calib.errors import NotConvergedError
from calib.job import EstimateJob, EstimateOutcome, run_estimate
from replay.mrac import AdaptationLaw

__all__ = ["estimate"]


def _positive(value: float | None) -> float | None:
    if value is not None and not value > 0:
        raise typer.BadParameter(f"must be > 0, got {value}")
    return value


def estimate(
    log: LogArg,
    robot: RobotOpt = None,
    adaptation: Annotated[
        AdaptationLaw | None, typer.Option(help="Adaptation law (default: the robot file's).")
    ] = None,
    gamma: Annotated[
        float | None,
        typer.Option(help="Integral adaptation gain, 1/rad^2 (> 0).", callback=_positive),
    ] = None,
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="Write the gain file (YAML) here.")
    ] = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object instead of text.")
    ] = False,
    force: Annotated[
        bool, typer.Option(help="Write the gain file even when the estimate did not converge.")
    ] = False,
    no_checks: NoChecks = False,
    strict: Strict = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Estimate the encoder compensation gain by replaying the exact MRAC over the log."""
    with log_command(log, quiet, verbose, "estimate") as progress:
        job = run_estimate(
            EstimateJob(
                log=log,
                robot_file=robot,
                law=adaptation.value if adaptation is not None else None,
                gamma=gamma,
                output=output,
                force=force,
                progress=progress,
                checks=not no_checks,
                strict=strict,
            )
        )
    if as_json:
        typer.echo(json.dumps(job.summary()))
    else:
        _print_text(job)
    for note in job.read_warnings:
        typer.echo(f"calib: warning: {note}", err=True)
    for remark in job.estimate.warnings:
        typer.echo(f"calib: warning: {log}: {remark}", err=True)
    if not job.estimate.converged:
        typer.echo(f"calib: not converged: {log}: {job.estimate.reason}", err=True)
        raise typer.Exit(int(NotConvergedError.exit_code))


def _print_text(job: EstimateOutcome) -> None:
    e = job.estimate
    typer.echo(f"log: {job.source_file}  ({e.duration_s:.1f} s, {e.distance_m:.2f} m)")
    typer.echo(f"robot: {job.robot_path or 'defaults (no robot file found)'}")
    if job.messages:
        typer.echo("messages: " + ", ".join(f"{topic} {n}" for topic, n in job.messages))
    if math.isfinite(e.c_right) and math.isfinite(e.ci95[0]):
        typer.echo(
            f"encoder compensation: c_left = {e.c_left:.6f}, c_right = {e.c_right:.6f} "
            f"(95 % interval {e.ci95[0]:.6f} .. {e.ci95[1]:.6f})"
        )
        typer.echo(f"implied wheel diameter ratio d_right/d_left = {e.ratio:.6f}")
    else:
        typer.echo("encoder compensation: no estimate (the log gave no gain with an interval)")
    typer.echo(
        f"method: {e.method} (gamma {e.mrac.gamma:g}, gamma_p {e.mrac.effective_gamma_p:g}, "
        f"u1 {e.mrac.u1.value}), {e.n_steps} adaptation steps from {e.n_measurements} "
        f"orientations ({e.n_discarded} discarded)"
    )
    typer.echo(f"verdict: {'converged' if e.converged else 'NOT converged: ' + e.reason}")
    if job.written is not None:
        typer.echo(f"gain file written to {job.written}")

"""``calib estimate LOG [LOG ...]``: the encoder compensation gain of recorded calibration runs."""

from __future__ import annotations

import math
from enum import StrEnum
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
from calib.errors import NotConvergedError

if TYPE_CHECKING:
    from calib.job import EstimateJob, EstimateOutcome
    from calib.methods import MethodResult
    from calib.robot_config import RobotOptions

__all__ = ["AdaptationLaw", "Method", "estimate", "run_estimate"]


class Method(StrEnum):
    """Estimation methods of ``calib estimate``."""

    AUTO = "auto"
    MRAC = "mrac"
    LSQ = "lsq"
    ALL = "all"


class AdaptationLaw(StrEnum):
    """``--adaptation``: the values of :class:`replay.mrac.AdaptationLaw` (without numpy)."""

    INTEGRAL = "integral"
    PI = "pi"


def run_estimate(job: EstimateJob) -> EstimateOutcome:
    """:func:`calib.job.run_estimate`, imported on first use (tests patch this name)."""
    from calib.job import run_estimate as running  # noqa: PLC0415 - lazy

    return running(job)


def _positive(value: float | None) -> float | None:
    if value is not None and not value > 0:
        raise typer.BadParameter(f"must be > 0, got {value}")
    return value


@with_robot_options
def estimate(
    logs: Annotated[
        list[Path],
        typer.Argument(
            help="Log(s): CSV, MCAP, ROS 1 bag or ROS 2 bag; several logs of one robot are "
            "pooled into one estimate (--method lsq).",
            show_default=False,
        ),
    ],
    robot: RobotOptions,
    method: Annotated[
        Method,
        typer.Option(
            help="auto (mrac for a sonar wall run, else lsq; lsq for several logs), mrac (the "
            "paper's replayed MRAC), lsq (maximum likelihood from every measurement) or all "
            "(a table of every method the log supports; -o writes the recommended one)."
        ),
    ] = Method.AUTO,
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
        bool,
        typer.Option(
            "--json",
            help="Print one JSON object instead of text (--method all: JSON Lines, one "
            "'method' line per method and a 'summary' line).",
        ),
    ] = False,
    force: Annotated[
        bool, typer.Option(help="Write the gain file even when the estimate did not converge.")
    ] = False,
    save_results: SaveResultsOpt = None,
    no_checks: NoChecks = False,
    strict: Strict = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Estimate the encoder compensation gain (default: replaying the exact MRAC over the log)."""
    if len(logs) > 1 and method not in (Method.LSQ, Method.AUTO):
        raise typer.BadParameter(
            f"{len(logs)} logs: only --method lsq pools several logs into one estimate",
            param_hint="LOGS",
        )
    if method is Method.LSQ and (adaptation is not None or gamma is not None):
        raise typer.BadParameter(
            "--adaptation and --gamma set the MRAC's law; not with --method lsq",
            param_hint="--method",
        )
    from calib.job import EstimateJob  # noqa: PLC0415 - lazy

    log = logs[0]
    with log_command(log, quiet, verbose, "estimate") as progress:
        job = run_estimate(
            EstimateJob(
                log=log,
                robot=robot,
                law=adaptation.value if adaptation is not None else None,
                gamma=gamma,
                output=output,
                force=force,
                progress=progress,
                checks=not no_checks,
                strict=strict,
                method=method.value,
                more_logs=tuple(logs[1:]),
                save_results=save_results,
            )
        )
    for note in job.robot_warnings:
        typer.echo(f"calib: warning: {note}", err=True)
    if as_json and job.compared:
        for r in job.results:
            echo_json(job.method_summary(r), kind="method")
        echo_json(job.summary(), kind="summary")
    elif as_json:
        echo_json(job.summary())
    else:
        _print_text(job)
    for note in job.read_warnings:
        typer.echo(f"calib: warning: {note}", err=True)
    for r in job.results:
        for remark in r.warnings:
            typer.echo(f"calib: warning: {log}: {remark}", err=True)
    if not job.converged:
        reason = job.chosen.reason if job.chosen is not None else job.why
        typer.echo(f"calib: not converged: {log}: {reason}", err=True)
        raise typer.Exit(int(NotConvergedError.exit_code))


def _uncertainty(r: MethodResult) -> str:
    def g(value: float) -> str:
        return f"{value:.2g}" if math.isfinite(value) else "n/a"

    return (
        f"sigma {g(r.sigma)}, Cramér-Rao bound {g(r.crlb)} of this log "
        f"(sigma/CRLB {r.sigma_over_crlb:.3g})"
    )


def _method_line(r: MethodResult) -> str:
    e = r.mrac
    if e is not None:
        return (
            f"method: mrac ({e.mrac.law.value} law, gamma {e.mrac.gamma:g}, gamma_p "
            f"{e.mrac.effective_gamma_p:g}, u1 {e.mrac.u1.value}), {e.n_steps} adaptation "
            f"steps from {e.n_measurements} orientations ({e.n_discarded} discarded)"
        )
    noise = ", ".join(
        f"{name.rsplit('_', 1)[0]} {value:.2g} {name.rsplit('_', 1)[-1]}"
        for name, value in r.noise
    )
    runs = f" over {r.n_runs} runs" if r.n_runs > 1 else ""
    return (
        f"method: lsq (maximum likelihood{runs}, {', '.join(r.sensors)}), {r.n_measurements} "
        f"measurements ({r.n_outliers} outliers), noise {noise or 'n/a'}"
    )


def _print_estimate(r: MethodResult) -> None:
    if r.usable:
        typer.echo(
            f"encoder compensation: c_left = {r.c_left:.6f}, c_right = {r.c_right:.6f} "
            f"(95 % interval {r.ci95[0]:.6f} .. {r.ci95[1]:.6f})"
        )
        typer.echo(f"implied wheel diameter ratio d_right/d_left = {r.ratio:.6f}")
    else:
        typer.echo("encoder compensation: no estimate (the log gave no gain with an interval)")
    typer.echo(f"uncertainty: {_uncertainty(r)}")
    if r.wheelbase is not None:
        typer.echo(f"estimated wheelbase: {r.wheelbase:.6f} m")
    if r.scale is not None:
        typer.echo(f"estimated mean wheel diameter over the nominal: {r.scale:.6f}")
    if r.gyro_bias is not None:
        typer.echo(f"estimated gyro bias: {r.gyro_bias:.6g} rad/s")
    typer.echo(_method_line(r))
    for note in r.refused:
        typer.echo(f"refused: {note}")
    typer.echo(f"verdict: {r.verdict}")


def _print_table(job: EstimateOutcome) -> None:
    typer.echo(
        f"{'method':<7} {'ratio':>10} {'95 % interval':>23} {'sigma':>9} {'sigma/CRLB':>10}  "
        "verdict"
    )
    for r in job.results:
        ratio = f"{r.ratio:.6f}" if math.isfinite(r.ratio) else "-"
        ci = f"{r.ci95[0]:.6f} .. {r.ci95[1]:.6f}" if r.usable else "-"
        sigma = f"{r.sigma:.2g}" if math.isfinite(r.sigma) else "-"
        soc = f"{r.sigma_over_crlb:.2f}" if math.isfinite(r.sigma_over_crlb) else "-"
        typer.echo(f"{r.method:<7} {ratio:>10} {ci:>23} {sigma:>9} {soc:>10}  {r.verdict}")
    if job.results:
        typer.echo(f"Cramér-Rao bound of this log: {job.results[0].crlb:.2g}")
    if job.chosen is not None:
        typer.echo(f"recommended: {job.chosen.method} ({job.why})")
    else:
        typer.echo(f"recommended: none ({job.why})")


def _print_text(job: EstimateOutcome) -> None:
    r = job.chosen or job.results[0]
    names = ", ".join(f for f, _ in job.sources) if len(job.sources) > 1 else job.source_file
    typer.echo(f"log: {names}  ({r.duration_s:.1f} s, {r.distance_m:.2f} m)")
    typer.echo(robot_line(job.robot_path, job.geometry_source))
    if job.robot.heading.topic is not None:
        typer.echo(f"heading: {job.robot.heading.topic}")
    if job.messages:
        typer.echo("messages: " + ", ".join(f"{topic} {n}" for topic, n in job.messages))
    if job.compared:
        _print_table(job)
    else:
        _print_estimate(r)
    wheels = job.wheel_summary(r)
    multipliers = wheels.get("controller_multipliers")
    if wheels.get("wheel_source") == "odometry":
        typer.echo(
            "wheels: rebuilt from the controller's odometry; corrected multipliers "
            + (
                f"left {multipliers['left']:.6f}, right {multipliers['right']:.6f}, "
                f"separation {multipliers['separation']:g}"
                if multipliers is not None
                else "n/a"
            )
        )
    if job.written is not None:
        typer.echo(f"gain file written to {job.written}")

"""``calib plan``: how long a calibration run must be for a target ratio uncertainty."""

from __future__ import annotations

import json
import math
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from calib.cli.common import Quiet, Verbose, reported_errors, reported_warnings, timed
from calib.documents import plan_document

__all__ = ["PlanSource", "plan"]


class PlanSource(StrEnum):
    """Heading sources a run can be planned for."""

    SONAR = "sonar"
    LASER = "laser"
    IMU = "imu"
    POSE = "pose"


def _positive(value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise typer.BadParameter(f"must be a finite number > 0, got {value}")
    return value


def plan(
    robot: Annotated[Path, typer.Option(help="Robot file (nominal geometry, sensor mounting).")],
    noise: Annotated[
        float,
        typer.Option(
            help="Standard deviation of one heading measurement, rad (> 0): a sonar "
            "orientation, an IMU yaw or a pose yaw.",
            callback=_positive,
        ),
    ],
    target: Annotated[
        float,
        typer.Option(
            help="Target standard deviation of the wheel diameter ratio (> 0, e.g. 1e-4).",
            callback=_positive,
        ),
    ],
    source: Annotated[PlanSource, typer.Option(help="Heading source.")] = PlanSource.SONAR,
    lateral_noise: Annotated[
        float | None,
        typer.Option(
            help="Wall-distance noise, m: a sonar pair's (default: noise x separation / 2) "
            "or one laser scan's fit (required for a laser).",
            callback=_positive,
        ),
    ] = None,
    position_noise: Annotated[
        float | None,
        typer.Option(
            help="Pose position noise, m, when the positions are usable.", callback=_positive
        ),
    ] = None,
    rate: Annotated[
        float, typer.Option(help="Laser, IMU or pose measurement rate, Hz.", callback=_positive)
    ] = 10.0,
    wheelbase_target: Annotated[
        float | None,
        typer.Option(
            help="Target wheelbase standard deviation, m: plan the turns.", callback=_positive
        ),
    ] = None,
    speed: Annotated[float, typer.Option(help="Driving speed, m/s.", callback=_positive)] = 0.4,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object instead of text.")
    ] = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Plan a calibration run: how long (and how many turns) for a target precision."""
    from calib.plans import plan as run_plan  # noqa: PLC0415 - lazy
    from formats.robot import load_robot  # noqa: PLC0415 - lazy

    del quiet
    with reported_errors(), reported_warnings(), timed(verbose, "plan"):
        result = run_plan(
            load_robot(robot),
            noise,
            target,
            source.value,
            lateral_noise=lateral_noise,
            position_noise=position_noise,
            rate=rate,
            wheelbase_target=wheelbase_target,
            speed=speed,
        )
    if as_json:
        typer.echo(json.dumps(plan_document(result), allow_nan=False))
        return
    typer.echo(
        f"source: {result.source} ({result.kind} series), heading noise {noise:g} rad, "
        f"target ratio sigma {target:g}"
    )
    for length in result.lengths:
        typer.echo(
            f"{length.method}: a straight run of {length.length:.2f} m at {length.speed:g} m/s "
            f"(predicted ratio sigma {length.sigma:.3g})"
        )
    if result.turns is not None:
        t = result.turns
        typer.echo(
            f"wheelbase: {t.turns} turns of {math.degrees(t.angle):.0f} deg after legs of "
            f"{t.leg:g} m (predicted wheelbase sigma {t.wheelbase_sigma:.3g} m)"
        )

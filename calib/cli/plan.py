"""``calib plan``: how long a calibration run must be for a target ratio uncertainty."""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from calib.cli.common import Quiet, Verbose, reported_errors, reported_warnings, timed
from calib.errors import CalibError, ExitCode
from formats.robot import load_robot

__all__ = ["PlanSource", "plan"]


class PlanSource(StrEnum):
    """Heading sources a run can be planned for."""

    SONAR = "sonar"
    LASER = "laser"
    IMU = "imu"
    POSE = "pose"


class PlanningUnavailableError(CalibError, RuntimeError):
    """This build has no :mod:`calib.planning`."""

    exit_code = ExitCode.INTERNAL


def _positive(value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise typer.BadParameter(f"must be a finite number > 0, got {value}")
    return value


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def plan(
    robot: Annotated[Path, typer.Option(help="Robot file (nominal geometry, sensor mounting).")],
    noise: Annotated[
        float,
        typer.Option(
            help="Measurement noise of the source, one sigma (rad for headings; > 0).",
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
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object instead of text.")
    ] = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Plan a calibration run: the distance and measurements for a target ratio sigma."""
    del quiet
    with reported_errors(), reported_warnings(), timed(verbose, "plan"):
        description = load_robot(robot)
        try:
            planning = importlib.import_module("calib.planning")  # optional until it lands
        except ImportError as err:
            raise PlanningUnavailableError(
                "calib plan is not available in this build (calib.planning is missing)"
            ) from err
        result = planning.plan(description, noise, target, source.value)
    doc = _plain(result)
    if as_json:
        typer.echo(json.dumps(doc))
    elif isinstance(doc, dict):
        for key, value in doc.items():
            typer.echo(f"{key}: {value}")
    else:
        typer.echo(str(doc))

"""``calib plan``: the run a target precision needs, for each method the source allows.

One function, :func:`plan`, over :mod:`calib.planning`: for a heading source and its noise,
the shortest straight run whose ratio standard deviation reaches the target (``lsq`` from the
Cramér-Rao bound of a noise-free plan run, ``mrac`` from the replay's exact sensitivities,
sonar only), and, when a wheelbase target is given, the fewest turns that reach it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from calib.planning import LengthPlan, PlanningError, PlanNoise, TurnPlan, plan_length, plan_turns
from formats.robot import Robot

__all__ = ["SOURCES", "Plan", "plan"]

SOURCES = {"sonar": "wall", "laser": "laser", "imu": "heading", "pose": "pose"}
"""Heading sources ``calib plan`` plans for, and the series kind each gives."""


@dataclass(frozen=True)
class Plan:
    """What a calibration run needs.

    Attributes:
        source: ``sonar``, ``laser``, ``imu`` (yaw from the orientation) or ``pose``.
        kind: Series kind of the plan runs.
        noise: The noise planned with.
        target: Target standard deviation of the ratio (dimensionless).
        lengths: One straight-run plan per method the source allows (``lsq`` first).
        turns: The turns plan for the wheelbase, or None when no wheelbase target was given.
    """

    source: str
    kind: str
    noise: PlanNoise
    target: float
    lengths: tuple[LengthPlan, ...]
    turns: TurnPlan | None


def plan(
    robot: Robot,
    noise: float,
    target: float,
    source: str = "sonar",
    *,
    lateral_noise: float | None = None,
    position_noise: float | None = None,
    rate: float = 10.0,
    wheelbase_target: float | None = None,
    speed: float = 0.4,
) -> Plan:
    """Plan a calibration run.

    Args:
        robot: Nominal robot (geometry, sonar separation and filter, mounting).
        noise: Standard deviation of one heading measurement (rad): a sonar orientation
            (about ``sqrt(2) sigma_range / separation`` over the kept readings' mean), an IMU
            yaw or a pose yaw.
        target: Target standard deviation of the ratio ``d_R / d_L``.
        source: ``sonar``, ``laser``, ``imu`` or ``pose``.
        lateral_noise: Standard deviation of one wall distance (m; required for a laser: one
            scan's fit); for sonars None means what the
            heading noise implies for two sonars of equal range noise ``sigma_r`` (heading
            ``sqrt(2) sigma_r / s``, distance, the mean of the two, ``sigma_r / sqrt(2)``:
            ``noise s / 2``, ``s`` the robot file's ``sonar.separation``).
        position_noise: Of one pose coordinate (m), when the positions are usable; None: the
            pose gives its yaw only.
        rate: Measurement rate of a laser, IMU or pose source (Hz).
        wheelbase_target: Target standard deviation of the wheelbase (m), or None.
        speed: Driving speed (m/s).

    Raises:
        PlanningError: An unknown source, a non-positive noise or target, or a target out of
            reach.
    """
    if source not in SOURCES:
        raise PlanningError(f"unknown source {source!r}; plan for {', '.join(SOURCES)}")
    for name, value in (("noise", noise), ("target", target)):
        if not (math.isfinite(value) and value > 0):
            raise PlanningError(f"the {name} must be a finite number > 0, got {value}")
    kind = SOURCES[source]
    if kind == "wall" and lateral_noise is None:
        lateral_noise = 0.5 * noise * robot.sonar.separation
    if kind == "laser" and lateral_noise is None:
        raise PlanningError("a laser plan needs --lateral-noise: the per-scan wall distance sd, m")
    noises = PlanNoise(
        heading=noise,
        lateral=lateral_noise
        if lateral_noise is not None and kind in ("wall", "laser")
        else math.nan,
        position=position_noise if position_noise is not None and kind == "pose" else math.nan,
        rate=rate,
    )
    methods = ("lsq", "mrac") if kind == "wall" else ("lsq",)
    lengths = tuple(
        plan_length(robot, noises, target, method=m, kind=kind, speed=speed) for m in methods
    )
    turns = None
    if wheelbase_target is not None:
        if kind in ("wall", "laser"):
            raise PlanningError(
                "a wall run has no turns: plan the wheelbase with --source imu or pose"
            )
        turns = plan_turns(robot, noises, wheelbase_target, kind=kind, speed=speed)
    return Plan(source, kind, noises, target, lengths, turns)

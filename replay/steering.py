"""The outer wall-following loop of a steered calibration run.

A long wall run is never one straight line: a wall follower (or a person with a joystick)
steers back to parallel now and then. Every ``every`` seconds of a straight segment (counted
from the segment's start), for ``duration`` seconds, a proportional law on the sonar
heading and distance turns the robot back to parallel, aiming a little toward the starting
distance::

    theta_target = clip(side * k_distance * (distance - distance_0), +-max_angle)
    omega        = clip(-k_heading * (theta - theta_target), +-max_rate)

``theta`` is the robot's heading relative to the wall (rad, REP-103) and ``distance`` the
distance of the sonar line from the wall (m), both from the last filtered sonar measurement
carried forward to the current control step by the encoders' dead reckoning (nominal
geometry), so the law does not act on a stale reading; ``side`` is +1 for a wall on the left,
-1 on the right; ``distance_0`` is the first valid measured distance. Within a correction the
heading error decays as ``exp(-k_heading t)`` (the defaults leave 2 % of it after 2 s); the
small target angle walks the robot back to its starting distance over the following straight
stretch. The correction steers through the wheel commands (and the path gains ``c1`` that go
with them), exactly as a wall follower publishing ``cmd_vel`` would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from replay.errors import ConfigError

__all__ = ["SteeringConfig", "steering_active", "steering_rate"]


@dataclass(frozen=True)
class SteeringConfig:
    """When and how hard the wall follower corrects.

    Attributes:
        every: Time between the starts of two corrections (s); the first starts ``every``
            seconds after the segment's start.
        duration: Length of each correction (s).
        k_heading: Heading gain (1/s): turn rate per radian of heading error.
        k_distance: Target heading per metre of distance error (rad/m).
        max_angle: Largest target heading (rad).
        max_rate: Largest commanded turn rate (rad/s).
    """

    every: float
    duration: float = 2.0
    k_heading: float = 2.0
    k_distance: float = 0.1
    max_angle: float = 0.05
    max_rate: float = 0.3

    def __post_init__(self) -> None:
        """Validate the timing and gains."""
        if not (math.isfinite(self.every) and self.every > 0):
            raise ConfigError(f"steering period must be > 0 s, got {self.every}")
        if not 0 < self.duration < self.every:
            raise ConfigError(
                f"steering duration must lie in (0, every = {self.every} s), got {self.duration}"
            )
        if min(self.k_heading, self.k_distance, self.max_angle) < 0 or not self.max_rate > 0:
            raise ConfigError("steering gains and max_angle must be >= 0, max_rate > 0 rad/s")


def steering_active(config: SteeringConfig, elapsed: float) -> bool:
    """Whether a correction runs ``elapsed`` seconds after the segment's start."""
    if elapsed < config.every:
        return False
    return (elapsed % config.every) < config.duration


def steering_rate(config: SteeringConfig, theta: float, distance_error: float, side: int) -> float:
    """Commanded turn rate (rad/s, CCW positive) of the wall follower.

    Args:
        config: Gains.
        theta: Heading relative to the wall (rad).
        distance_error: Distance from the wall less the starting distance (m).
        side: +1 for a wall on the left, -1 on the right.
    """
    target = side * config.k_distance * distance_error
    target = max(-config.max_angle, min(config.max_angle, target))
    rate = -config.k_heading * (theta - target)
    return max(-config.max_rate, min(config.max_rate, rate))

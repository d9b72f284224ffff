"""The explicit test for "adaptation allowed here" (paper §5.4, assumption 1).

Adaptation only runs over intervals on which the robot is commanded straight at constant
speed. The test is a pure function of the wheel commands recorded over the interval.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replay._types import ArrayLike, BoolArray
from replay.errors import ConfigError

__all__ = ["SegmentTest", "is_adaptation_interval", "turning_samples"]


@dataclass(frozen=True)
class SegmentTest:
    """Thresholds of the straight, constant-command test.

    Attributes:
        max_turn_ratio: Largest ``|R^L - R^R| / (|R^L| + |R^R|)`` still called straight.
        max_command_variation: Largest ``(max - min) / mean`` of each wheel's command over the
            interval still called constant.
        min_command: Smallest mean wheel command (counts/s) that counts as driving.
    """

    max_turn_ratio: float = 1e-3
    max_command_variation: float = 1e-3
    min_command: float = 1.0

    def __post_init__(self) -> None:
        """Validate the thresholds."""
        if min(self.max_turn_ratio, self.max_command_variation, self.min_command) < 0:
            raise ConfigError("segment test thresholds must be >= 0")


def is_adaptation_interval(test: SegmentTest, commands: ArrayLike) -> bool:
    """Whether adaptation may run over an interval.

    Args:
        test: Thresholds.
        commands: Wheel commands sampled over the interval, shape ``(n, 2)`` (counts/s).

    Returns:
        True when every sample is straight, both wheels' commands are constant within the
        tolerance and the mean command is at least ``min_command`` forward.
    """
    r = np.asarray(commands, dtype=np.float64)
    if r.ndim != 2 or r.shape[0] == 0 or r.shape[1] != 2 or not np.all(np.isfinite(r)):
        return False
    mean = r.mean(axis=0)
    if np.any(mean < test.min_command):
        return False
    with np.errstate(invalid="ignore"):  # a standing sample (0, 0): NaN, not straight
        turn = np.abs(r[:, 0] - r[:, 1]) / (np.abs(r[:, 0]) + np.abs(r[:, 1]))
    variation = (r.max(axis=0) - r.min(axis=0)) / mean
    return bool(
        np.all(turn <= test.max_turn_ratio) and np.all(variation <= test.max_command_variation)
    )


def turning_samples(test: SegmentTest, commands: ArrayLike) -> BoolArray:
    """Which command samples turn the robot (a commanded turn, arc or steering correction).

    Args:
        test: Thresholds (``max_turn_ratio``).
        commands: Wheel commands, shape ``(n, 2)`` (counts/s).

    Returns:
        Shape ``(n,)``: ``|R^L - R^R| / (|R^L| + |R^R|)`` exceeds ``max_turn_ratio``; a
        sample with both commands 0 (standing still) or not finite does not turn.
    """
    r = np.asarray(commands, dtype=np.float64)
    total = np.abs(r[:, 0]) + np.abs(r[:, 1])
    difference = np.abs(r[:, 0] - r[:, 1])
    with np.errstate(invalid="ignore"):
        return np.asarray(
            np.isfinite(difference) & (difference > test.max_turn_ratio * total) & (total > 0),
            dtype=bool,
        )

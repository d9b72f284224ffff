"""The explicit test for "adaptation allowed here" (paper §5.4, assumption 1).

Adaptation only runs over intervals on which the robot is commanded straight at constant
speed. The test is a pure function of the wheel commands recorded over the interval.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from replay._types import ArrayLike, BoolArray
from replay.errors import ConfigError

__all__ = ["SegmentTest", "is_adaptation_interval", "straight_intervals", "turning_samples"]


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


def straight_intervals(
    test: SegmentTest, commands: ArrayLike, starts: ArrayLike, stops: ArrayLike
) -> BoolArray:
    """:func:`is_adaptation_interval` of ``commands[starts[j]:stops[j]]`` for every ``j``.

    The same tests in one pass over the samples (cumulative counts, sums and running
    extremes per interval), so the verdicts equal the per-interval function's: the means
    are the same sequential sums divided by the counts.

    Args:
        test: Thresholds.
        commands: Wheel commands, shape ``(n, 2)`` (counts/s).
        starts: First sample of each interval, shape ``(m,)``.
        stops: One past its last sample, shape ``(m,)`` (an empty interval is not straight).

    Returns:
        Shape ``(m,)``.
    """
    r = np.asarray(commands, dtype=np.float64)
    lo = np.asarray(starts, dtype=np.int64)
    hi = np.asarray(stops, dtype=np.int64)
    out = np.zeros(lo.shape, dtype=bool)
    if r.ndim != 2 or r.shape[1] != 2 or r.shape[0] == 0:
        return out
    lo, hi = np.clip(lo, 0, r.shape[0]), np.clip(hi, 0, r.shape[0])
    used = np.flatnonzero(hi > lo)
    if used.size == 0:
        return out
    with np.errstate(invalid="ignore", divide="ignore"):
        turn = np.abs(r[:, 0] - r[:, 1]) / (np.abs(r[:, 0]) + np.abs(r[:, 1]))
    finite = np.all(np.isfinite(r), axis=1)
    bad = ~finite | ~(turn <= test.max_turn_ratio)  # NaN (a standing sample): not straight
    n_bad = np.concatenate([[0], np.cumsum(bad)])
    clean = n_bad[hi[used]] - n_bad[lo[used]] == 0
    # reduceat over [lo, hi) pairs (a padding row lets hi reach the end): sequential sums
    # from each interval's first row, as the per-interval mean takes them.
    padded = np.vstack([r, np.zeros((1, 2))])
    edges = np.column_stack([lo[used], hi[used]]).ravel()
    with np.errstate(invalid="ignore", over="ignore"):
        total = np.add.reduceat(padded, edges, axis=0)[::2]
        high = np.maximum.reduceat(padded, edges, axis=0)[::2]
        low = np.minimum.reduceat(padded, edges, axis=0)[::2]
        mean = total / (hi[used] - lo[used])[:, None]
        fast = np.all(mean >= test.min_command, axis=1)
        variation = (high - low) / mean
        steady = np.all(variation <= test.max_command_variation, axis=1)
    out[used] = clean & fast & steady
    return out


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

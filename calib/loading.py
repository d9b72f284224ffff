"""Read a log and check it against its robot file: what every estimating command starts with."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from calib.checks import check_run
from formats.registry import read_log
from formats.robot import Robot
from formats.run import RunLog

__all__ = ["load_run"]


def load_run(
    path: Path,
    robot: Robot,
    progress: Callable[[int, int], None] | None = None,
    *,
    checks: bool = True,
    strict: bool = False,
) -> RunLog:
    """Read ``path`` into the canonical run and run the plausibility checks on it.

    Args:
        path: The log (any supported format).
        robot: Its robot description.
        progress: Called with (messages read, total) while reading a ROS or MCAP log.
        checks: Run :func:`calib.checks.check_run` (``--no-checks`` turns it off).
        strict: Refuse a truncated or damaged log instead of reading its intact part.

    Raises:
        FormatError: Unreadable or invalid log (or, with ``strict``, a damaged one).
        ImplausibleLogError: The log contradicts the robot file (see :mod:`calib.checks`).
    """
    run = read_log(path, robot, progress, strict=strict)
    if checks:
        check_run(run, robot)
    return run

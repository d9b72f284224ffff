"""ROS 1 bags: :func:`read_ros1`.

:mod:`formats.ros1_scan` reads any name, bz2/lz4 chunks, and the intact prefix of a
truncated bag, with bounded memory; messages are decoded with the bag's own definitions
(:mod:`formats.msgdefs`), each mapped topic in bulk (:mod:`formats.log_read`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats.errors import LogFormatError
from formats.limits import DEFAULT_LIMITS, Damage, ReadLimits
from formats.log_read import Progress, bag_source, read_run, sha256_of
from formats.msgdefs import Decoders

if TYPE_CHECKING:
    from pathlib import Path

    from formats.robot import Robot
    from formats.run import RunLog

__all__ = ["read_ros1"]


def read_ros1(
    path: Path,
    robot: Robot | None = None,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    limits: ReadLimits | None = None,
) -> RunLog:
    """Read a ROS 1 bag (any file name, compressed or not), recovering a truncated one.

    The bag is read record by record (:mod:`formats.ros1_scan`) with bounded memory. A bag
    cut short (no index, or a record cut by the end of the file) gives the run of its intact
    prefix with a :class:`~formats.DamagedLogWarning` saying how much was recovered; a chunk
    that fails to decompress is dropped with a warning.

    Args:
        path: The bag.
        robot: Robot description (topic mapping, wheel geometry); defaults when None.
        progress: Called with (messages read, messages in total).
        strict: Refuse a truncated or damaged bag instead of warning.
        limits: Resource limits (default :data:`formats.limits.DEFAULT_LIMITS`).

    Raises:
        LogFormatError: Unreadable bag, a resource limit exceeded, a truncated or damaged bag
            with ``strict`` (the message says "truncated" for a truncated bag), or a mapping
            problem (see :func:`formats.ros_common.resolve_topics`).
    """
    from formats.robot import Robot as RobotType  # noqa: PLC0415
    from formats.ros1_scan import Ros1Bag  # noqa: PLC0415

    robot = robot or RobotType()
    try:
        with path.open("rb") as stream:
            bag = Ros1Bag(path, stream, limits or DEFAULT_LIMITS, Damage(path, strict))
            source = bag_source(bag, Decoders(path, 1), 1)
            return read_run(
                path, robot, source, "ros1", lambda: sha256_of(path), progress, strict=strict
            )
    except LogFormatError:
        raise
    except Exception as err:
        raise LogFormatError(f"{path}: cannot read ROS 1 bag ({err})") from err

"""ROS 2 bags (sqlite3 and mcap storage): :func:`read_ros2`.

A bag folder with ``metadata.yaml`` (any version), a folder of storage files without one,
or a bare ``.db3``/``.mcap`` storage file, opened by :func:`formats.ros2_bag.open_ros2_bag`:
sqlite3 storage by :mod:`formats.ros2_sqlite` (paths with ``%``, ``#``, ``?``, WAL rows,
truncated or damaged files), mcap storage by :mod:`formats.ros2_mcap` (the bare MCAP
scanner: limits, CRC checks, truncated files), file- or message-compressed bags by
:mod:`formats.ros2_compression`. Messages are decoded with the bag's own definitions
(:mod:`formats.msgdefs`), each mapped topic in bulk (:mod:`formats.log_read`); topics of
recorded service events (``*/_service_event``) are never decoded nor mapped.
"""

from __future__ import annotations

import shutil
import sqlite3
import tempfile
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from formats.errors import LogFormatError, UnknownColumnWarning
from formats.limits import ReadLimits
from formats.log_read import Progress, bag_source, read_run, sha256_of
from formats.msgdefs import Decoders
from formats.ros2_bag import open_ros2_bag
from formats.ros2_sqlite import ros2_wal_files

if TYPE_CHECKING:
    from formats.robot import Robot
    from formats.run import RunLog

__all__ = ["checkpointed", "read_ros2"]


@contextmanager
def checkpointed(path: Path) -> Iterator[Path]:
    """The bag itself, or a checkpointed temporary copy when it has WAL rows."""
    if not ros2_wal_files(path):
        yield path
        return
    scratch = Path(tempfile.mkdtemp(prefix="calib-wal-"))
    try:
        copy = scratch / path.name
        if path.is_dir():
            shutil.copytree(path, copy)
            dbs = sorted(copy.glob("*.db3"))
        else:
            for suffix in ("", "-wal", "-shm"):
                source = path.with_name(path.name + suffix)
                if source.exists():
                    shutil.copy2(source, scratch / source.name)
            dbs = [copy]
        for db in dbs:
            with sqlite3.connect(db) as connection:
                connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            connection.close()
        warnings.warn(
            f"{path}: the sqlite bag had rows in its -wal file; read them from a checkpointed "
            "temporary copy (the bag itself is untouched)",
            UnknownColumnWarning,
            stacklevel=3,
        )
        yield copy
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def read_ros2(
    path: Path,
    robot: Robot | None = None,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    limits: ReadLimits | None = None,
) -> RunLog:
    """Read a ROS 2 bag folder, or a bare ``.db3`` or ``.mcap`` storage file.

    A truncated or damaged sqlite3 file gives the rows of its intact table leaf pages
    (:mod:`formats.sqlite_pages`), with a :class:`~formats.errors.DamagedLogWarning`; with
    ``strict`` it is refused. A message that cannot be decoded is dropped with a warning
    naming its topic (refused with ``strict``). mcap storage
    (one file or a split bag, with or without ``metadata.yaml``) is read by
    :mod:`formats.ros2_mcap` like a bare MCAP file: bounded memory under ``limits``, chunks
    checked against their stored CRC (a damaged chunk is dropped with a warning naming its
    file and offset), and the intact prefix of a truncated file with a warning. Any
    ``metadata.yaml`` version (1 to 9) and zstd ``file`` or ``message`` compression are
    read (:func:`formats.ros2_bag.open_ros2_bag`); messages are decoded with the bag's
    definitions (:mod:`formats.msgdefs`).

    Args:
        path: The bag folder or storage file.
        robot: Robot description (topic mapping, wheel geometry); defaults when None.
        progress: Called with (messages read, messages in total).
        strict: Refuse a truncated or damaged bag instead of warning.
        limits: Resource limits for mcap storage and decompression (default
            :data:`formats.limits.DEFAULT_LIMITS`).

    Raises:
        LogFormatError: Unreadable bag, storage files outside the bag folder, a resource
            limit exceeded, a truncated or damaged file with ``strict`` (the message says
            "truncated" for a truncated mcap file), or a mapping problem.
    """
    from formats.robot import Robot as RobotType  # noqa: PLC0415

    robot = robot or RobotType()
    sha = sha256_of(path)
    try:
        with open_ros2_bag(path, strict=strict, limits=limits) as bag:
            source = bag_source(bag, Decoders(path, 2), 2)
            run = read_run(path, robot, source, "ros2", lambda: sha, progress, strict=strict)
            unchecked = getattr(bag, "warn_unchecked", None)
    except LogFormatError:
        raise
    except (MemoryError, OverflowError) as err:  # a length field asking for too much
        raise LogFormatError(
            f"{path}: cannot read ROS 2 bag: a length or offset field is damaged (it asks for "
            f"more memory than there is: {type(err).__name__})"
        ) from err
    except Exception as err:
        raise LogFormatError(f"{path}: cannot read ROS 2 bag ({err})") from err
    if unchecked is not None:
        unchecked()
    return run

"""ROS 1 bags and ROS 2 bags (sqlite3 and mcap storage): the decoding loop and the writers.

- ROS 1: :mod:`formats.ros1_scan` reads any name, bz2/lz4 chunks, and the intact prefix of a
  truncated bag, with bounded memory.
- ROS 2: a bag folder with ``metadata.yaml`` (any version), a folder of storage files
  without one, or a bare ``.db3``/``.mcap`` storage file, opened by
  :func:`formats.ros2_bag.open_ros2_bag`: sqlite3 storage by :mod:`formats.ros2_sqlite`
  (paths with ``%``, ``#``, ``?``, WAL rows, truncated or damaged files), mcap storage by
  :mod:`formats.ros2_mcap` (the bare MCAP scanner: limits, CRC checks, truncated files),
  file- or message-compressed bags by :mod:`formats.ros2_compression`.

Messages are decoded with the bag's own definitions (:mod:`formats.msgdefs`); topics of
recorded service events (``*/_service_event``) are never decoded nor mapped.
"""

from __future__ import annotations

import hashlib
import re
import shutil
import sqlite3
import tempfile
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from formats.errors import DamagedLogWarning, LogFormatError, UnknownColumnWarning
from formats.limits import DEFAULT_LIMITS, Damage, ReadLimits
from formats.msgdefs import Decoders, is_service_event, typestore
from formats.ros2_bag import open_ros2_bag
from formats.ros2_sqlite import ros2_wal_files
from formats.ros_common import RunAccumulator, TopicInfo, normalize_type, resolve_topics
from formats.ros_write import atomic_output, ros_events

if TYPE_CHECKING:
    from formats.robot import Robot
    from formats.run import RunLog

__all__ = [
    "Progress",
    "checkpointed",
    "read_ros1",
    "read_ros2",
    "ros2_wal_files",
    "sha256_of",
    "typestore",
    "write_ros1",
    "write_ros2",
]

Progress = Callable[[int, int], None]
"""Called with (messages read, messages in total)."""

_PROGRESS_EVERY = 2000


def sha256_of(path: Path) -> str:
    """SHA-256 of a file, or of a folder's files in name order (with their names)."""
    digest = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for file in files:
        if path.is_dir():
            digest.update(file.relative_to(path).as_posix().encode())
        with file.open("rb") as stream:
            for block in iter(lambda: stream.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()


def _read(
    path: Path,
    robot: Robot,
    reader: Any,
    decoders: Decoders,
    fmt: str,
    sha: str,
    progress: Progress | None,
    *,
    strict: bool,
) -> RunLog:
    """The run of ``reader``'s messages on the mapped topics.

    Outside ``strict``, a message that cannot be decoded (a damaged page or record the
    storage did not notice) is dropped; one :class:`~formats.errors.DamagedLogWarning` per
    topic says how many. With ``strict`` the first one is an error. Service-event topics
    are left out.
    """
    connections = [c for c in reader.connections if not is_service_event(c.topic, c.msgtype)]
    topics: dict[str, TopicInfo] = {}
    for c in connections:
        old = topics.get(c.topic)
        count = c.msgcount + (old.count if old else 0)
        topics[c.topic] = TopicInfo(c.topic, normalize_type(c.msgtype), count)

    undecodable: dict[str, tuple[int, str, str]] = {}  # topic: (count, type, first error)

    def decoded(con: Any, raw: bytes) -> Any:
        topic, msgtype = con.topic, con.msgtype
        decode = decoders.decoder(topic, con.definition)  # LogFormatError: no definition
        try:
            return decode(raw)
        except Exception as err:  # rosbags raises several unrelated types
            if strict:
                raise LogFormatError(
                    f"{path}: topic {topic}: cannot decode {msgtype} ({err}); refused (strict)"
                ) from err
            count, _, first = undecodable.get(topic, (0, msgtype, str(err)))
            undecodable[topic] = (count + 1, msgtype, first)
            return None

    def peek(topic: str) -> Any:
        wanted = [c for c in connections if c.topic == topic]
        for con, _, raw in reader.messages(connections=wanted):
            message = decoded(con, raw)
            if message is not None:
                undecodable.pop(topic, None)  # counted again by the full read
                return message
        undecodable.pop(topic, None)
        return None

    mapping = resolve_topics(path, list(topics.values()), robot, peek)
    acc = RunAccumulator(path, robot, mapping)
    wanted = [c for c in connections if acc.wants(c.topic)]
    total = sum(c.msgcount for c in wanted)
    for done, (con, stamp, raw) in enumerate(reader.messages(connections=wanted), 1):
        message = decoded(con, raw)
        if message is not None:
            acc.add(con.topic, stamp, message)
        if progress is not None and done % _PROGRESS_EVERY == 0:
            progress(done, total)
    if progress is not None:
        progress(total, total)
    for topic, (count, msgtype, first) in sorted(undecodable.items()):
        warnings.warn(
            f"{path}: topic {topic}: {count} damaged messages cannot be decoded as {msgtype} "
            f"(first: {first}); dropped them",
            DamagedLogWarning,
            stacklevel=3,
        )
    return acc.finish(fmt, sha)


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
            return _read(
                path,
                robot,
                bag,
                Decoders(path, 1),
                "ros1",
                sha256_of(path),
                progress,
                strict=strict,
            )
    except LogFormatError:
        raise
    except Exception as err:
        raise LogFormatError(f"{path}: cannot read ROS 1 bag ({err})") from err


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
            run = _read(path, robot, bag, Decoders(path, 2), "ros2", sha, progress, strict=strict)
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


def write_ros1(path: Path, run: RunLog, robot: Robot, compression: str | None = None) -> None:
    """Write ``run`` as a ROS 1 bag (atomically); ``compression`` is ``bz2``, ``lz4`` or None."""
    from rosbags.rosbag1 import Writer  # noqa: PLC0415

    store = typestore(1)
    with atomic_output(path) as target:
        writer = Writer(target)
        if compression is not None:
            writer.set_compression(Writer.CompressionFormat[compression.upper()])
        with writer:
            connections: dict[str, Any] = {}
            for stamp, _, topic, msgtype, message in ros_events(run, robot, store.types):
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
                writer.write(connections[topic], stamp, store.serialize_ros1(message, msgtype))


def write_ros2(path: Path, run: RunLog, robot: Robot, storage: str = "sqlite3") -> None:
    """Write ``run`` as a ROS 2 bag folder (atomically) with ``sqlite3`` or ``mcap`` storage.

    rosbags opens a new sqlite database through a ``file:`` URI built from the raw path, so a
    path with ``%``, ``#`` or ``?`` would write elsewhere: sqlite3 bags are written in a
    temporary folder of the system and moved into place (``%#?`` in the storage file's name
    become ``_``).
    """
    from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: PLC0415

    store = typestore(2)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with atomic_output(path) as target, tempfile.TemporaryDirectory(prefix="calib-") as tmp:
        work = Path(tmp) / re.sub(r"[%#?]", "_", path.name) if storage != "mcap" else target
        with Writer(work, version=9, storage_plugin=plugin) as writer:
            connections: dict[str, Any] = {}
            for stamp, _, topic, msgtype, message in ros_events(run, robot, store.types):
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
                writer.write(connections[topic], stamp, store.serialize_cdr(message, msgtype))
        if work != target:
            shutil.copytree(work, target)

"""Writers of ROS 1 bags and ROS 2 bags (sqlite3 or mcap storage), with rosbags."""

from __future__ import annotations

import re
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

from formats.msgdefs import typestore
from formats.ros_write import atomic_output, ros_events

if TYPE_CHECKING:
    from formats.robot import Robot
    from formats.run import RunLog

__all__ = ["write_ros1", "write_ros2"]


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

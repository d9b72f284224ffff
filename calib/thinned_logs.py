"""A log without some of its command messages: the simulated log at a lower command rate.

:func:`write_thinned` writes a run with the format's own writer, then copies its messages
(bytes unchanged) leaving out the command messages off a given set of sample times.
"""

from __future__ import annotations

import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from formats.errors import OutputError
from formats.registry import write_log
from formats.robot import Robot
from formats.run import RunLog

__all__ = ["write_thinned"]

Keep = Callable[[str, int], bool]
"""``keep(topic, log_time_ns)``: whether a message is copied."""


def write_thinned(output: Path, run: RunLog, robot: Robot, fmt: str, kept: frozenset[int]) -> None:
    """Write ``run`` with command messages only at the sample times ``kept`` (ns).

    The log is written whole by the format's writer into a temporary folder, then copied
    message by message (bytes unchanged, same connections) without the other commands.

    Raises:
        OutputError: The output cannot be written.
    """
    from formats.ros_write import topic_names  # noqa: PLC0415 - rosbags only when writing

    cmd_topic = topic_names(robot)["cmd_vel"]

    def keep(topic: str, stamp: int) -> bool:
        return topic != cmd_topic or stamp in kept

    with tempfile.TemporaryDirectory(prefix="calib-thin-") as tmp:
        full = Path(tmp) / re.sub(r"[%#?]", "_", output.name)
        write_log(full, run, robot, fmt)
        try:
            if fmt == "mcap":
                _copy_mcap(full, output, keep)
            else:
                _copy_bag(full, output, fmt, keep, Path(tmp) / "thin")
        except OSError as err:
            raise OutputError(f"{output}: cannot write ({err})") from err


def _copy_mcap(source: Path, output: Path, keep: Keep) -> None:
    """Copy a bare MCAP file's messages for which ``keep(topic, log_time)`` holds."""
    from mcap.reader import make_reader  # noqa: PLC0415
    from mcap.writer import CompressionType, Writer  # noqa: PLC0415

    from formats.ros_write import atomic_output  # noqa: PLC0415

    with (
        atomic_output(output) as target,
        source.open("rb") as stream,
        target.open("wb") as sink,
    ):
        writer = Writer(sink, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="diffdrive-calib")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            if not keep(channel.topic, message.log_time):
                continue
            if channel.id not in channels:
                if schema is not None and schema.id not in schemas:
                    schemas[schema.id] = writer.register_schema(
                        schema.name, schema.encoding, schema.data
                    )
                channels[channel.id] = writer.register_channel(
                    channel.topic,
                    channel.message_encoding,
                    schemas[schema.id] if schema is not None else 0,
                    dict(channel.metadata),
                )
            writer.add_message(
                channels[channel.id],
                message.log_time,
                message.data,
                message.publish_time,
                message.sequence,
            )
        writer.finish()  # type: ignore[no-untyped-call]


def _copy_bag(source: Path, output: Path, fmt: str, keep: Keep, work: Path) -> None:
    """Copy a ROS 1 bag or ROS 2 bag's messages for which ``keep(topic, log_time)`` holds.

    Connections are declared with the same types from the same typestore as the writers
    (:mod:`formats.bags`); a ROS 2 bag is written in ``work`` (a path of the system's
    temporary folder, see :func:`formats.bags.write_ros2`) and copied into place.
    """
    from rosbags.typesys import Stores, get_typestore  # noqa: PLC0415

    from formats.ros_write import atomic_output  # noqa: PLC0415

    if fmt == "ros1":
        from rosbags.rosbag1 import Reader as Reader1  # noqa: PLC0415
        from rosbags.rosbag1 import Writer as Writer1  # noqa: PLC0415

        store = get_typestore(Stores.ROS1_NOETIC)
        with atomic_output(output) as target, Reader1(source) as reader, Writer1(target) as writer:
            _copy_messages(reader, writer, store, keep)
        return
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: PLC0415

    store = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if fmt == "ros2-mcap" else StoragePlugin.SQLITE3
    work.mkdir()
    with atomic_output(output) as target, Reader(source) as reader:
        with Writer(work / source.name, version=9, storage_plugin=plugin) as writer:
            _copy_messages(reader, writer, store, keep)
        shutil.copytree(work / source.name, target)


def _copy_messages(reader: Any, writer: Any, store: Any, keep: Keep) -> None:
    """Copy the raw messages ``keep(topic, log_time)`` accepts from a rosbags reader."""
    connections: dict[int, Any] = {}
    for con, stamp, raw in reader.messages():
        if not keep(con.topic, stamp):
            continue
        if con.id not in connections:
            connections[con.id] = writer.add_connection(con.topic, con.msgtype, typestore=store)
        writer.write(connections[con.id], stamp, raw)

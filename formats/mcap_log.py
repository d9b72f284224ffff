"""Bare MCAP files: ROS 2 CDR messages with ``ros2msg`` schemas, or JSON messages.

CDR messages are decoded with rosbags' ROS 2 typestore; JSON messages (as Foxglove tools
write them, with ``jsonschema`` schemas) with a small decoder: the JSON object's fields are
read by name like the ROS message's (``header.stamp.sec``/``nanosec``, or ``nsec``). The
schema name gives the message type (``pkg/msg/Type`` or ``pkg/Type``). Chunks may be
uncompressed, lz4 or zstd.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from formats.bags import Progress, sha256_of
from formats.errors import LogFormatError
from formats.ros_common import (
    RunAccumulator,
    TopicInfo,
    as_namespace,
    normalize_type,
    resolve_topics,
)
from formats.ros_write import atomic_output, ros_events

if TYPE_CHECKING:
    from formats.robot import Robot
    from formats.run import RunLog

__all__ = ["read_mcap", "write_mcap"]


def _decoder(path: Path, store: Any, encoding: str, msgtype: str, topic: str) -> Any:
    if encoding == "cdr":
        if msgtype not in store.types:
            raise LogFormatError(f"{path}: topic {topic}: unknown message type {msgtype}")
        return lambda data: store.deserialize_cdr(data, msgtype)
    if encoding == "json":
        return lambda data: as_namespace(json.loads(data))
    raise LogFormatError(f"{path}: topic {topic}: unsupported message encoding {encoding!r}")


def read_mcap(
    path: Path,
    robot: Robot | None = None,
    progress: Progress | None = None,
    *,
    strict: bool = False,
) -> RunLog:
    """Read a bare MCAP file into the canonical run.

    Raises:
        LogFormatError: Unreadable file, unknown encoding or type on a mapped topic, or a
            mapping problem.
    """
    del strict  # nothing to refuse yet
    from mcap.exceptions import McapError  # noqa: PLC0415
    from mcap.reader import make_reader  # noqa: PLC0415
    from rosbags.typesys import Stores, get_typestore  # noqa: PLC0415

    from formats.robot import Robot as RobotType  # noqa: PLC0415

    robot = robot or RobotType()
    store = get_typestore(Stores.ROS2_HUMBLE)
    try:
        with path.open("rb") as stream:
            reader = make_reader(stream)
            summary = reader.get_summary()
            if summary is None:
                raise LogFormatError(
                    f"{path}: MCAP file without a summary section (unindexed, or the recorder "
                    "stopped early); re-index it, for example with `mcap recover`"
                )
            if summary.statistics is None:
                raise LogFormatError(f"{path}: MCAP summary has no statistics record")
            counts = summary.statistics.channel_message_counts
            channels = summary.channels
            schemas = summary.schemas
            info: dict[str, TopicInfo] = {}
            kinds: dict[int, tuple[str, str, str]] = {}
            for cid, channel in channels.items():
                schema = schemas.get(channel.schema_id)
                msgtype = normalize_type(schema.name) if schema is not None else "unknown"
                kinds[cid] = (channel.topic, msgtype, channel.message_encoding)
                old = info.get(channel.topic)
                total = counts.get(cid, 0) + (old.count if old else 0)
                info[channel.topic] = TopicInfo(channel.topic, msgtype, total)
            decoders: dict[int, Any] = {}

            def decode(cid: int, data: bytes) -> Any:
                if cid not in decoders:
                    topic, msgtype, encoding = kinds[cid]
                    decoders[cid] = _decoder(path, store, encoding, msgtype, topic)
                return decoders[cid](data)

            def peek(topic: str) -> Any:
                for _, channel, message in reader.iter_messages(topics=[topic]):
                    try:
                        return decode(channel.id, message.data)
                    except LogFormatError:
                        raise
                    except Exception as err:
                        raise LogFormatError(
                            f"{path}: topic {topic}: cannot decode message ({err})"
                        ) from err
                return None

            mapping = resolve_topics(path, list(info.values()), robot, peek)
            acc = RunAccumulator(path, robot, mapping)
            wanted = [t for t in info if acc.wants(t)]
            total = sum(info[t].count for t in wanted)
            for done, (_, channel, message) in enumerate(reader.iter_messages(topics=wanted), 1):
                try:
                    decoded = decode(channel.id, message.data)
                except LogFormatError:
                    raise
                except Exception as err:
                    raise LogFormatError(
                        f"{path}: topic {channel.topic}: cannot decode message ({err})"
                    ) from err
                acc.add(channel.topic, message.log_time, decoded)
                if progress is not None and done % 2000 == 0:
                    progress(done, total)
            if progress is not None:
                progress(total, total)
    except LogFormatError:
        raise
    except (OSError, McapError) as err:
        raise LogFormatError(f"{path}: cannot read MCAP ({err})") from err
    except Exception as err:
        raise LogFormatError(
            f"{path}: cannot read MCAP ({type(err).__name__}: {err}); the file may be damaged"
        ) from err
    return acc.finish("mcap", sha256_of(path))


def write_mcap(path: Path, run: RunLog, robot: Robot, compression: str = "zstd") -> None:
    """Write ``run`` as a bare MCAP file (atomically): ROS 2 CDR with ``ros2msg`` schemas."""
    from mcap.writer import CompressionType, Writer  # noqa: PLC0415
    from rosbags.typesys import Stores, get_typestore  # noqa: PLC0415

    store = get_typestore(Stores.ROS2_HUMBLE)
    with atomic_output(path) as target, target.open("wb") as stream:
        writer = Writer(stream, compression=CompressionType[compression.upper()])
        writer.start(profile="ros2", library="diffdrive-calib")
        channels: dict[str, int] = {}
        for stamp, _, topic, msgtype, message in ros_events(run, robot, store.types):
            if topic not in channels:
                text, _ = store.generate_msgdef(msgtype, ros_version=2)
                schema = writer.register_schema(msgtype, "ros2msg", text.encode())
                channels[topic] = writer.register_channel(topic, "cdr", schema)
            data = store.serialize_cdr(message, msgtype)
            writer.add_message(channels[topic], stamp, bytes(data), stamp)
        writer.finish()  # type: ignore[no-untyped-call]

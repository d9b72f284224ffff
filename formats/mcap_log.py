"""Bare MCAP files: ROS 2 CDR messages with ``ros2msg`` schemas, or JSON messages.

CDR messages are decoded with the definitions in the file's ``ros2msg``/``ros2idl`` schemas
(:mod:`formats.msgdefs`; the fixed ROS 2 store when a schema carries none); JSON messages
(as Foxglove tools write them, with ``jsonschema`` schemas) with a small decoder: the JSON
object's fields are read by name like the ROS message's (``header.stamp.sec``/``nanosec``,
or ``nsec``). The schema name gives the message type (``pkg/msg/Type`` or ``pkg/Type``).
Chunks may be uncompressed, lz4 or zstd; they are read by :mod:`formats.mcap_scan` (CRC
checks, recovery of a truncated file, resource limits). Topics of recorded service events
(``*/_service_event``) are never decoded nor mapped.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from formats.errors import LogFormatError
from formats.limits import DEFAULT_LIMITS, Damage, ReadLimits
from formats.log_read import LogSource, Progress, Source, read_run, sha256_of
from formats.mcap_scan import Channel, McapFile
from formats.msgdefs import Decoders, is_service_event, typestore
from formats.ros_values import as_namespace
from formats.ros_write import atomic_output, ros_events
from formats.topic_map import normalize_type

if TYPE_CHECKING:
    from formats.robot import Robot
    from formats.run import RunLog

__all__ = ["read_mcap", "write_mcap"]


def _decoder(path: Path, decoders: Decoders, channel: Channel) -> Any:
    if channel.encoding == "cdr":
        return decoders.decoder(channel.topic, channel.definition)
    if channel.encoding == "json":
        return lambda data: as_namespace(json.loads(data))
    raise LogFormatError(
        f"{path}: topic {channel.topic}: unsupported message encoding {channel.encoding!r}"
    )


def read_mcap(
    path: Path,
    robot: Robot | None = None,
    progress: Progress | None = None,
    *,
    strict: bool = False,
    limits: ReadLimits | None = None,
) -> RunLog:
    """Read a bare MCAP file into the canonical run, recovering a truncated one.

    The file is read record by record (:mod:`formats.mcap_scan`) with bounded memory: through
    its summary when intact, else by a linear scan of its intact prefix, with a
    :class:`~formats.DamagedLogWarning` saying how much was recovered. Chunks are checked
    against their stored CRC; a damaged chunk is dropped with a warning naming its offset.
    A chunk without a stored CRC (optional in MCAP; rosbags' writer and some rosbag2 versions
    store none) is read unchecked, with one warning saying how many could not be checked.

    Args:
        path: The MCAP file.
        robot: Robot description (topic mapping, wheel geometry); defaults when None.
        progress: Called with (messages read, messages in total).
        strict: Refuse a truncated or damaged file instead of warning.
        limits: Resource limits (default :data:`formats.limits.DEFAULT_LIMITS`).

    Raises:
        LogFormatError: Unreadable file, a resource limit exceeded, a truncated or damaged
            file with ``strict`` (the message says "truncated" for a truncated file), unknown
            encoding or type on a mapped topic, or a mapping problem.
    """
    from formats.robot import Robot as RobotType  # noqa: PLC0415

    robot = robot or RobotType()
    defs = Decoders(path, 2)
    damage = Damage(path, strict)
    try:
        with path.open("rb") as stream:
            log = McapFile(path, stream, limits or DEFAULT_LIMITS, damage)
            run = read_run(
                path,
                robot,
                _source(path, log, defs),
                "mcap",
                lambda: sha256_of(path),
                progress,
                strict=strict,
                stacklevel=2,
            )
    except LogFormatError:
        raise
    except OSError as err:
        raise LogFormatError(f"{path}: cannot read MCAP ({err})") from err
    except Exception as err:
        raise LogFormatError(
            f"{path}: cannot read MCAP ({type(err).__name__}: {err}); the file may be damaged"
        ) from err
    damage.unchecked_chunks("MCAP")
    return run


def _source(path: Path, log: McapFile, defs: Decoders) -> LogSource:
    """The channels of ``log`` as the shared loop reads them (keys: channel ids)."""
    sources = [
        Source(cid, c.topic, normalize_type(c.schema), log.counts.get(cid, 0))
        for cid, c in log.channels.items()
        if not is_service_event(c.topic, normalize_type(c.schema))
    ]
    decoders: dict[int, Any] = {}

    def decoder(source: Source) -> Any:
        if source.key not in decoders:
            decoders[source.key] = _decoder(path, defs, log.channels[source.key])
        return decoders[source.key]

    def standard(source: Source) -> bool:
        channel = log.channels[source.key]
        return channel.encoding == "cdr" and defs.is_standard(channel.topic, channel.definition)

    def messages(wanted: list[Source]) -> Any:
        return log.messages({s.key for s in wanted})

    return LogSource(sources, messages, decoder, standard, 2, by_identity=False, with_type=False)


def write_mcap(path: Path, run: RunLog, robot: Robot, compression: str = "zstd") -> None:
    """Write ``run`` as a bare MCAP file (atomically): ROS 2 CDR with ``ros2msg`` schemas."""
    from mcap.writer import CompressionType, Writer  # noqa: PLC0415

    store = typestore(2)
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

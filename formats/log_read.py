"""The decode-and-assemble loop every ROS and MCAP reader shares.

The reader's message loop only collects the raw payloads of each mapped topic
(:class:`formats.payloads.Collector`: cheap); each topic is then decoded in bulk
(:func:`formats.topic_decode.decode_topic`) and the run assembled from the columns
(:class:`formats.run_assembly.RunAccumulator`).

A message that cannot be decoded (a damaged page or record the storage did not notice) is
dropped outside ``strict``; one :class:`~formats.errors.DamagedLogWarning` per topic says how
many. With ``strict`` the first one is an error.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from formats.decode_joints import JointColumns
from formats.errors import DamagedLogWarning, LogFormatError
from formats.payloads import Collector
from formats.run_assembly import RunAccumulator
from formats.topic_decode import decode_topic
from formats.topic_map import TopicInfo
from formats.topic_roles import resolve_topics

if TYPE_CHECKING:
    from pathlib import Path

    from formats.msgdefs import Decoder
    from formats.robot import Robot
    from formats.run import RunLog

__all__ = ["LogSource", "Progress", "Source", "bag_source", "read_run", "sha256_of"]

_BLOCK = 1 << 14
"""Messages of a topic decoded together (bounds the memory of collected payloads)."""

Progress = Callable[[int, int], None]
"""Called with (messages read, messages in total)."""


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


@dataclass(frozen=True)
class Source:
    """One connection (or channel) of a log.

    Attributes:
        key: What the reader's messages carry to say their source (a connection object, or
            an MCAP channel id).
        topic: Topic name.
        msgtype: Message type, ``pkg/msg/Type``.
        count: Messages on it.
    """

    key: Any
    topic: str
    msgtype: str
    count: int


@dataclass(frozen=True)
class LogSource:
    """What :func:`read_run` needs of a reader.

    Attributes:
        sources: The log's connections (service-event topics left out).
        messages: ``(key, log time ns, payload)`` of the given sources, in log order.
        decoder: The decoder of a source's messages (built once per definition).
        standard: Whether a source's bytes follow the standard definition of its type.
        ros: 1 (ROS 1 serialization) or 2 (CDR).
        by_identity: The keys are objects compared by identity (else by value).
        with_type: Warnings and errors on damaged messages name the type (bags do).
    """

    sources: list[Source]
    messages: Callable[[list[Source]], Iterable[tuple[Any, int, bytes]]]
    decoder: Callable[[Source], Decoder]
    standard: Callable[[Source], bool]
    ros: int
    by_identity: bool = True
    with_type: bool = True


class _Damage:
    """Messages that cannot be decoded: counted per topic, or refused with ``strict``."""

    def __init__(self, path: Path, *, strict: bool, with_type: bool) -> None:
        self.path, self.strict, self.with_type = path, strict, with_type
        self.found: dict[str, tuple[int, str, str]] = {}  # topic: (count, type, first error)

    def decode(self, decode: Decoder, raw: bytes, topic: str, msgtype: str) -> Any:
        try:
            return decode(raw)
        except Exception as err:  # rosbags raises several unrelated types
            if self.strict:
                what = f"cannot decode {msgtype}" if self.with_type else "cannot decode message"
                raise LogFormatError(
                    f"{self.path}: topic {topic}: {what} ({err}); refused (strict)"
                ) from err
            count, _, first = self.found.get(topic, (0, msgtype, str(err)))
            self.found[topic] = (count + 1, msgtype, first)
            return None

    def warn(self, stacklevel: int) -> None:
        for topic, (count, msgtype, first) in sorted(self.found.items()):
            what = f" as {msgtype}" if self.with_type else ""
            warnings.warn(
                f"{self.path}: topic {topic}: {count} damaged messages cannot be decoded"
                f"{what} (first: {first}); dropped them",
                DamagedLogWarning,
                stacklevel=stacklevel + 1,
            )


def read_run(
    path: Path,
    robot: Robot,
    log: LogSource,
    fmt: str,
    sha: Callable[[], str],
    progress: Progress | None,
    *,
    strict: bool,
    stacklevel: int = 3,
) -> RunLog:
    """The run of a log's messages on the mapped topics.

    Raises:
        LogFormatError: A mapping problem, a message that cannot be decoded (``strict``),
            a message lacking a field its role needs, or no usable wheel samples.
    """
    topics: dict[str, TopicInfo] = {}
    for s in log.sources:
        old = topics.get(s.topic)
        topics[s.topic] = TopicInfo(s.topic, s.msgtype, s.count + (old.count if old else 0))
    damage = _Damage(path, strict=strict, with_type=log.with_type)

    def peek(topic: str) -> Any:
        wanted = [s for s in log.sources if s.topic == topic]
        by_key = {(id(s.key) if log.by_identity else s.key): s for s in wanted}
        for key, _, raw in log.messages(wanted):
            s = by_key[id(key) if log.by_identity else key]
            message = damage.decode(log.decoder(s), raw, topic, s.msgtype)
            if message is not None:
                damage.found.pop(topic, None)  # counted again by the full read
                return message
        damage.found.pop(topic, None)
        return None

    mapping = resolve_topics(path, list(topics.values()), robot, peek)
    acc = RunAccumulator(path, robot, mapping)
    wanted = [s for s in log.sources if acc.wants(s.topic)]
    collector = Collector(by_identity=log.by_identity)
    for s in wanted:
        collector.source(s.key, s.topic)
    total = sum(s.count for s in wanted)
    by_topic: dict[str, list[Source]] = {}
    for s in wanted:
        by_topic.setdefault(s.topic, []).append(s)
    joints: dict[str, tuple[int, int] | None] = {}

    def flush(topic: str) -> None:
        sources = by_topic[topic]
        msgtype = sources[0].msgtype
        payloads, which = collector.payloads(topic, msgtype, log.ros, standard=False)
        if len(payloads) == 0:
            return
        present = [sources[i] for i in np.unique(which).tolist()]
        decoders = {id(s): log.decoder(s) for s in present}  # LogFormatError: no definition
        standard = all(log.standard(s) and s.msgtype == msgtype for s in present)
        payloads = replace(payloads, standard=standard)

        def messages() -> Iterator[tuple[int, Any]]:
            for i, k in enumerate(which.tolist()):
                s = sources[k]
                message = damage.decode(decoders[id(s)], payloads.raw(i), s.topic, s.msgtype)
                if message is not None:
                    yield int(payloads.log_ns[i]), message

        role = acc.roles[topic]
        columns = decode_topic(path, payloads, messages, role, mapping, joints.get(topic))
        if isinstance(columns, JointColumns):
            joints[topic] = columns.index
        acc.add_columns(topic, columns)

    for done in collector.take(log.messages(wanted)):
        if progress is not None:
            progress(done, total)
        for topic in collector.full(_BLOCK):
            flush(topic)
    if progress is not None:
        progress(total, total)
    for topic in collector.topics():
        flush(topic)
    damage.warn(stacklevel)
    return acc.finish(fmt, sha())


def bag_source(reader: Any, decoders: Any, ros: int) -> LogSource:
    """The :class:`LogSource` of a bag reader (``connections``, ``messages(connections=)``).

    Args:
        reader: A ROS 1 bag (:class:`formats.ros1_scan.Ros1Bag`) or an open ROS 2 bag
            (:func:`formats.ros2_bag.open_ros2_bag`).
        decoders: The bag's :class:`formats.msgdefs.Decoders`.
        ros: 1 or 2.
    """
    from formats.msgdefs import is_service_event  # noqa: PLC0415
    from formats.topic_map import normalize_type  # noqa: PLC0415

    sources = [
        Source(c, c.topic, normalize_type(c.msgtype), c.msgcount)
        for c in reader.connections
        if not is_service_event(c.topic, c.msgtype)
    ]

    def messages(wanted: list[Source]) -> Iterable[tuple[Any, int, bytes]]:
        return reader.messages(connections=[s.key for s in wanted])  # type: ignore[no-any-return]

    return LogSource(
        sources,
        messages,
        lambda s: decoders.decoder(s.topic, s.key.definition),
        lambda s: bool(decoders.is_standard(s.topic, s.key.definition)),
        ros,
    )

"""The raw payloads of one topic, collected cheaply while a log is read.

A reader's message loop only appends each payload to its topic (:class:`Collector`); the
topics are decoded afterwards, each in bulk (:mod:`formats.layout` and the
``formats.decode_*`` modules), or message by message with rosbags when the payloads do not
share one layout (:data:`Messages`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from itertools import islice
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formats.run import IntArray

__all__ = ["Collector", "Messages", "Payloads", "payloads_of"]

Messages = Callable[[], Iterator[tuple[int, Any]]]
"""Decodes a topic's payloads one by one: ``(log time ns, message)`` in log order, the
messages that cannot be decoded left out (counted, or refused with ``strict``, by the
reader)."""


@dataclass(frozen=True)
class Payloads:
    """The serialized messages of one topic, in log order.

    Attributes:
        topic: Topic name.
        msgtype: Message type, ``pkg/msg/Type``.
        data: Every payload, concatenated (uint8).
        offsets: Start of each payload in ``data``, then the end (N + 1 entries).
        log_ns: Log (receive) time of each payload (ns).
        ros: 1 (ROS 1 serialization) or 2 (CDR).
        standard: The log's definition of the type is the standard one (the fixed store's),
            so the bytes may be read through :mod:`formats.layout`.
    """

    topic: str
    msgtype: str
    data: NDArray[np.uint8]
    offsets: IntArray
    log_ns: IntArray
    ros: int
    standard: bool

    def __len__(self) -> int:
        """Number of payloads."""
        return int(self.log_ns.size)

    def raw(self, index: int) -> bytes:
        """The payload ``index`` as bytes."""
        return self.data[int(self.offsets[index]) : int(self.offsets[index + 1])].tobytes()


def payloads_of(
    topic: str,
    msgtype: str,
    raws: Iterable[bytes],
    log_ns: Iterable[int],
    ros: int,
    *,
    standard: bool,
) -> Payloads:
    """:class:`Payloads` from separate payloads (``log_ns`` in ns, one per payload)."""
    chunks = list(raws)
    sizes = np.fromiter(map(len, chunks), dtype=np.int64, count=len(chunks))
    offsets = np.zeros(sizes.size + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    data = np.frombuffer(b"".join(chunks), dtype=np.uint8)
    times = np.fromiter(log_ns, dtype=np.int64, count=len(chunks))
    return Payloads(topic, msgtype, data, offsets, times, ros, standard)


class _Buffer:
    """One topic's payloads collected so far (a few blocks' worth at most)."""

    def __init__(self) -> None:
        self.chunks: list[bytes] = []
        self.times: list[int] = []
        self.which: list[int] = []


_BATCH = 2000


class Collector:
    """Payloads, log times and sources of the messages of each topic, appended as read.

    Each message costs two list appends (three for a topic with several sources); a topic
    is taken out in blocks while reading (:meth:`full`, :meth:`payloads`), so memory stays
    bounded by the block size. Sources are the reader's connections or channels, kept in
    order of declaration; each message of a topic with several remembers which one it
    came by.
    """

    def __init__(self, *, by_identity: bool = True) -> None:
        """Nothing collected yet; sources are told apart by identity (else by value)."""
        self.by_identity = by_identity
        self._buffers: dict[str, _Buffer] = {}
        self._topics: dict[str, list[Any]] = {}
        self._slots: dict[Any, tuple[Any, ...]] = {}

    def _key(self, key: Any) -> Any:
        return id(key) if self.by_identity else key

    def _bind(self, topic: str) -> None:
        buffer = self._buffers[topic] = _Buffer()
        sources = self._topics[topic]
        several = buffer.which.append if len(sources) > 1 else None
        for index, key in enumerate(sources):
            slot = (buffer.chunks.append, buffer.times.append, several, index)
            self._slots[self._key(key)] = slot

    def source(self, key: Any, topic: str) -> None:
        """Declare a source (connection object or channel id) of ``topic``."""
        if self._key(key) in self._slots:
            return
        self._topics.setdefault(topic, []).append(key)
        self._bind(topic)

    def take(self, messages: Iterable[tuple[Any, int, bytes]]) -> Iterator[int]:
        """Append every ``(source, log time ns, payload)``.

        Yields the running count after every 2000 messages (for progress reports, and to
        take full topics out with :meth:`full` and :meth:`payloads`).
        """
        slots = self._slots
        items = iter(messages)
        done = 0
        while batch := list(islice(items, _BATCH)):
            if self.by_identity:
                for key, stamp, raw in batch:
                    chunk, time, which, index = slots[id(key)]
                    chunk(raw)
                    time(stamp)
                    if which is not None:
                        which(index)
            else:
                for key, stamp, raw in batch:
                    chunk, time, which, index = slots[key]
                    chunk(raw)
                    time(stamp)
                    if which is not None:
                        which(index)
            done += len(batch)
            if len(batch) == _BATCH:
                yield done

    def topics(self) -> list[str]:
        """Topics with a declared source, in declaration order."""
        return list(self._topics)

    def full(self, block: int) -> list[str]:
        """Topics holding at least ``block`` messages."""
        return [t for t, b in self._buffers.items() if len(b.times) >= block]

    def sources(self, topic: str) -> list[Any]:
        """The declared sources of ``topic`` (index order of :meth:`payloads`' ``which``)."""
        return list(self._topics.get(topic, []))

    def payloads(
        self, topic: str, msgtype: str, ros: int, *, standard: bool
    ) -> tuple[Payloads, IntArray]:
        """The payloads of ``topic`` collected since the last call, and the source of each.

        The topic's buffer starts empty again.
        """
        buffer = self._buffers[topic]
        self._bind(topic)
        payloads = payloads_of(topic, msgtype, buffer.chunks, buffer.times, ros, standard=standard)
        n = len(payloads)
        which = (
            np.asarray(buffer.which, dtype=np.int64).reshape(n)
            if buffer.which
            else np.zeros(n, dtype=np.int64)
        )
        return payloads, which

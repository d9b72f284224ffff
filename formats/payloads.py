"""The raw payloads of one topic, collected cheaply while a log is read.

A reader's message loop only appends each payload to its topic (:class:`Collector`); the
topics are decoded afterwards, each in bulk (:mod:`formats.layout` and the
``formats.decode_*`` modules), or message by message with rosbags when the payloads do not
share one layout (:data:`Messages`).
"""

from __future__ import annotations

from array import array
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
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
    times = np.fromiter(log_ns, dtype=np.int64)
    return Payloads(topic, msgtype, data, offsets, times, ros, standard)


class _Buffer:
    """One topic's payloads collected so far."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.sizes, self.times, self.which = array("q"), array("q"), array("q")


class Collector:
    """Payloads, log times and sources of the messages of each topic, appended as read.

    Payloads go into one growing buffer per topic (no object per message is kept); a topic
    can be taken out in blocks while reading (:meth:`full`, :meth:`payloads`), so memory
    stays bounded by the block size. Sources are the reader's connections or channels (a
    topic may have several), kept in order of declaration; each message remembers which
    one it came by.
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
        for index, key in enumerate(self._topics[topic]):
            self._slots[self._key(key)] = (
                buffer.data.extend,
                buffer.sizes.append,
                buffer.times.append,
                buffer.which.append,
                index,
            )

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
        identity = self.by_identity
        for done, (key, stamp, raw) in enumerate(messages, 1):
            extend, size, time, which, index = slots[id(key) if identity else key]
            extend(raw)
            size(len(raw))
            time(stamp)
            which(index)
            if done % 2000 == 0:
                yield done

    def topics(self) -> list[str]:
        """Topics with a declared source, in declaration order."""
        return list(self._topics)

    def full(self, block: int) -> list[str]:
        """Topics holding at least ``block`` messages."""
        return [t for t, b in self._buffers.items() if len(b.sizes) >= block]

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
        offsets = np.zeros(len(buffer.sizes) + 1, dtype=np.int64)
        np.cumsum(np.frombuffer(buffer.sizes, dtype=np.int64), out=offsets[1:])
        data = np.frombuffer(buffer.data, dtype=np.uint8)
        log_ns = np.frombuffer(buffer.times, dtype=np.int64).copy()
        index = np.frombuffer(buffer.which, dtype=np.int64).copy()
        return Payloads(topic, msgtype, data, offsets, log_ns, ros, standard), index

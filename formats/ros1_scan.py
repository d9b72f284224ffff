"""ROS 1 bags (format 2.0) read record by record: indexed when intact, a linear scan otherwise.

A record is ``header length (u32), header fields (u32 length + name=value), data length
(u32), data``; the header's ``op`` field gives its kind: bag header (0x03), chunk (0x05,
``compression`` none/bz2/lz4 and uncompressed ``size``), connection (0x07), message data
(0x02, inside chunks), index data (0x04) and chunk info (0x06, in the index at the end).

An intact bag is read through its index (connections and chunk infos at ``index_pos``). A bag
whose index is missing or unreadable (the recorder was killed) is scanned from the start up
to the first record that is incomplete or invalid; the intact prefix is used and a warning
says how much it holds (or, strict, the bag is refused). Chunks are decompressed with a cap
(:func:`formats.limits.inflate`) and every length is checked against the file size and
:class:`~formats.limits.ReadLimits` before anything is read. ROS 1 bags store no checksums,
so a chunk is known damaged only when it fails to decompress or its records do not fit.
Messages come in file order.

Chunks are parsed in bulk: a chunk made only of message records whose headers all have the
same 38-byte layout (``op``, ``conn`` and ``time`` in one order, as rosbag and rosbags write
them) is read by one regular-expression pass and a few numpy operations
(:func:`formats.chunk_records.ros1_chunk_messages`), which also prove that those records
tile the chunk as the record-by-record parse reads it; any other chunk (connection records
inside it, other layouts, damage) is parsed record by record (:meth:`Ros1Bag._inner`), the
reference and the source of every error message.
"""

from __future__ import annotations

import struct
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, BinaryIO

import numpy as np

from formats.chunk_records import ChunkMessages, ros1_chunk_messages
from formats.errors import LogFormatError
from formats.limits import ChunkDamage, Damage, ReadLimits, inflate
from formats.msgdefs import MessageDefinition
from formats.topic_map import normalize_type

if TYPE_CHECKING:
    from pathlib import Path

__all__ = ["MAGIC", "Connection", "Ros1Bag"]

MAGIC = b"#ROSBAG V2.0\n"
_MSGDATA, _BAG_HEADER, _CHUNK, _CONNECTION, _CHUNK_INFO = 0x02, 0x03, 0x05, 0x07, 0x06
_U32, _U64 = struct.Struct("<I"), struct.Struct("<Q")
_TIME = struct.Struct("<II")


class _Malformed(Exception):  # noqa: N818 - internal signal
    """A header field does not fit, or a needed field is missing."""


def _fields(header: bytes) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos, n = 0, len(header)
    while pos < n:
        if pos + 4 > n:
            raise _Malformed("a header field length is cut")
        (size,) = _U32.unpack_from(header, pos)
        pos += 4
        if pos + size > n:
            raise _Malformed(f"a header field of {size} bytes runs past its header of {n}")
        name, sep, value = header[pos : pos + size].partition(b"=")
        if not sep:
            raise _Malformed("a header field without '='")
        out[name.decode("ascii", errors="replace")] = value
        pos += size
    return out


def _num(fields: dict[str, bytes], name: str, unpack: struct.Struct) -> int:
    raw = fields.get(name)
    if raw is None or len(raw) != unpack.size:
        raise _Malformed(f"field {name!r} missing or of the wrong size")
    value: int = unpack.unpack(raw)[0]
    return value


def _op(fields: dict[str, bytes]) -> int:
    raw = fields.get("op")
    if raw is None or len(raw) != 1:
        raise _Malformed("no op field")
    return raw[0]


def _time(fields: dict[str, bytes]) -> int:
    raw = fields.get("time")
    if raw is None or len(raw) != 8:
        raise _Malformed("field 'time' missing or of the wrong size")
    sec, nsec = _TIME.unpack(raw)
    return int(sec) * 1_000_000_000 + int(nsec)


@dataclass(frozen=True)
class Connection:
    """One connection (publisher of a topic), shaped like rosbags' for the shared reader.

    Attributes:
        id: Connection id.
        topic: Topic name.
        msgtype: Message type, ``pkg/msg/Type``.
        msgcount: Messages read (or indexed) on it.
        definition: The connection header's ``message_definition`` and ``md5sum``.
    """

    id: int
    topic: str
    msgtype: str
    msgcount: int
    definition: MessageDefinition


@dataclass(frozen=True)
class _Record:
    offset: int
    fields: dict[str, bytes]
    data_at: int
    data_len: int

    @property
    def end(self) -> int:
        return self.data_at + self.data_len


_Item = tuple[int, int, int, int]
"""(connection id, time ns, start, end) of a message inside a buffer."""


class Ros1Bag:
    """An open ROS 1 bag's connections and messages (``connections``, ``messages()``).

    Raises:
        LogFormatError: Not a ROS 1 bag 2.0, encrypted, a limit exceeded, or (strict)
            truncation or damage.
    """

    def __init__(self, path: Path, stream: BinaryIO, limits: ReadLimits, damage: Damage) -> None:
        """Index the bag: from its index, else by a linear scan of the intact prefix."""
        self.path, self.stream, self.limits, self.damage = path, stream, limits, damage
        stream.seek(0, 2)
        self.size = stream.tell()
        stream.seek(0)
        if stream.read(len(MAGIC)) != MAGIC:
            raise LogFormatError(f"{path}: not a ROS 1 bag of format 2.0 (bad magic)")
        head = self._record(len(MAGIC))
        if head is None:
            raise LogFormatError(f"{path}: ROS 1 bag is truncated inside its bag header")
        try:
            if _op(head.fields) != _BAG_HEADER:
                raise _Malformed("the first record is not a bag header")
            self.index_pos = _num(head.fields, "index_pos", _U64)
            conns, chunks = (_num(head.fields, k, _U32) for k in ("conn_count", "chunk_count"))
        except _Malformed as err:
            raise LogFormatError(f"{path}: ROS 1 bag header is damaged ({err})") from err
        if head.fields.get("encryptor"):
            raise LogFormatError(f"{path}: encrypted ROS 1 bags are not supported")
        self._start = head.end
        self._conns: dict[int, tuple[str, MessageDefinition]] = {}
        self._counts: dict[int, int] = {}
        self._blocks: list[tuple[int, frozenset[int]]] = []
        if not self._from_index(conns, chunks):
            self._conns, self._counts, self._blocks = {}, {}, []
            self._scan()
        self.connections = [
            Connection(cid, topic, d.msgtype, self._counts.get(cid, 0), d)
            for cid, (topic, d) in sorted(self._conns.items())
        ]

    def _where(self, offset: int, what: str = "record") -> str:
        return f"{self.path}: ROS 1 bag {what} at byte {offset}"

    def _record(self, offset: int) -> _Record | None:
        """The record at ``offset`` (header parsed, data not read); None when cut by EOF.

        Raises:
            LogFormatError: A length over the limits, or a malformed header.
        """
        self.stream.seek(offset)
        raw = self.stream.read(4)
        if len(raw) < 4:
            return None
        (header_len,) = _U32.unpack(raw)
        limit = self.limits.max_record_bytes
        if header_len > limit:
            raise LogFormatError(
                f"{self._where(offset)}: header declares {header_len} bytes, more than the "
                f"limit of {limit} (a damaged or hostile length field)"
            )
        if offset + 8 + header_len > self.size:
            return None
        header = self.stream.read(header_len)
        (data_len,) = _U32.unpack(self.stream.read(4))
        if data_len > limit:
            raise LogFormatError(
                f"{self._where(offset)}: declares {data_len} data bytes, more than the limit "
                f"of {limit} (a damaged or hostile length field)"
            )
        data_at = offset + 8 + header_len
        if data_at + data_len > self.size:
            return None
        try:
            fields = _fields(header)
        except _Malformed as err:
            raise LogFormatError(f"{self._where(offset)}: malformed header ({err})") from err
        return _Record(offset, fields, data_at, data_len)

    def _connection(self, fields: dict[str, bytes], data: bytes) -> None:
        """Register a connection record (raises _Malformed)."""
        cid = _num(fields, "conn", _U32)
        topic = fields.get("topic", b"").decode("utf-8", errors="replace")
        header = _fields(data)
        msgtype = header.get("type")
        if not topic or msgtype is None:
            raise _Malformed("a connection without topic or type")
        text = header.get("message_definition")
        self._conns[cid] = (
            topic,
            MessageDefinition(
                normalize_type(msgtype.decode("utf-8", errors="replace")),
                "ros1msg" if text else "",
                (text or b"").decode("utf-8", errors="replace"),
                header.get("md5sum", b"").decode("ascii", errors="replace"),
            ),
        )

    def _data(self, record: _Record) -> bytes:
        self.stream.seek(record.data_at)
        return self.stream.read(record.data_len)

    # -- index ---------------------------------------------------------------------------

    def _from_index(self, conns: int, chunks: int) -> bool:
        """Read the index at ``index_pos``; False when missing or unreadable."""
        if not self._start <= self.index_pos < self.size:
            return False
        offset = self.index_pos
        ends: list[int] = []
        try:
            for _ in range(conns):
                record = self._record(offset)
                if record is None or _op(record.fields) != _CONNECTION:
                    return False
                self._connection(record.fields, self._data(record))
                offset = record.end
            for _ in range(chunks):
                record = self._record(offset)
                if record is None or _op(record.fields) != _CHUNK_INFO:
                    return False
                pos = _num(record.fields, "chunk_pos", _U64)
                pairs = self._data(record)
                ids = set()
                for k in range(0, len(pairs) - 7, 8):
                    cid, count = struct.unpack_from("<II", pairs, k)
                    self._counts[cid] = self._counts.get(cid, 0) + count
                    ids.add(cid)
                chunk = self._record(pos) if self._start <= pos < offset else None
                if chunk is None or _op(chunk.fields) != _CHUNK or chunk.end > self.index_pos:
                    return False
                if self._blocks and pos < ends[-1]:
                    return False  # chunks out of order or overlapping: not a trustworthy index
                self._blocks.append((pos, frozenset(ids)))
                ends.append(chunk.end)
                offset = record.end
        except _Malformed:
            return False
        return set(self._counts) <= set(self._conns)

    # -- linear scan ---------------------------------------------------------------------

    def _scan(self) -> None:
        offset, broke = self._start, ""
        first, last, total = None, None, 0
        while offset < self.size:
            record = self._record(offset)
            if record is None:
                broke = f"at byte {offset} of {self.size} (a record starting there is cut)"
                break
            if not record.fields and record.data_len == 0:
                broke = f"at byte {offset} of {self.size} (zero bytes from there on)"
                break
            try:
                op = _op(record.fields)
            except _Malformed as err:
                raise LogFormatError(f"{self._where(offset)}: malformed ({err})") from err
            items = ChunkMessages.of([])
            if op == _CHUNK:
                found = self._chunk(record, register=True)
                if found is not None:
                    items = found[1]
                    self._blocks.append((offset, frozenset(np.unique(items.ids).tolist())))
            elif op == _CONNECTION:
                try:
                    self._connection(record.fields, self._data(record))
                except _Malformed as err:
                    raise LogFormatError(f"{self._where(offset)}: malformed ({err})") from err
            elif op == _MSGDATA:
                raise LogFormatError(f"{self._where(offset)}: message data outside a chunk")
            if items.stamps.size:
                low, high = int(items.stamps.min()), int(items.stamps.max())
                first = low if first is None else min(first, low)
                last = high if last is None else max(last, high)
            total += items.stamps.size
            ids, counts = np.unique(items.ids, return_counts=True)
            for cid, count in zip(ids.tolist(), counts.tolist(), strict=True):
                self._counts[cid] = self._counts.get(cid, 0) + count
            offset = record.end
        if not broke and not self._start <= self.index_pos <= offset:
            broke = f"at byte {offset} (its index is missing: the recorder did not close it)"
        elif not broke:
            self.damage.broken("ROS 1 bag index is damaged; scanned the records instead")
        if broke:
            span = 0.0 if first is None or last is None else (last - first) * 1e-9
            self.damage.truncated("ROS 1 bag", broke, total, span)

    # -- chunks and messages -------------------------------------------------------------

    def _chunk(self, record: _Record, register: bool) -> tuple[bytes, ChunkMessages] | None:
        """Decompressed records and message positions of a chunk; None when damaged."""
        where = self._where(record.offset, "chunk")
        try:
            try:
                compression = record.fields["compression"].decode("ascii", errors="replace")
                size = _num(record.fields, "size", _U32)
            except (KeyError, _Malformed) as err:
                raise ChunkDamage(f"bad chunk header ({err})") from err
            data = inflate(self._data(record), compression, size, self.limits, where)
            items = ros1_chunk_messages(data)
            return data, ChunkMessages.of(self._inner(data, register)) if items is None else items
        except ChunkDamage as err:
            self.damage.chunk("ROS 1 bag chunk", record.offset, str(err))
            return None

    def _inner(self, data: bytes, register: bool) -> list[_Item]:
        """Message positions in decompressed chunk records (connections registered).

        Raises:
            ChunkDamage: A record does not fit in the chunk or is malformed.
        """
        items: list[_Item] = []
        pos, n = 0, len(data)
        try:
            while pos < n:
                if pos + 4 > n:
                    raise _Malformed(f"a record at chunk byte {pos} is cut")
                (header_len,) = _U32.unpack_from(data, pos)
                if pos + 8 + header_len > n:
                    raise _Malformed(f"a record at chunk byte {pos} runs past the chunk")
                fields = _fields(data[pos + 4 : pos + 4 + header_len])
                (data_len,) = _U32.unpack_from(data, pos + 4 + header_len)
                start = pos + 8 + header_len
                end = start + data_len
                if end > n:
                    raise _Malformed(f"the data at chunk byte {start} runs past the chunk")
                op = _op(fields)
                if op == _MSGDATA:
                    items.append((_num(fields, "conn", _U32), _time(fields), start, end))
                elif op == _CONNECTION and register:
                    self._connection(fields, data[start:end])
                pos = end
        except _Malformed as err:
            raise ChunkDamage(str(err)) from err
        return items

    def messages(
        self, connections: Collection[Connection] = ()
    ) -> Iterator[tuple[Connection, int, bytes]]:
        """``(connection, time ns, raw message)`` of the given connections, in file order.

        Raises:
            LogFormatError: The file changed while read, or (strict) a damaged chunk.
        """
        by_id = {c.id: c for c in connections or self.connections}
        wanted = np.fromiter(by_id, dtype=np.int64, count=len(by_id))
        for offset, ids in self._blocks:
            if ids.isdisjoint(by_id) or offset in self.damage.dropped:
                continue
            record = self._record(offset)
            if record is None:
                raise LogFormatError(f"{self._where(offset)}: the file changed while read")
            found = self._chunk(record, register=False)
            if found is None:
                continue
            data, items = found
            keep = np.isin(items.ids, wanted)
            if not keep.all():
                items = ChunkMessages(*(column[keep] for column in items))
            for cid, stamp, start, end in zip(
                items.ids.tolist(),
                items.stamps.tolist(),
                items.starts.tolist(),
                items.ends.tolist(),
                strict=True,
            ):
                yield by_id[cid], stamp, data[start:end]

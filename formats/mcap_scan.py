"""MCAP files read record by record: summary-indexed when intact, a linear scan otherwise.

An intact file is read through its summary (channels, statistics, chunk indexes); every
chunk read is checked against its stored CRC (``uncompressed_crc``, CRC32 of the
decompressed records; zero means the writer stored none) and a damaged chunk is dropped with
a warning naming its byte offset. A file without a usable summary (the recorder stopped
early, or the summary is damaged) is scanned record by record from the start, without
seeking ahead, up to the first record that is incomplete or invalid: the intact prefix is
used and a warning says how much it holds (or, strict, the file is refused). Every length is
checked against the file size and :class:`~formats.limits.ReadLimits` before anything is
read, and chunks are decompressed with a cap. Messages come in file order.

A chunk made only of message records is parsed in bulk
(:func:`formats.chunk_records.mcap_chunk_messages`); any other, by a loop of one
``unpack_from`` per message record and the per-record code (:meth:`McapFile._record`) for
everything else, which gives every error message.
"""

from __future__ import annotations

import itertools
import struct
import zlib
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, BinaryIO

import numpy as np

from formats.chunk_records import ChunkMessages, mcap_chunk_messages
from formats.errors import LogFormatError
from formats.limits import ChunkDamage, Damage, ReadLimits, inflate
from formats.msgdefs import MessageDefinition, from_schema

if TYPE_CHECKING:
    from pathlib import Path

__all__ = ["MAGIC", "Channel", "McapFile"]

MAGIC = b"\x89MCAP0\r\n"
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_CHUNK_INDEX, _STATISTICS, _DATA_END = 0x08, 0x0B, 0x0F
_PRIVATE = 0x80  # opcodes from here on are private records (the MCAP specification)
_PREFIX = struct.Struct("<BQ")
_FOOTER_BYTES = 9 + 20
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_MESSAGE_START = struct.Struct("<BQHIQ")  # opcode, length, channel id, sequence, log time
_DATA_AT = 9 + _MESSAGE_HEAD.size  # a message record's data, from the record's start
_MAX_NS = (1 << 63) - 1  # times are int64 nanoseconds at I/O (up to the year 2262)


class _Short(Exception):  # noqa: N818 - internal signal
    """A field does not fit in its record."""


class _Cursor:
    """Little-endian fields of one record's content."""

    def __init__(self, data: bytes | memoryview) -> None:
        self.data, self.pos = data, 0

    def take(self, n: int) -> bytes:
        end = self.pos + n
        if end > len(self.data):
            raise _Short(f"a field of {n} bytes at {self.pos} runs past the record")
        out = bytes(self.data[self.pos : end])
        self.pos = end
        return out

    def u16(self) -> int:
        value: int = _U16.unpack(self.take(2))[0]
        return value

    def u32(self) -> int:
        value: int = _U32.unpack(self.take(4))[0]
        return value

    def u64(self) -> int:
        value: int = _U64.unpack(self.take(8))[0]
        return value

    def text(self) -> str:
        return self.take(self.u32()).decode("utf-8", errors="replace")

    def pairs(self) -> dict[int, int]:
        """A ``map<uint16, uint64>``."""
        inner = _Cursor(self.take(self.u32()))
        out: dict[int, int] = {}
        while inner.pos < len(inner.data):
            key = inner.u16()
            out[key] = inner.u64()
        return out


@dataclass(frozen=True)
class Channel:
    """One MCAP channel.

    Attributes:
        id: Channel id.
        topic: Topic name.
        encoding: Message encoding (``cdr``, ``json``).
        schema: Schema name (message type), or ``unknown``.
        schema_encoding: Schema encoding (``ros2msg``, ``ros2idl``, ``jsonschema``, ...).
        schema_text: Schema data as text (the message definition).
    """

    id: int
    topic: str
    encoding: str
    schema: str
    schema_encoding: str = ""
    schema_text: str = ""

    @property
    def definition(self) -> MessageDefinition:
        """The schema's message definition (see :func:`formats.msgdefs.from_schema`)."""
        return from_schema(self.schema, self.schema_encoding, self.schema_text)


@dataclass(frozen=True)
class _Block:
    """A chunk (or a message outside chunks) to read: where and which channels it holds."""

    offset: int
    length: int
    channels: frozenset[int] | None  # None: not known (read it)
    chunk: bool


_Item = tuple[int, int, int, int]
"""(channel id, log time ns, start, end) of a message inside a buffer."""


class McapFile:
    """An open MCAP file's channels, message counts and messages.

    Raises:
        LogFormatError: Not an MCAP file, a limit exceeded, or (strict) truncation/damage.
    """

    def __init__(self, path: Path, stream: BinaryIO, limits: ReadLimits, damage: Damage) -> None:
        """Index the file: from its summary, else by a linear scan of the intact prefix."""
        self.path, self.stream, self.limits, self.damage = path, stream, limits, damage
        stream.seek(0, 2)
        self.size = stream.tell()
        stream.seek(0)
        if stream.read(8) != MAGIC:
            raise LogFormatError(f"{path}: not an MCAP file (bad magic)")
        self.channels: dict[int, Channel] = {}
        self.counts: dict[int, int] = {}
        self.blocks: list[_Block] = []
        self._schemas: dict[int, tuple[str, str, str]] = {}
        self._pending: dict[int, tuple[str, str, int]] = {}
        if not self._from_summary():
            self._reset()
            self._scan()

    def _reset(self) -> None:
        self.channels, self.counts, self.blocks = {}, {}, []
        self._schemas, self._pending = {}, {}

    def _where(self, offset: int, what: str = "record") -> str:
        return f"{self.path}: MCAP {what} at byte {offset}"

    def _read_at(self, offset: int, n: int) -> bytes:
        self.stream.seek(offset)
        return self.stream.read(n)

    def _register(self, opcode: int, content: bytes | memoryview) -> None:
        """Take a schema or channel record (raises _Short when malformed)."""
        cur = _Cursor(content)
        if opcode == _SCHEMA:
            sid = cur.u16()
            name, encoding = cur.text(), cur.text()
            self._schemas[sid] = (name, encoding, cur.text())
            return
        cid, sid = cur.u16(), cur.u16()
        topic, encoding = cur.text(), cur.text()
        cur.take(cur.u32())  # metadata
        self._pending[cid] = (topic, encoding, sid)

    def _finish_channels(self) -> None:
        for cid, (topic, encoding, sid) in self._pending.items():
            name, kind, text = self._schemas.get(sid, ("unknown", "", ""))
            self.channels[cid] = Channel(cid, topic, encoding, name, kind, text)

    # -- summary -------------------------------------------------------------------------

    def _from_summary(self) -> bool:
        """Index from the summary; False when there is none or it is unusable."""
        size = self.size
        if size < 8 + _FOOTER_BYTES + 8 or self._read_at(size - 8, 8) != MAGIC:
            return False  # no footer: the scan tells truncation from damage
        footer_at = size - 8 - _FOOTER_BYTES
        footer = self._read_at(footer_at, _FOOTER_BYTES)
        opcode, length = _PREFIX.unpack_from(footer)
        if opcode != _FOOTER or length != 20:
            self.damage.broken(f"MCAP footer at byte {footer_at} is damaged; scanned the records")
            return False
        start, _, crc = struct.unpack_from("<QQI", footer, 9)
        if start == 0:
            return False  # written without a summary: the scan reads it all
        if not 8 <= start <= footer_at or footer_at - start > self.limits.max_record_bytes:
            self.damage.broken(
                f"MCAP summary offset {start} is out of range; scanned the records instead"
            )
            return False
        summary = self._read_at(start, footer_at - start)
        if crc and zlib.crc32(footer[:-4], zlib.crc32(summary)) != crc:
            self.damage.broken("MCAP summary fails its CRC check; scanned the records instead")
            return False
        try:
            ok = self._parse_summary(summary, start)
        except _Short as err:
            self.damage.broken(f"MCAP summary is damaged ({err}); scanned the records instead")
            return False
        self._finish_channels()
        return ok and set(self.counts) <= set(self.channels)

    def _parse_summary(self, summary: bytes, data_end: int) -> bool:
        cur = _Cursor(summary)
        have_stats, message_count = False, 0
        while cur.pos < len(summary):
            opcode, length = _PREFIX.unpack(cur.take(9))
            body = _Cursor(cur.take(length))
            if opcode in {_SCHEMA, _CHANNEL}:
                self._register(opcode, body.data)
            elif opcode == _STATISTICS:
                have_stats = True
                message_count = body.u64()
                body.take(2 + 4 * 4 + 16)
                self.counts = body.pairs()
            elif opcode == _CHUNK_INDEX:
                body.take(16)
                offset, chunk_length = body.u64(), body.u64()
                channels = frozenset(body.pairs())
                self._check_chunk(offset, chunk_length, data_end)
                self.blocks.append(_Block(offset, chunk_length, channels or None, chunk=True))
        if not have_stats or (message_count and not self.blocks):
            return False  # no counts, or messages outside chunks: the scan finds them
        self.blocks.sort(key=lambda b: b.offset)
        for before, after in itertools.pairwise(self.blocks):
            if after.offset < before.offset + before.length:
                raise _Short(f"its chunk indexes overlap at byte {after.offset}")
        return True

    def _check_chunk(self, offset: int, length: int, data_end: int) -> None:
        if length > self.limits.max_record_bytes + 9:
            raise LogFormatError(
                f"{self._where(offset, 'chunk')}: the summary gives it {length} bytes, more "
                f"than the limit of {self.limits.max_record_bytes}"
            )
        head = self._read_at(offset, 9) if offset >= 8 and offset + length <= data_end else b""
        if len(head) != 9 or _PREFIX.unpack(head) != (_CHUNK, length - 9):
            raise _Short(f"its chunk index points at byte {offset}, where no such chunk is")

    # -- linear scan ---------------------------------------------------------------------

    def _scan(self) -> None:
        """Index the records from the start up to the end of data or the first break."""
        offset, size, broke = 8, self.size, ""
        first, last, total = None, None, 0
        while True:
            head = self._read_at(offset, 9)
            if len(head) < 9:
                broke = f"at byte {offset} of {size} (it ends without a footer)"
                break
            opcode, length = _PREFIX.unpack(head)
            if opcode == 0:
                broke = f"at byte {offset} of {size} (invalid record, opcode 0)"
                break
            if length > self.limits.max_record_bytes:
                raise LogFormatError(
                    f"{self._where(offset)}: declares {length} bytes, more than the limit of "
                    f"{self.limits.max_record_bytes} (a damaged or hostile length field)"
                )
            end = offset + 9 + length
            if end > size:
                broke = f"at byte {offset} of {size} (a record of {9 + length} bytes starts there)"
                break
            if opcode in {_DATA_END, _FOOTER}:
                if self._read_at(size - 8, 8) != MAGIC:
                    broke = f"at byte {size} of {size} (in its summary, after all the data)"
                break
            items = ChunkMessages.of([])
            if opcode in {_SCHEMA, _CHANNEL}:
                try:
                    self._register(opcode, self.stream.read(length))
                except _Short as err:
                    raise LogFormatError(f"{self._where(offset)}: malformed ({err})") from err
            elif opcode == _MESSAGE:
                body = self.stream.read(min(length, _MESSAGE_HEAD.size))
                if len(body) < _MESSAGE_HEAD.size:
                    raise LogFormatError(f"{self._where(offset, 'message')}: too short")
                cid, _, log_time, _ = _MESSAGE_HEAD.unpack(body)
                if log_time > _MAX_NS:
                    raise LogFormatError(
                        f"{self._where(offset, 'message')}: log time {log_time} ns is beyond "
                        "the int64 range (a damaged time field)"
                    )
                items = ChunkMessages.of([(cid, log_time, 0, 0)])
                self.blocks.append(_Block(offset, 9 + length, frozenset([cid]), chunk=False))
            elif opcode == _CHUNK:
                found = self._chunk(offset, self.stream.read(length), register=True)
                if found is not None:
                    items = found[1]
                    cids = frozenset(np.unique(items.ids).tolist())
                    self.blocks.append(_Block(offset, 9 + length, cids, chunk=True))
            elif _DATA_END < opcode < _PRIVATE:
                # No official record has this opcode (0x80 and up are private records, which
                # a reader skips): most likely a chunk whose opcode byte is damaged.
                self.damage.chunk(
                    "MCAP record",
                    offset,
                    f"unknown opcode 0x{opcode:02x}, {9 + length} bytes skipped: a chunk whose "
                    "opcode is damaged?",
                )
            if items.stamps.size:
                low, high = int(items.stamps.min()), int(items.stamps.max())
                first = low if first is None else min(first, low)
                last = high if last is None else max(last, high)
            total += items.stamps.size
            ids, counts = np.unique(items.ids, return_counts=True)
            for cid, count in zip(ids.tolist(), counts.tolist(), strict=True):
                self.counts[cid] = self.counts.get(cid, 0) + count
            offset = end
        self._finish_channels()
        if broke:
            span = 0.0 if first is None or last is None else (last - first) * 1e-9
            self.damage.truncated("MCAP file", broke, total, span)

    # -- chunks and messages -------------------------------------------------------------

    def _chunk(
        self, offset: int, content: bytes | memoryview, register: bool
    ) -> tuple[bytes, ChunkMessages] | None:
        """Decompressed records and message positions of a chunk; None when damaged."""
        where = self._where(offset, "chunk")
        try:
            try:
                cur = _Cursor(content)
                cur.take(16)
                size, crc = cur.u64(), cur.u32()
                compression = cur.text()
                records = cur.take(cur.u64())
                if cur.pos != len(content):
                    raise _Short("its records do not fill the chunk")
            except _Short as err:
                raise ChunkDamage(str(err)) from err
            data = inflate(records, compression, size, self.limits, where)
            if crc == 0:
                self.damage.unchecked.add(offset)
            elif (actual := zlib.crc32(data)) != crc:
                raise ChunkDamage(f"CRC mismatch: stored {crc:#010x}, computed {actual:#010x}")
            items = mcap_chunk_messages(data)  # None unless all are messages: none to register
            return data, ChunkMessages.of(self._inner(data, register)) if items is None else items
        except ChunkDamage as err:
            self.damage.chunk("MCAP chunk", offset, str(err))
            return None

    def _inner(self, data: bytes, register: bool) -> list[_Item]:
        """Message positions in decompressed chunk records (schemas/channels registered).

        A well-formed message record is read by one ``unpack_from`` (the hot loop); any
        other record, or a message record :meth:`_record` would refuse, goes through
        :meth:`_record`, which gives every error.

        Raises:
            ChunkDamage: A record does not fit in the chunk.
        """
        items: list[_Item] = []
        append = items.append
        unpack = _MESSAGE_START.unpack_from
        pos, n = 0, len(data)
        last = n - _MESSAGE_START.size  # a message record's fixed fields fit from here down
        view = memoryview(data)
        while pos < n:
            if pos <= last:
                opcode, length, cid, _, log_time = unpack(data, pos)
                end = pos + 9 + length
                if (
                    opcode == _MESSAGE
                    and length >= _MESSAGE_HEAD.size
                    and end <= n
                    and log_time <= _MAX_NS
                ):
                    append((cid, log_time, pos + _DATA_AT, end))
                    pos = end
                    continue
            pos = self._record(data, view, pos, items, register)
        return items

    def _record(
        self, data: bytes, view: memoryview, pos: int, items: list[_Item], register: bool
    ) -> int:
        """Read the chunk record at ``pos`` (message positions into ``items``); its end.

        Raises:
            ChunkDamage: The record does not fit in the chunk or is malformed.
        """
        n = len(data)
        if pos + 9 > n:
            raise ChunkDamage(f"a record header at chunk byte {pos} is cut")
        opcode, length = _PREFIX.unpack_from(data, pos)
        start: int = pos + 9
        end: int = start + length
        if end > n:
            raise ChunkDamage(f"a record at chunk byte {pos} runs past the chunk")
        if opcode == _MESSAGE:
            if length < _MESSAGE_HEAD.size:
                raise ChunkDamage(f"a message at chunk byte {pos} is too short")
            cid, _, log_time, _ = _MESSAGE_HEAD.unpack_from(data, start)
            if log_time > _MAX_NS:
                raise ChunkDamage(
                    f"a message at chunk byte {pos} has log time {log_time} ns, beyond the "
                    "int64 range"
                )
            items.append((cid, log_time, start + _MESSAGE_HEAD.size, end))
        elif register and opcode in {_SCHEMA, _CHANNEL}:
            try:
                self._register(opcode, view[start:end])
            except _Short as err:
                raise ChunkDamage(f"malformed record at chunk byte {pos} ({err})") from err
        return end

    def messages(self, wanted: Collection[int]) -> Iterator[tuple[int, int, bytes]]:
        """``(channel id, log time ns, data)`` of the wanted channels, in file order.

        Raises:
            LogFormatError: The file changed while read, or (strict) a damaged chunk.
        """
        chosen = np.fromiter(wanted, dtype=np.int64, count=len(wanted))
        for block in self.blocks:
            if block.channels is not None and block.channels.isdisjoint(wanted):
                continue
            if block.offset in self.damage.dropped:
                continue
            raw = self._read_at(block.offset, block.length)
            if len(raw) != block.length:
                raise LogFormatError(f"{self._where(block.offset)}: the file changed while read")
            if not block.chunk:
                cid, _, log_time, _ = _MESSAGE_HEAD.unpack_from(raw, 9)
                yield cid, log_time, raw[9 + _MESSAGE_HEAD.size :]
                continue
            found = self._chunk(block.offset, memoryview(raw)[9:], register=False)
            if found is None:
                continue
            data, items = found
            keep = np.isin(items.ids, chosen)
            if not keep.all():
                items = ChunkMessages(*(column[keep] for column in items))
            for cid, log_time, start, end in zip(
                items.ids.tolist(),
                items.stamps.tolist(),
                items.starts.tolist(),
                items.ends.tolist(),
                strict=True,
            ):
                yield cid, log_time, data[start:end]

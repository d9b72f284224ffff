"""The rows of a ROS 2 bag's ``messages`` table read from the sqlite file's leaf pages.

sqlite's own reader walks a table from its root through the b-tree's interior pages, which
a growing table keeps rewriting near the END of the file: a cut file loses them and with
them every row, though most leaf pages are intact. Here the file is read page by page (one
page in memory at a time) in the sqlite file format
(https://www.sqlite.org/fileformat2.html): every table leaf page (type ``0x0D``) whose cells
are rows shaped like rosbag2's ``messages`` table ``(id, topic_id, timestamp, data)`` is
read; pages of the other tables (known from their root pages in ``sqlite_master``) are
skipped. A row whose payload spills to overflow pages is kept when its overflow chain is in
the file, else dropped; a cell that cannot be decoded is dropped. Rows are deduplicated by
row id (a stale copy on a free page loses to the first one read).

:func:`header_problem` tells from the file's 100-byte header whether it is cut short, and
:func:`whole_pages` copies its whole pages (what sqlite can still open).
"""

from __future__ import annotations

from array import array
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np
import numpy.typing as npt

from formats.errors import LogFormatError
from formats.ros2_storage import SQLITE_MAGIC

__all__ = ["LeafScan", "header_problem", "read_rows", "scan_message_leaves", "whole_pages"]

_HEADER = 100
_TABLE_LEAF = 0x0D
_TABLE_INTERIOR = 0x05


class _CellError(ValueError):
    """A cell that cannot be decoded (damaged page or missing overflow page)."""


def _varint(buf: bytes, pos: int) -> tuple[int, int]:
    """A sqlite varint at ``pos`` of ``buf``: (value, position after it)."""
    value = 0
    for i in range(9):
        if pos + i >= len(buf):
            raise _CellError("varint past the end of the page")
        byte = buf[pos + i]
        if i == 8:
            return (value << 8) | byte, pos + 9
        value = (value << 7) | (byte & 0x7F)
        if byte < 0x80:
            return value, pos + i + 1
    raise _CellError("unreachable")  # pragma: no cover


_INT_SIZES = {1: 1, 2: 2, 3: 3, 4: 4, 5: 6, 6: 8}


def _value_size(serial: int) -> int:
    if serial in _INT_SIZES:
        return _INT_SIZES[serial]
    if serial == 7:
        return 8
    if serial >= 12:
        return (serial - 12) // 2
    if serial in {0, 8, 9}:
        return 0
    raise _CellError(f"reserved serial type {serial}")


def _int(serial: int, raw: bytes) -> int:
    if serial == 8:
        return 0
    if serial == 9:
        return 1
    return int.from_bytes(raw, "big", signed=True)


def _message_fields(payload: bytes, rowid: int) -> tuple[int, int, bytes]:
    """(topic id, timestamp ns, data) of a ``messages`` record, else :class:`_CellError`."""
    size, pos = _varint(payload, 0)
    serials = []
    while pos < size:
        serial, pos = _varint(payload, pos)
        serials.append(serial)
    ints = {0, 1, 2, 3, 4, 5, 6, 8, 9}
    if (
        len(serials) != 4
        or serials[0] not in ints
        or serials[1] not in ints - {0}
        or serials[2] not in ints - {0}
        or serials[3] < 12
        or serials[3] % 2
    ):
        raise _CellError("not a messages row")
    values: list[bytes] = []
    pos = size
    for serial in serials:
        end = pos + _value_size(serial)
        if end > len(payload):
            raise _CellError("record longer than its payload")
        values.append(payload[pos:end])
        pos = end
    if serials[0] != 0 and _int(serials[0], values[0]) != rowid:
        raise _CellError("id is not the row id")
    return _int(serials[1], values[1]), _int(serials[2], values[2]), values[3]


@dataclass(frozen=True)
class LeafScan:
    """Every readable ``messages`` row of a file, ordered by (timestamp, row id).

    Attributes:
        stamps: Timestamps (ns).
        rowids: Row ids.
        topics: Topic ids.
        pages: Page number of each row's cell.
        cells: Cell index of each row on its page.
        dropped: Cells of message pages that could not be read (damaged, or their overflow
            pages lie past the end of the file).
    """

    stamps: npt.NDArray[np.int64]
    rowids: npt.NDArray[np.int64]
    topics: npt.NDArray[np.int64]
    pages: npt.NDArray[np.int64]
    cells: npt.NDArray[np.int64]
    dropped: int


class PageFile:
    """The whole pages of a sqlite file, read one at a time."""

    def __init__(self, stream: BinaryIO, size: int) -> None:
        """Read pages of ``stream`` (``size`` bytes long; a cut last page is left out)."""
        stream.seek(0)
        head = stream.read(_HEADER)
        raw_size = int.from_bytes(head[16:18], "big")
        self.page_size = 65536 if raw_size == 1 else raw_size
        self.usable = self.page_size - head[20]
        self.count = size // self.page_size
        self._stream = stream

    def page(self, number: int) -> bytes:
        """Page ``number`` (1-based); :class:`_CellError` past the end of the file."""
        if not 1 <= number <= self.count:
            raise _CellError(f"page {number} is not in the file")
        self._stream.seek((number - 1) * self.page_size)
        return self._stream.read(self.page_size)

    def cell_payload(self, page: bytes, number: int, index: int) -> tuple[int, bytes]:
        """(row id, whole payload) of cell ``index`` of table leaf ``page``."""
        base = _HEADER if number == 1 else 0
        pointer = base + 8 + 2 * index
        offset = int.from_bytes(page[pointer : pointer + 2], "big")
        if not base + 8 <= offset < self.usable:
            raise _CellError("cell pointer outside the page")
        length, pos = _varint(page, offset)
        rowid, pos = _varint(page, pos)
        usable = self.usable
        most = usable - 35
        if length <= most:
            local = length
        else:
            least = (usable - 12) * 32 // 255 - 23
            local = least + (length - least) % (usable - 4)
            local = local if local <= most else least
        if pos + local > usable:
            raise _CellError("cell longer than its page")
        parts = [page[pos : pos + local]]
        left = length - local
        if left:
            pos += local
            following = int.from_bytes(page[pos : pos + 4], "big")
            seen = 0
            while left > 0:
                seen += 1
                if following == 0 or seen > self.count:
                    raise _CellError("overflow chain ends early")
                spill = self.page(following)
                chunk = spill[4 : 4 + min(left, usable - 4)]
                parts.append(chunk)
                left -= len(chunk)
                following = int.from_bytes(spill[:4], "big")
        return rowid, b"".join(parts)

    def leaf_cells(self, page: bytes, number: int) -> int:
        """Cells on ``page`` when it is a table leaf, else 0."""
        base = _HEADER if number == 1 else 0
        if page[base] != _TABLE_LEAF:
            return 0
        cells = int.from_bytes(page[base + 3 : base + 5], "big")
        return cells if base + 8 + 2 * cells <= self.usable else 0

    def message(self, number: int, page: bytes, index: int) -> tuple[int, int, int, bytes]:
        """(row id, topic id, timestamp ns, data) of cell ``index`` of leaf ``page``."""
        rowid, payload = self.cell_payload(page, number, index)
        topic, stamp, data = _message_fields(payload, rowid)
        return rowid, topic, stamp, data


def _other_pages(pages: PageFile, roots: Collection[int]) -> set[int]:
    """Pages reachable from the root pages ``roots`` of the tables other than ``messages``."""
    seen: set[int] = set()
    todo = list(roots)
    while todo:
        number = todo.pop()
        if number in seen or not 1 <= number <= pages.count:
            continue
        seen.add(number)
        page = pages.page(number)
        base = _HEADER if number == 1 else 0
        if page[base] not in {_TABLE_INTERIOR, 0x02}:  # table or index interior
            continue
        cells = int.from_bytes(page[base + 3 : base + 5], "big")
        todo.append(int.from_bytes(page[base + 8 : base + 12], "big"))
        for i in range(min(cells, (pages.usable - base - 12) // 2)):
            pointer = base + 12 + 2 * i
            offset = int.from_bytes(page[pointer : pointer + 2], "big")
            if offset + 4 <= pages.usable:
                todo.append(int.from_bytes(page[offset : offset + 4], "big"))
    return seen


def scan_message_leaves(stream: BinaryIO, size: int, other_roots: Collection[int]) -> LeafScan:
    """Find every readable ``messages`` row of a sqlite file (``size`` bytes of ``stream``).

    Args:
        stream: The file, opened for binary reading.
        size: Its size in bytes.
        other_roots: Root pages of the tables and indexes other than ``messages`` (from
            ``sqlite_master``; empty when unknown): their pages are not scanned.
    """
    pages = PageFile(stream, size)
    skip = _other_pages(pages, other_roots)
    columns = [array("q") for _ in range(5)]  # row id, timestamp, topic, page, cell
    dropped = 0
    for number in range(2, pages.count + 1):
        if number in skip:
            continue
        page = pages.page(number)
        cells = pages.leaf_cells(page, number)
        messages_page = False
        bad = 0
        for index in range(cells):
            try:
                rowid, topic, stamp, _ = pages.message(number, page, index)
            except _CellError:
                bad += 1
                continue
            messages_page = True
            for column, value in zip(columns, (rowid, stamp, topic, number, index), strict=True):
                column.append(value)
        if messages_page:
            dropped += bad
    rowids, stamps, topics, numbers, cells_at = (np.frombuffer(c, dtype=np.int64) for c in columns)
    _, first = np.unique(rowids, return_index=True)  # a row id seen again: the first copy
    order = first[np.lexsort((rowids[first], stamps[first]))]
    return LeafScan(
        stamps=stamps[order],
        rowids=rowids[order],
        topics=topics[order],
        pages=numbers[order],
        cells=cells_at[order],
        dropped=dropped,
    )


def read_rows(
    stream: BinaryIO, size: int, scan: LeafScan, topics: Collection[int]
) -> Iterator[tuple[int, int, int, bytes]]:
    """(timestamp ns, row id, topic id, data) of the scanned rows on ``topics``, in order."""
    pages = PageFile(stream, size)
    wanted = np.isin(scan.topics, np.fromiter(topics, dtype=np.int64))
    cached, page = 0, b""
    for i in np.flatnonzero(wanted):
        number = int(scan.pages[i])
        if number != cached:
            cached, page = number, pages.page(number)
        rowid, topic, stamp, data = pages.message(number, page, int(scan.cells[i]))
        yield stamp, rowid, topic, data


def _page_size(head: bytes) -> int:
    size = int.from_bytes(head[16:18], "big")
    return 65536 if size == 1 else size


def header_problem(db: Path) -> str | None:
    """Why ``db`` is truncated according to its own header, or None.

    Raises:
        LogFormatError: Not a sqlite database, or shorter than its header.
    """
    try:
        with db.open("rb") as stream:
            head = stream.read(_HEADER)
        size = db.stat().st_size
    except OSError as err:
        raise LogFormatError(f"{db}: cannot open sqlite database ({err.strerror or err})") from err
    if not head.startswith(SQLITE_MAGIC):
        raise LogFormatError(f"{db}: not a sqlite database (a ROS 2 sqlite3 storage file)")
    if len(head) < _HEADER:
        raise LogFormatError(f"{db}: truncated sqlite database ({size} bytes, no full header)")
    page = _page_size(head)
    if page < 512 or page & (page - 1):
        raise LogFormatError(f"{db}: damaged sqlite database (page size {page})")
    if size % page:
        return f"{size} bytes, not a whole number of {page}-byte pages"
    declared = int.from_bytes(head[28:32], "big")
    if declared and head[24:28] == head[92:96] and size < declared * page:
        return f"{size} bytes of the {declared * page} its header declares"
    return None


def whole_pages(db: Path, target: Path) -> None:
    """Copy the whole pages of ``db`` to ``target`` (a cut last page is left out)."""
    with db.open("rb") as source, target.open("wb") as out:
        head = source.read(_HEADER)
        page = _page_size(head)
        source.seek(0)
        left = db.stat().st_size // page * page
        while left > 0:
            block = source.read(min(left, 1 << 20))
            if not block:
                break
            out.write(block)
            left -= len(block)

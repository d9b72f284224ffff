"""Byte layouts of serialized ROS messages, and one structured dtype for a topic's payloads.

:func:`measure` walks one payload of a standard type (rosbags' fixed store's field
definitions) the way rosbags' deserializers do and records where every fixed-size number
sits. A topic whose payloads all have the same length and identical bytes outside those
numbers (encapsulation header, padding, string lengths and text, sequence counts) has one
layout: :func:`records` views all payloads at once through one numpy structured dtype.

- CDR (ROS 2): a 4-byte encapsulation header (``00 01`` little-endian, ``00 00``
  big-endian); each number aligned to its size (at most 8), strings (uint32 length with the
  NUL, then the bytes) and sequence counts to 4, alignment measured from after the header;
  up to 3 bytes of trailing padding.
- ROS 1: packed little-endian, strings without NUL, no alignment; every byte consumed.

Anything the walk does not accept (truncated, a bad string, an unknown type) gives None:
the topic is then decoded message by message by rosbags, which says what is wrong.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from formats.msgdefs import typestore

if TYPE_CHECKING:
    from formats.payloads import Payloads

__all__ = ["Field", "Layout", "measure", "records"]

_SIZES = {
    "bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
    "int32": 4, "uint32": 4, "int64": 8, "uint64": 8, "float32": 4, "float64": 8,
}  # fmt: skip
_CODES = {
    "bool": "?", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1", "int16": "i2",
    "uint16": "u2", "int32": "i4", "uint32": "u4", "int64": "i8", "uint64": "u8",
    "float32": "f4", "float64": "f8",
}  # fmt: skip
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4  # rosbags Nodetype values
_CHUNK_ROWS = 1 << 15


@dataclass(frozen=True)
class Field:
    """A fixed-size number (or a run of them) inside a payload.

    Attributes:
        offset: Bytes from the start of the payload (the CDR header included).
        base: ROS base type (``float64``, ``uint32``, ...).
        count: Elements (1 for a scalar; the length of an array or sequence).
        scalar: A single number (not an array or sequence).
    """

    offset: int
    base: str
    count: int
    scalar: bool


@dataclass(frozen=True)
class Layout:
    """Where the values of one payload sit.

    Attributes:
        size: Payload length (bytes).
        big: Big-endian numbers (CDR ``00 00`` header).
        fields: Numbers by dotted path (``header.stamp.sec``, ``position``); a fixed
            array of messages gives ``path.0.x`` and so on.
        strings: Strings by dotted path; a string array or sequence gives a tuple.
        fixed: Byte ranges ``(start, stop)`` that are not numbers: identical in every
            payload of the same layout.
    """

    size: int
    big: bool
    fields: Mapping[str, Field]
    strings: Mapping[str, str | tuple[str, ...]]
    fixed: tuple[tuple[int, int], ...]

    def sequence(self, path: str) -> int:
        """Elements of the numeric sequence or array at ``path`` (0 when absent)."""
        found = self.fields.get(path)
        return 0 if found is None else found.count


class _Bad(Exception):  # noqa: N818 - internal signal: the walk does not accept the payload
    pass


class _Walk:
    def __init__(self, raw: bytes, ros: int) -> None:
        self.raw, self.ros, self.store = raw, ros, typestore(ros)
        self.base = 4 if ros == 2 else 0
        self.pos = self.base
        self.big = False
        if ros == 2:
            if len(raw) < 4 or raw[:2] not in {b"\x00\x00", b"\x00\x01"}:
                raise _Bad
            self.big = raw[1] == 0
        self.uint32 = struct.Struct(">I" if self.big else "<I")
        self.fields: dict[str, Field] = {}
        self.strings: dict[str, str | tuple[str, ...]] = {}
        self.numbers: list[tuple[int, int]] = []

    def align(self, size: int) -> None:
        if self.ros == 2:
            size = min(size, 8)
            self.pos = self.base + ((self.pos - self.base + size - 1) & -size)

    def count(self) -> int:
        self.align(4)
        if self.pos + 4 > len(self.raw):
            raise _Bad
        (value,) = self.uint32.unpack_from(self.raw, self.pos)
        self.pos += 4
        return int(value)

    def string(self) -> str:
        length = self.count()
        end = self.pos + length
        if end > len(self.raw):
            raise _Bad
        if self.ros == 2:
            if length < 1 or self.raw[end - 1] != 0:
                raise _Bad
            text = self.raw[self.pos : end - 1]
        else:
            text = self.raw[self.pos : end]
        self.pos = end
        try:
            return text.decode()
        except UnicodeDecodeError as err:
            raise _Bad from err

    def numbers_of(self, path: str, base: str, count: int, *, scalar: bool) -> None:
        size = _SIZES[base]
        if count:
            self.align(size)
        end = self.pos + size * count
        if end > len(self.raw):
            raise _Bad
        self.fields[path] = Field(self.pos, base, count, scalar)
        if count:
            self.numbers.append((self.pos, end))
        self.pos = end

    def message(self, msgtype: str, prefix: str) -> None:
        if msgtype not in self.store.fielddefs:
            raise _Bad
        for name, desc in self.store.fielddefs[msgtype][1]:
            self.node(f"{prefix}{name}", desc)

    def node(self, path: str, desc: Any) -> None:
        kind, args = int(desc[0]), desc[1]
        if kind == _NAME:
            self.message(str(args), f"{path}.")
        elif kind == _BASE and args[0] == "string":
            self.strings[path] = self.string()
        elif kind == _BASE:
            self.numbers_of(path, str(args[0]), 1, scalar=True)
        elif kind in (_ARRAY, _SEQUENCE):
            sub, length = args
            n = int(length) if kind == _ARRAY else self.count()
            if kind == _SEQUENCE and n > int(self.store.max_sequence_length):
                raise _Bad
            if int(sub[0]) == _BASE and sub[1][0] == "string":
                self.strings[path] = tuple(self.string() for _ in range(n))
            elif int(sub[0]) == _BASE:
                self.numbers_of(path, str(sub[1][0]), n, scalar=False)
            else:
                for i in range(n):
                    self.node(f"{path}.{i}", sub)
        else:
            raise _Bad

    def layout(self) -> Layout:
        size = len(self.raw)
        if (self.ros == 2 and self.pos + 3 < size) or (self.ros == 1 and self.pos != size):
            raise _Bad
        fixed, start = [], 0
        for a, b in sorted(self.numbers):
            if a > start:
                fixed.append((start, a))
            start = b
        if start < size:
            fixed.append((start, size))
        return Layout(size, self.big, self.fields, self.strings, tuple(fixed))


def measure(raw: bytes, msgtype: str, ros: int) -> Layout | None:
    """The layout of one payload of standard type ``msgtype``; None when it does not parse.

    Args:
        raw: The serialized message (CDR with its header for ``ros`` 2, ROS 1 otherwise).
        msgtype: Type name, ``pkg/msg/Type`` (rosbags' fixed store's definition).
        ros: 1 or 2.
    """
    try:
        walk = _Walk(raw, ros)
        walk.message(msgtype, "")
        return walk.layout()
    except (_Bad, struct.error, IndexError):
        return None


def _uniform(payloads: Payloads, layout: Layout) -> bool:
    """Whether every payload has ``layout``'s length and its fixed bytes."""
    sizes = np.diff(payloads.offsets)
    if sizes.size == 0 or np.any(sizes != layout.size):
        return False
    if not layout.fixed:
        return True
    rows = payloads.data.reshape(-1, layout.size)
    mask = np.zeros(layout.size, dtype=bool)
    for a, b in layout.fixed:
        mask[a:b] = True
    first = rows[0, mask]
    for start in range(0, rows.shape[0], _CHUNK_ROWS):
        if not np.array_equal(
            rows[start : start + _CHUNK_ROWS][:, mask],
            np.broadcast_to(first, (min(_CHUNK_ROWS, rows.shape[0] - start), first.size)),
        ):
            return False
    return True


def records(payloads: Payloads, paths: tuple[str, ...]) -> tuple[Any, Layout] | None:
    """All payloads of a topic viewed through one structured dtype, and their layout.

    Args:
        payloads: One topic's payloads (a standard definition of their type).
        paths: The numeric fields to view (dotted paths, see :attr:`Layout.fields`).

    Returns:
        ``(records, layout)``: a structured array with one record per payload and one
        field per path (arrays for sequences), or None when the payloads do not share one
        layout or the type's definition is not the standard one.
    """
    if not payloads.standard or len(payloads) == 0:
        return None
    layout = measure(payloads.raw(0), payloads.msgtype, payloads.ros)
    if (
        layout is None
        or any(p not in layout.fields for p in paths)
        or not _uniform(payloads, layout)
    ):
        return None
    order = ">" if layout.big else "<"
    formats: list[Any] = []
    for path in paths:
        found = layout.fields[path]
        code = order + _CODES[found.base]
        formats.append(code if found.scalar else (code, (found.count,)))
    dtype = np.dtype(
        {
            "names": list(paths),
            "formats": formats,
            "offsets": [layout.fields[p].offset for p in paths],
            "itemsize": layout.size,
        }
    )
    return np.frombuffer(payloads.data, dtype=dtype, count=len(payloads)), layout

"""Chunk records parsed in bulk: the messages of a decompressed ROS 1 or MCAP chunk as columns.

The scanners (:mod:`formats.ros1_scan`, :mod:`formats.mcap_scan`) first offer each
decompressed chunk to these functions. They read a chunk made only of well-formed message
records with a few regular-expression or numpy passes and return its messages as numpy
columns, having proved that the record-by-record parse would read exactly those records;
anything else (other records inside the chunk, other header layouts, any damage) gives
None, and the scanner parses that chunk record by record, which keeps every error message.
"""

from __future__ import annotations

import itertools
import re
import struct
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

__all__ = ["ChunkMessages", "mcap_chunk_messages", "ros1_chunk_messages"]

Ints = npt.NDArray[np.int64]

_U32 = struct.Struct("<I")
_ROS1_MSGDATA = 0x02
_MCAP_MESSAGE = 0x05
_MCAP_FIXED = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time
_MCAP_DATA_AT = 9 + _MCAP_FIXED  # a message record's data, from the record's start
_MAX_NS = (1 << 63) - 1  # times are int64 nanoseconds at I/O


class ChunkMessages(NamedTuple):
    """The messages of a decompressed chunk, in chunk order (byte offsets into it)."""

    ids: Ints  # connection (ROS 1) or channel (MCAP) ids
    stamps: Ints  # record (ROS 1) or log (MCAP) times, ns
    starts: Ints  # first byte of each message's data
    ends: Ints  # one past its last byte

    @classmethod
    def of(cls, items: list[tuple[int, int, int, int]]) -> ChunkMessages:
        """From ``(id, time ns, start, end)`` tuples."""
        table = np.array(items, dtype=np.int64).reshape(-1, 4)
        return cls(table[:, 0], table[:, 1], table[:, 2], table[:, 3])


# -- ROS 1 ---------------------------------------------------------------------------

_HEAD_BYTES = 4 + 38 + 4  # header length, the three fields, data length
_FIELD_BYTES = {"op": 1, "conn": 4, "time": 8}


@dataclass(frozen=True)
class _Layout:
    """One order of the ``op``/``conn``/``time`` fields of a 38-byte message record header."""

    pattern: re.Pattern[bytes]  # the 46 bytes from header length to data length
    dtype: np.dtype[np.void]  # the same 46 bytes as a record: conn, sec, nsec, size


def _layout(order: tuple[str, ...]) -> _Layout:
    regex, names, formats, offsets = [re.escape(_U32.pack(38))], [], [], []
    at = 4
    for name in order:
        size = _FIELD_BYTES[name]
        label = _U32.pack(len(name) + 1 + size) + name.encode() + b"="
        at += len(label)
        if name == "op":
            regex.append(re.escape(label + bytes([_ROS1_MSGDATA])))
        else:
            regex.append(re.escape(label) + b".{%d}" % size)
            names += ["conn"] if name == "conn" else ["sec", "nsec"]
            formats += ["<u4"] if name == "conn" else ["<u4", "<u4"]
            offsets += [at] if name == "conn" else [at, at + 4]
        at += size
    regex.append(b".{4}")
    dtype = np.dtype(
        {
            "names": [*names, "size"],
            "formats": [*formats, "<u4"],
            "offsets": [*offsets, at],
            "itemsize": _HEAD_BYTES,
        }
    )
    return _Layout(re.compile(b"".join(regex), re.DOTALL), dtype)


_LAYOUTS = tuple(_layout(order) for order in itertools.permutations(("op", "conn", "time")))
_WINDOW = np.dtype(f"V{_HEAD_BYTES}")


def ros1_chunk_messages(data: bytes) -> ChunkMessages | None:
    """The messages of a chunk made only of message records of one header layout, else None.

    The headers are found by one regular-expression pass; the records they describe, laid
    end to end from byte 0, must end exactly at the end of the chunk and have at each of
    their offsets exactly the header that was found. Then the record-by-record parse reads
    the same records (each header is the one at its offset, and says where the next one
    starts), so both give the same messages. None: parse record by record.
    """
    if len(data) < _HEAD_BYTES:
        return None
    for layout in _LAYOUTS:
        if layout.pattern.match(data):
            break
    else:
        return None
    heads = layout.pattern.findall(data)
    joined = b"".join(heads)
    table = np.frombuffer(joined, layout.dtype)
    sizes = table["size"].astype(np.int64) + _HEAD_BYTES
    ends = np.cumsum(sizes)
    if int(ends[-1]) != len(data):
        return None
    offsets = ends - sizes
    window = np.ndarray((len(data) - _HEAD_BYTES + 1,), _WINDOW, data, 0, (1,))
    if window[offsets].tobytes() != joined:
        return None
    stamps = table["sec"].astype(np.int64) * 1_000_000_000 + table["nsec"]
    return ChunkMessages(table["conn"].astype(np.int64), stamps, offsets + _HEAD_BYTES, ends)


# -- MCAP ----------------------------------------------------------------------------


def _at(data: bytes, offsets: npt.NDArray[np.int64], dtype: str, skip: int) -> npt.NDArray[Any]:
    """The ``dtype`` field ``skip`` bytes after each of ``offsets`` in ``data`` (unaligned)."""
    width = np.dtype(dtype).itemsize
    view = np.ndarray((len(data) - skip - width + 1,), dtype, data, skip, (1,))
    return view[offsets]


def mcap_chunk_messages(data: bytes) -> ChunkMessages | None:
    """The messages of a chunk made only of well-formed message records, else None.

    Every byte ``0x05`` (the message opcode) with room for a message's fixed fields after
    it is a candidate record start; each candidate's length says where the next record
    would start. Following those links from byte 0 (by pointer doubling, in numpy) gives
    the records the record-by-record parse reads, as long as each lands on a candidate;
    when the chain ends exactly at the chunk's end, every record is a well-formed message
    and these are the parse's messages. Anything else (schemas or channels in the chunk,
    damage): None, and the chunk is parsed record by record.
    """
    n = len(data)
    u8 = np.frombuffer(data, np.uint8)
    starts = np.flatnonzero(u8[: max(n - _MCAP_DATA_AT + 1, 0)] == _MCAP_MESSAGE)
    if starts.size == 0 or starts[0] != 0:
        return None
    k = starts.size
    lengths = _at(data, starts, "<u8", 1)
    ok = (lengths >= _MCAP_FIXED) & (lengths <= n)
    ends = starts + 9 + np.where(ok, lengths, 0).astype(np.int64)
    found = np.minimum(np.searchsorted(starts, ends), k - 1)
    links = np.append(np.where(ok & (starts[found] == ends), found, k), k)  # k: nowhere
    chain = np.zeros(k + 1, dtype=bool)
    chain[0] = True
    while True:  # chain: the records up to 2^i links from byte 0
        grown = chain.copy()
        grown[links[chain]] = True
        if np.array_equal(grown, chain):
            break
        chain, links = grown, links[links]
    on = np.flatnonzero(chain[:k])
    last = on[-1]
    if not ok[last] or int(ends[last]) != n:
        return None
    at = starts[on]
    log_times = _at(data, at, "<u8", 15)
    if np.any(log_times > _MAX_NS):
        return None
    ids = _at(data, at, "<u2", 9).astype(np.int64)
    return ChunkMessages(ids, log_times.astype(np.int64), at + _MCAP_DATA_AT, ends[on])

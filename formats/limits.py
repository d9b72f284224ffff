"""Resource limits and damage policy for reading semi-trusted logs (ROS 1 bags, bare MCAP).

A fleet log may be truncated (the recorder was killed), damaged (a flipped bit) or hostile (a
decompression bomb, a length field of petabytes). The scanners of :mod:`formats.mcap_scan` and
:mod:`formats.ros1_scan` check every length against the file size and :class:`ReadLimits`
before reading or allocating, and decompress with a cap, so memory stays bounded by the
limits whatever the file says. Exceeding a limit is a :class:`~formats.LogFormatError` naming
the file and the byte offset; truncation and damage follow :class:`Damage`.
"""

from __future__ import annotations

import bz2
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from formats.errors import DamagedLogWarning, LogFormatError

if TYPE_CHECKING:
    from pathlib import Path

__all__ = ["DEFAULT_LIMITS", "ChunkDamage", "Damage", "ReadLimits", "inflate"]

_GIB = 1 << 30
_MIB = 1 << 20


@dataclass(frozen=True)
class ReadLimits:
    """What a log may ask the reader to hold in memory.

    Attributes:
        max_record_bytes: Largest record (a chunk, a schema, a header) read from disk, in
            bytes (default 1 GiB). A record length above it is refused, not read.
        max_inflated_bytes: Largest declared uncompressed size of one chunk, in bytes
            (default 1 GiB).
        max_ratio: Largest declared uncompressed/compressed size ratio of a chunk (default
            1000), checked for chunks declaring more than ``ratio_floor_bytes``.
        ratio_floor_bytes: Chunks declaring at most this many uncompressed bytes (default
            16 MiB) skip the ratio check (a small chunk of zeros legitimately compresses
            more than 1000 times).
    """

    max_record_bytes: int = _GIB
    max_inflated_bytes: int = _GIB
    max_ratio: int = 1000
    ratio_floor_bytes: int = 16 * _MIB


DEFAULT_LIMITS = ReadLimits()
"""The limits the importers use unless told otherwise."""


class ChunkDamage(Exception):  # noqa: N818 - a signal between scanner functions, never raised out
    """A chunk cannot be used (corrupt compressed data, wrong size, bad CRC, bad records)."""


def _refuse(where: str, message: str) -> LogFormatError:
    return LogFormatError(f"{where}: {message}")


def inflate(data: bytes, compression: str, size: int, limits: ReadLimits, where: str) -> bytes:
    """Decompress one chunk, never producing more than its declared ``size`` + 1 bytes.

    Args:
        data: Compressed bytes.
        compression: ``""``/``none``, ``zstd``, ``lz4`` or ``bz2``.
        size: Declared uncompressed size (bytes).
        limits: Resource limits.
        where: ``"<file>: <kind> at byte <offset>"`` for messages.

    Returns:
        Exactly ``size`` bytes.

    Raises:
        LogFormatError: Unsupported compression, a declared size over the limits, or data
            inflating beyond the declared size (a decompression bomb).
        ChunkDamage: Corrupt compressed data, or fewer bytes than declared.
    """
    if size > limits.max_inflated_bytes:
        raise _refuse(
            where,
            f"declares {size} uncompressed bytes, more than the limit of "
            f"{limits.max_inflated_bytes} (a decompression bomb or a damaged length)",
        )
    if compression in {"", "none"}:
        if len(data) != size:
            raise ChunkDamage(f"holds {len(data)} bytes but declares {size}")
        return data
    if size > limits.ratio_floor_bytes and size > limits.max_ratio * len(data):
        raise _refuse(
            where,
            f"declares {size} uncompressed bytes from {len(data)} compressed, a ratio above "
            f"the limit of {limits.max_ratio} (a decompression bomb)",
        )
    try:
        out = _decompress(data, compression, size + 1, where)
    except LogFormatError:
        raise
    except Exception as err:  # each codec raises its own types (OSError, RuntimeError, ...)
        raise ChunkDamage(f"{compression} data is corrupt ({err})") from err
    if len(out) > size:
        raise _refuse(
            where,
            f"{compression} data inflates beyond its declared {size} bytes (a decompression "
            "bomb or a damaged chunk); refused",
        )
    if len(out) < size:
        raise ChunkDamage(f"inflates to {len(out)} bytes but declares {size}")
    return out


def _decompress(data: bytes, compression: str, cap: int, where: str) -> bytes:
    """At most ``cap`` bytes of the decompressed stream."""
    if compression == "bz2":
        return bz2.BZ2Decompressor().decompress(data, max_length=cap)
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]  # noqa: PLC0415

        out: bytes = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=cap)
        return out
    if compression == "zstd":
        import zstandard  # noqa: PLC0415

        reader = zstandard.ZstdDecompressor().stream_reader(data, read_across_frames=True)
        parts: list[bytes] = []
        have = 0
        while have < cap:
            part = reader.read(min(cap - have, 4 * _MIB))
            if not part:
                break
            parts.append(part)
            have += len(part)
        return b"".join(parts)
    raise _refuse(where, f"unsupported compression {compression!r}")


@dataclass
class Damage:
    """What to do with a truncated or damaged log: warn and go on, or refuse (``strict``).

    Attributes:
        path: The log.
        strict: Refuse (raise) instead of warning.
        dropped: Byte offsets of chunks already dropped (each is reported once).
        unchecked: Byte offsets of chunks read without a stored CRC.
    """

    path: Path
    strict: bool
    dropped: set[int] = field(default_factory=set)
    unchecked: set[int] = field(default_factory=set)

    def chunk(self, kind: str, offset: int, reason: str) -> None:
        """A damaged chunk: dropped with a warning, or refused when strict.

        Raises:
            LogFormatError: When strict.
        """
        text = f"{self.path}: {kind} at byte {offset} is damaged ({reason})"
        if self.strict:
            raise LogFormatError(text)
        if offset not in self.dropped:
            self.dropped.add(offset)
            warnings.warn(f"{text}; dropped its messages", DamagedLogWarning, stacklevel=2)

    def broken(self, text: str) -> None:
        """A damaged part that does not lose data (an index or summary); warn or refuse.

        Raises:
            LogFormatError: When strict.
        """
        if self.strict:
            raise LogFormatError(f"{self.path}: {text}")
        warnings.warn(f"{self.path}: {text}", DamagedLogWarning, stacklevel=2)

    def truncated(self, kind: str, text: str, messages: int, span_s: float) -> None:
        """The log ends early: warn how much was recovered, or refuse when strict.

        Args:
            kind: ``"MCAP file"``, ``"ROS 1 bag"``.
            text: Where and why it ends (``"at byte 123 of 456 (...)"``).
            messages: Messages in the intact prefix.
            span_s: Seconds of log (first to last message) in the intact prefix.

        Raises:
            LogFormatError: When strict.
        """
        amount = f"{messages} messages ({span_s:.3f} s of log)"
        if self.strict:
            raise LogFormatError(
                f"{self.path}: {kind} is truncated {text}; its intact prefix holds {amount}"
            )
        warnings.warn(
            f"{self.path}: {kind} is truncated {text}; recovered {amount} from the intact prefix",
            DamagedLogWarning,
            stacklevel=2,
        )

    def unchecked_chunks(self, kind: str) -> None:
        """Warn once that chunks without a stored CRC could not be checked."""
        if self.unchecked:
            warnings.warn(
                f"{self.path}: {len(self.unchecked)} {kind} chunks have no stored CRC; their data "
                "could not be checked for damage",
                DamagedLogWarning,
                stacklevel=2,
            )

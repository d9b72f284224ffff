"""rosbag2 compression (``metadata.yaml`` ``compression_mode`` / ``compression_format``).

- ``file`` mode: every storage file is one zstd stream (``bag_0.db3.zstd``,
  ``bag_0.mcap.zstd``); :func:`decompressed_files` inflates each into a temporary folder
  (streamed, never more than :attr:`~formats.limits.ReadLimits.max_ratio` times its size, at
  least ``ratio_floor_bytes``) and the storage readers read the copies.
- ``message`` mode: each message's data is one zstd frame; :func:`message_inflater` gives
  the function the storage readers apply to every message.

zstd is the only format rosbag2 writes; another is refused.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

from formats.errors import LogFormatError
from formats.limits import DEFAULT_LIMITS, ReadLimits

if TYPE_CHECKING:
    from pathlib import Path

    from formats.ros2_storage import BagStorage

__all__ = ["decompressed_files", "message_inflater"]

_BLOCK = 1 << 20


def _check_format(path: Path, storage: BagStorage) -> None:
    if storage.compression_format not in {"", "zstd"}:
        raise LogFormatError(
            f"{path}: compression format {storage.compression_format!r} is not supported "
            "(rosbag2 writes zstd)"
        )


def decompressed_files(
    path: Path, storage: BagStorage, scratch: Path, limits: ReadLimits | None = None
) -> BagStorage:
    """``storage`` with its zstd-compressed files inflated into folder ``scratch``.

    Raises:
        LogFormatError: Not zstd, corrupt data, or more output than the limits allow.
    """
    import zstandard  # noqa: PLC0415

    _check_format(path, storage)
    limits = limits or DEFAULT_LIMITS
    files = []
    for index, file in enumerate(storage.files):
        name = file.name.removesuffix(".zstd").removesuffix(".zst")
        target = scratch / f"{index}-{name}"
        cap = max(limits.ratio_floor_bytes, limits.max_ratio * file.stat().st_size)
        written = 0
        try:
            with (
                file.open("rb") as source,
                zstandard.ZstdDecompressor().stream_reader(source, read_across_frames=True) as z,
                target.open("wb") as out,
            ):
                while block := z.read(_BLOCK):
                    written += len(block)
                    if written > cap:
                        raise LogFormatError(
                            f"{file}: zstd storage file inflates beyond {cap} bytes "
                            f"({limits.max_ratio} times its size: a decompression bomb?); "
                            "refused"
                        )
                    out.write(block)
        except zstandard.ZstdError as err:
            raise LogFormatError(f"{file}: cannot decompress zstd storage file ({err})") from err
        files.append(target)
    return replace(storage, files=tuple(files), compression="", shown=storage.files)


def message_inflater(
    path: Path, storage: BagStorage, limits: ReadLimits | None = None
) -> Callable[[bytes], bytes] | None:
    """The per-message zstd decompression of a ``message``-mode bag; None otherwise.

    Raises:
        LogFormatError: A compression format other than zstd (the function raises it on
            corrupt data or output over ``max_inflated_bytes``).
    """
    if storage.compression != "message":
        return None
    import zstandard  # noqa: PLC0415

    _check_format(path, storage)
    cap = (limits or DEFAULT_LIMITS).max_inflated_bytes

    def inflate(data: bytes) -> bytes:
        parts: list[bytes] = []
        have = 0
        try:
            reader = zstandard.ZstdDecompressor().stream_reader(data, read_across_frames=True)
            while part := reader.read(_BLOCK):
                have += len(part)
                if have > cap:
                    raise LogFormatError(
                        f"{path}: a compressed message inflates beyond {cap} bytes; refused"
                    )
                parts.append(part)
        except zstandard.ZstdError as err:
            raise LogFormatError(f"{path}: cannot decompress a message ({err})") from err
        return b"".join(parts)

    return inflate

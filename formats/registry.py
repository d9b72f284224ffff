"""Find the reader for a log from its bytes (or folder contents), not its name.

A file is CSV only when its first few KB decode as text and start with a header line that
names columns; anything else that is no known format (compressed data, an archive, binary
data, prose) is refused as not a log, without parsing it as CSV and reading only its head.
"""

from __future__ import annotations

import codecs
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from formats.bags import Progress, read_ros1, read_ros2, write_ros1, write_ros2
from formats.csv_log import read_csv_log, write_csv_log
from formats.errors import LogFormatError
from formats.mcap_log import read_mcap, write_mcap

if TYPE_CHECKING:
    from formats.robot import Robot
    from formats.run import RunLog

__all__ = ["READERS", "WRITERS", "detect_format", "read_log", "write_log"]


class Reader(Protocol):
    """A log reader: ``(path, robot, progress, *, strict)`` -> run."""

    def __call__(
        self,
        path: Path,
        robot: Robot | None,
        progress: Progress | None,
        /,
        *,
        strict: bool = ...,
    ) -> RunLog: ...


Writer = Callable[[Path, "RunLog", "Robot"], None]


def _csv(
    path: Path, robot: Robot | None, progress: Progress | None, *, strict: bool = False
) -> RunLog:
    del progress
    return read_csv_log(path, robot, strict=strict)


READERS: Mapping[str, Reader] = {
    "csv": _csv,
    "mcap": read_mcap,
    "ros1": read_ros1,
    "ros2": read_ros2,
}
"""Readers by format name."""

WRITERS: Mapping[str, Writer] = {
    "csv": lambda path, run, _robot: write_csv_log(path, run),
    "mcap": write_mcap,
    "ros1": write_ros1,
    "ros2-sqlite": lambda path, run, robot: write_ros2(path, run, robot, "sqlite3"),
    "ros2-mcap": lambda path, run, robot: write_ros2(path, run, robot, "mcap"),
}
"""Writers by the ``--format`` names of ``calib simulate``."""

_MAGIC = (
    (b"\x89MCAP", "mcap"),
    (b"#ROSBAG V2.0", "ros1"),
    (b"SQLite format 3\x00", "ros2"),
)

_NOT_LOGS = (
    (b"\x1f\x8b", "gzip-compressed data"),
    (b"\xfd7zXZ\x00", "xz-compressed data"),
    (b"\x28\xb5\x2f\xfd", "zstd-compressed data"),
    (b"\x04\x22\x4d\x18", "lz4-compressed data"),
    (b"PK\x03\x04", "a zip archive"),
    (b"7z\xbc\xaf\x27\x1c", "a 7z archive"),
    (b"%PDF", "a PDF document"),
    (b"\x89PNG", "a PNG image"),
    (b"\x7fELF", "an executable"),
)
"""Magic bytes of common files that are not logs, named in the error."""

_HEAD = 8192  # bytes read to tell CSV from anything else
_CONTROL = frozenset(chr(c) for c in range(32)) - {"\t", "\n", "\r"}


def _not_csv(head: bytes) -> str | None:
    """What ``head`` (a file's first bytes) is when it is not the start of a CSV log."""
    for magic, what in _NOT_LOGS:
        if head.startswith(magic):
            return what
    if head.startswith(b"BZh") and head[3:4].isdigit():
        return "bz2-compressed data"
    try:  # a multi-byte character cut at the end of the head is fine
        text = codecs.getincrementaldecoder("utf-8-sig")().decode(head, final=False)
    except UnicodeDecodeError:
        plain = sum(1 for b in head if 32 <= b < 127 or b in b"\t\n\r")
        if plain >= 0.95 * len(head):
            return "text that is not UTF-8 (save it as UTF-8)"
        return "binary data"
    if any(c in _CONTROL for c in text):
        return "binary data"
    lines = text.splitlines()
    first = lines[0].strip() if lines else ""
    if len(lines) < 2 and len(head) >= _HEAD:
        return "text without a line end in its first 8 KB"
    if "," not in first:
        shown = first if len(first) <= 40 else first[:37] + "..."
        return f"text whose first line is not a CSV header ({shown!r})"
    return None


def detect_format(path: Path) -> str:
    """Format of a log from its magic bytes or, for a folder, its contents.

    Only the first 8 KB of a file are read.

    Raises:
        LogFormatError: Missing or unreadable path, a folder that is not a ROS 2 bag, or a
            file that is no known log format (the message says what it looks like).
    """
    if path.is_dir():
        if (
            (path / "metadata.yaml").is_file()
            or any(path.glob("*.db3"))
            or any(path.glob("*.mcap"))
        ):
            return "ros2"
        raise LogFormatError(f"{path}: folder is not a ROS 2 bag (no metadata.yaml or storage)")
    try:
        with path.open("rb") as stream:
            head = stream.read(_HEAD)
    except OSError as err:
        raise LogFormatError(f"{path}: cannot open log ({err.strerror or err})") from err
    for magic, name in _MAGIC:
        if head.startswith(magic):
            return name
    if not head:
        raise LogFormatError(f"{path}: empty file")
    what = _not_csv(head)
    if what is not None:
        raise LogFormatError(
            f"{path}: not a log: {what} (known: CSV with a header line, MCAP, ROS 1 bag, "
            "ROS 2 bag)"
        )
    return "csv"


def read_log(
    path: Path,
    robot: Robot | None = None,
    progress: Progress | None = None,
    *,
    strict: bool = False,
) -> RunLog:
    """Read any supported log into the canonical run model.

    A truncated or damaged log is read as far as it is intact, with a
    :class:`~formats.errors.DamagedLogWarning`; ``strict`` refuses it instead.

    Raises:
        LogFormatError: Unreadable, unsupported or invalid log; with ``strict``, a truncated
            or damaged one.
    """
    return READERS[detect_format(path)](path, robot, progress, strict=strict)


def write_log(path: Path, run: RunLog, robot: Robot, fmt: str) -> None:
    """Write ``run`` in format ``fmt`` (a key of :data:`WRITERS`), atomically.

    Raises:
        LogFormatError: Unknown format.
        OutputError: The output cannot be written.
    """
    writer = WRITERS.get(fmt)
    if writer is None:
        raise LogFormatError(f"{path}: unknown log format {fmt!r} (known: {', '.join(WRITERS)})")
    writer(path, run, robot)

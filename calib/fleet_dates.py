"""A log's date for the fleet store: its first stamp, else a date in its name, else its file time.

The date of a log is when it was recorded, as nanoseconds since the epoch (UTC):

1. ``stamp``: the first message's stamp (the receive time a ROS 1 bag, a ROS 2 bag or an
   MCAP file records), or for a CSV log its first ``t``, when that is an absolute clock: a
   stamp before :data:`EPOCH_FLOOR_NS` (2000-01-01) is a simulation's or a robot's uptime
   clock, not a date, and is passed over.
2. ``file_name``: a date in the file (or bag folder) name, ISO-like
   ``YYYY-MM-DD[THH:MM[:SS]]`` (``-``, ``_`` or ``.`` between the date's parts, ``T``, ``_``,
   ``-`` or a space before the time, ``:``, ``-`` or ``_`` between its parts) or compact
   ``YYYYMMDD[_HHMMSS]``; read as UTC. ``rosbag2_2026_03_01-08_30_00`` is one.
3. ``file_time``: the file's modification time (of a bag folder, its newest file): when the
   recording last wrote, later than its start by the log's length.

Reading the date never fails: a log whose stamps cannot be read falls back to the next rule
(its estimate then says what is wrong with it).
"""

from __future__ import annotations

import csv
import re
import sqlite3
from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

from calib.errors import CalibError
from formats.registry import detect_format

__all__ = [
    "DATE_SOURCES",
    "EPOCH_FLOOR_NS",
    "DateSource",
    "StartTimeError",
    "date_from_name",
    "first_stamp",
    "log_date",
    "parse_start",
]

DateSource = Literal["stamp", "file_name", "file_time"]
DATE_SOURCES: tuple[DateSource, ...] = ("stamp", "file_name", "file_time")
"""Where a log's date came from, in the order they are tried."""

EPOCH_FLOOR_NS = 946_684_800 * 10**9
"""2000-01-01T00:00:00Z in ns: earlier first stamps are not taken as dates."""

_NS = 10**9


class StartTimeError(CalibError, ValueError):
    """A start time that is not an ISO 8601 date and time (``calib simulate --start``)."""


def _ns(moment: datetime) -> int:
    """Nanoseconds since the epoch of an aware datetime (exact, microseconds included)."""
    delta = moment - datetime(1970, 1, 1, tzinfo=UTC)
    return (delta.days * 86_400 + delta.seconds) * _NS + delta.microseconds * 1000


def parse_start(text: str) -> int:
    """An ISO 8601 time as nanoseconds since the epoch; a time without a zone is UTC.

    ``2026-03-01``, ``2026-03-01T08:30``, ``2026-03-01T08:30:00.25Z`` and
    ``2026-03-01T10:30:00+02:00`` are accepted.

    Raises:
        StartTimeError: Not an ISO 8601 time, or before 1970-01-01T00:00Z.
    """
    try:
        moment = datetime.fromisoformat(text.strip())
    except ValueError as err:
        raise StartTimeError(
            f"{text!r} is not an ISO 8601 time (for example 2026-03-01T08:30:00Z)"
        ) from err
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=UTC)
    ns = _ns(moment)
    if ns < 0:
        raise StartTimeError(f"{text!r} is before 1970-01-01T00:00Z (stamps are unsigned)")
    return ns


_ISO = re.compile(
    r"(?<!\d)(?P<y>\d{4})(?P<s>[-_.])(?P<m>\d{2})(?P=s)(?P<d>\d{2})"
    r"(?:[T_ -](?P<H>\d{2})[:_-](?P<M>\d{2})(?:[:_-](?P<S>\d{2}))?)?(?!\d)"
)
_COMPACT = re.compile(
    r"(?<!\d)(?P<y>\d{4})(?P<m>\d{2})(?P<d>\d{2})"
    r"(?:[T_-](?P<H>\d{2})(?P<M>\d{2})(?P<S>\d{2}))?(?!\d)"
)


def date_from_name(name: str) -> int | None:
    """The first valid date (and time) in a file name, ns since the epoch (UTC), or None.

    See the module's rule 2 for the spellings; an impossible date (month 13) is no date.
    """
    for pattern in (_ISO, _COMPACT):
        for match in pattern.finditer(name):
            parts = match.groupdict()
            try:
                moment = datetime(
                    int(parts["y"]),
                    int(parts["m"]),
                    int(parts["d"]),
                    int(parts["H"] or 0),
                    int(parts["M"] or 0),
                    int(parts["S"] or 0),
                    tzinfo=UTC,
                )
            except ValueError:
                continue
            return _ns(moment)
    return None


def _csv_stamp(path: Path) -> int | None:
    with path.open(encoding="utf-8-sig", newline="") as stream:
        rows = csv.reader(stream)
        header = [cell.strip() for cell in next(rows, [])]
        first = next(rows, None)
    if "t" not in header or first is None or len(first) <= header.index("t"):
        return None
    return round(float(first[header.index("t")]) * _NS)


def _mcap_stamp(path: Path) -> int | None:
    from mcap.reader import make_reader  # noqa: PLC0415 - only for MCAP logs

    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        stats = summary.statistics if summary is not None else None
        if stats is not None and stats.message_count > 0:
            return int(stats.message_start_time)
        stream.seek(0)
        times = [message.log_time for _, _, message in make_reader(stream).iter_messages()]
    return min(times) if times else None


def _ros1_stamp(path: Path) -> int | None:
    from rosbags.rosbag1 import Reader  # noqa: PLC0415 - only for ROS 1 logs

    with Reader(path) as reader:
        return int(reader.start_time) if reader.message_count > 0 else None


def _db3_stamp(path: Path) -> int | None:
    with sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True) as db:
        row = db.execute("SELECT MIN(timestamp) FROM messages").fetchone()
    return int(row[0]) if row is not None and row[0] is not None else None


def _metadata_stamp(folder: Path) -> int | None:
    from ruamel.yaml import YAML  # noqa: PLC0415 - only for ROS 2 bags

    info = YAML(typ="safe").load((folder / "metadata.yaml").read_text(encoding="utf-8"))
    info = info["rosbag2_bagfile_information"]
    if int(info.get("message_count", 0)) <= 0:
        return None
    return int(info["starting_time"]["nanoseconds_since_epoch"])


def _ros2_stamp(path: Path) -> int | None:
    if path.is_file():
        return _db3_stamp(path)
    if (path / "metadata.yaml").is_file():
        return _metadata_stamp(path)
    stamps = [_db3_stamp(p) for p in sorted(path.glob("*.db3"))]
    stamps += [_mcap_stamp(p) for p in sorted(path.glob("*.mcap"))]
    found = [s for s in stamps if s is not None]
    return min(found) if found else None


_READERS = {"csv": _csv_stamp, "mcap": _mcap_stamp, "ros1": _ros1_stamp, "ros2": _ros2_stamp}


def first_stamp(path: Path) -> int | None:
    """The first message's stamp of a log (ns since the epoch), None when it has none.

    Reads only the index, the summary or the first row when the log has one. Never raises:
    an unreadable or damaged log has no stamp here.
    """
    try:
        return _READERS[detect_format(path)](path)
    except Exception:  # noqa: BLE001 - any failure to read a stamp only means "no stamp"
        return None


def _file_time(path: Path) -> int | None:
    try:
        if path.is_dir():
            times = [p.stat().st_mtime_ns for p in path.rglob("*") if p.is_file()]
            return max(times) if times else path.stat().st_mtime_ns
        return path.stat().st_mtime_ns
    except OSError:
        return None


def log_date(path: Path) -> tuple[int | None, DateSource]:
    """The log's date (ns since the epoch, UTC) and where it came from (see the module).

    The date is None only when the log cannot even be stat'ed (``file_time``).
    """
    stamp = first_stamp(path)
    if stamp is not None and stamp >= EPOCH_FLOOR_NS:
        return stamp, "stamp"
    named = date_from_name(path.name)
    if named is not None:
        return named, "file_name"
    return _file_time(path), "file_time"

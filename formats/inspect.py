"""What a log holds: format, topics, rates, the mapping the importer would use, warnings.

A log without a wheel source (no wheel ``sensor_msgs/JointState`` topic) is inspected like
any other: :attr:`LogInspection.wheel_source` is None and a note says so (no error). Topics
of recorded service events are listed with ``ignored`` set; they are never decoded. A
topic's rate is shown only when its messages span at least :data:`MIN_RATE_SPAN_NS` (a
burst written within a millisecond has no meaningful rate). MCAP chunks written without a
CRC (rosbag2's writer never stores one) are an informational note, not a warning.
"""

from __future__ import annotations

import warnings
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from formats.errors import FormatError, LogFormatError, NoWheelSourceError
from formats.limits import DEFAULT_LIMITS, Damage
from formats.msgdefs import is_service_event
from formats.registry import detect_format, read_log
from formats.ros2_bag import open_ros2_bag
from formats.ros2_sqlite import ros2_wal_files
from formats.run import IntArray

if TYPE_CHECKING:
    from formats.robot import Robot
    from formats.run import RunLog

__all__ = ["MIN_RATE_SPAN_NS", "LogInspection", "TopicSummary", "inspect_log"]

_GAP_FACTOR = 5.0  # a wheel sample interval this many times the median is a gap
MIN_RATE_SPAN_NS = 1_000_000
"""Messages spanning less than this (1 ms) get no rate (NaN)."""
SERVICE_EVENTS = "rosbag2 service events, never decoded"


@dataclass(frozen=True)
class TopicSummary:
    """One topic (or CSV column group).

    Attributes:
        name: Topic or column name.
        msgtype: Message type (``csv`` columns say ``column``).
        count: Messages (or non-empty cells).
        rate_hz: Mean message rate over the topic's own span (Hz); NaN for fewer than two
            messages or a span under :data:`MIN_RATE_SPAN_NS`.
        ignored: Why the importer ignores the topic (service events); empty otherwise.
    """

    name: str
    msgtype: str
    count: int
    rate_hz: float
    ignored: str = ""


@dataclass(frozen=True)
class LogInspection:
    """The report of ``calib inspect``.

    Attributes:
        path: The log.
        fmt: Detected format.
        size_bytes: Size on disk.
        duration_s: First to last message (s).
        topics: Topics with types, counts and rates.
        mapping: ``(role, topic, why)`` the importer uses; empty when it cannot map.
        error: Why the log cannot be imported (empty when it can).
        warnings: Gaps, WAL rows, non-monotonic stamps and other remarks.
        messages: ``(topic, count)`` the import used from each mapped topic.
        wheel_source: The topic the wheel travel comes from (a CSV log's tick columns);
            None when the log has none (then ``error`` is empty and a note says so) or
            cannot be imported (``error`` says why).
        notes: Informational remarks (no wheel source, ignored topics, chunks stored
            without a CRC).
    """

    path: Path
    fmt: str
    size_bytes: int
    duration_s: float
    topics: tuple[TopicSummary, ...]
    mapping: tuple[tuple[str, str, str], ...]
    error: str
    warnings: tuple[str, ...]
    messages: tuple[tuple[str, int], ...] = ()
    wheel_source: str | None = None
    notes: tuple[str, ...] = ()


def _rate(times: IntArray) -> float:
    if times.size < 2 or times[-1] - times[0] < MIN_RATE_SPAN_NS:
        return float("nan")
    return float((times.size - 1) / ((times[-1] - times[0]) * 1e-9))


_Listing = tuple[dict[str, str], dict[str, list[int]], list[str]]
"""Types and log times (ns) by topic, and remarks."""


def _unchecked(files: dict[Path, int]) -> list[str]:
    """Notes on MCAP chunks read without a stored CRC (count by file)."""
    return [
        f"{file}: {n} MCAP chunks have no stored CRC (optional in MCAP; rosbag2's writer "
        "never stores one), so their data was read unchecked"
        for file, n in files.items()
    ]


def _mcap_times(path: Path) -> _Listing:
    from formats.mcap_scan import McapFile  # noqa: PLC0415

    types: dict[str, str] = {}
    times: dict[str, list[int]] = defaultdict(list)
    damage = Damage(path, strict=False)
    with path.open("rb") as stream:
        log = McapFile(path, stream, DEFAULT_LIMITS, damage)
        for channel in log.channels.values():
            types[channel.topic] = channel.schema
        for cid, stamp, _ in log.messages(set(log.channels)):
            times[log.channels[cid].topic].append(stamp)
    return types, times, _unchecked({path: len(damage.unchecked)} if damage.unchecked else {})


def _ros1_times(path: Path) -> _Listing:
    from formats.ros1_scan import Ros1Bag  # noqa: PLC0415

    types: dict[str, str] = {}
    times: dict[str, list[int]] = defaultdict(list)
    with path.open("rb") as stream:
        bag = Ros1Bag(path, stream, DEFAULT_LIMITS, Damage(path, strict=False))
        for c in bag.connections:
            types[c.topic] = c.msgtype
        for con, stamp, _ in bag.messages():
            times[con.topic].append(stamp)
    return types, times, []


def _ros2_times(path: Path) -> _Listing:
    types: dict[str, str] = {}
    times: dict[str, list[int]] = defaultdict(list)
    try:
        with open_ros2_bag(path) as bag:
            for c in bag.connections:
                types[c.topic] = c.msgtype
            for con, stamp, _ in bag.messages():
                times[con.topic].append(stamp)
            unchecked = bag.unchecked() if hasattr(bag, "unchecked") else {}
    except FormatError:
        raise
    except Exception as err:  # a damaged bag can fail in many ways
        raise LogFormatError(
            f"{path}: cannot list topics ({type(err).__name__}: {err}); the bag may be damaged"
        ) from err
    return types, times, _unchecked(unchecked)


def _log_topics(path: Path, fmt: str) -> tuple[list[TopicSummary], float, list[str]]:
    listing = {"mcap": _mcap_times, "ros1": _ros1_times, "ros2": _ros2_times}[fmt]
    types, lists, notes = listing(path)
    times = {k: np.sort(np.array(v, dtype=np.int64)) for k, v in lists.items()}
    empty = np.zeros(0, dtype=np.int64)
    topics = [
        TopicSummary(
            name,
            types[name],
            int(times.get(name, empty).size),
            _rate(times.get(name, empty)),
            SERVICE_EVENTS if is_service_event(name, types[name]) else "",
        )
        for name in sorted(types)
    ]
    stamps = [t for t in times.values() if t.size]
    if not stamps:
        return topics, float("nan"), notes
    span = float((max(t[-1] for t in stamps) - min(t[0] for t in stamps)) * 1e-9)
    return topics, span, notes


def _csv_topics(run: RunLog) -> list[TopicSummary]:
    n, rate = run.time_ns.size, _rate(run.time_ns)
    topics = [TopicSummary("ticks_left, ticks_right", "column", n, rate)]
    for name, channel in (("sonar_front", run.sonar_front), ("sonar_rear", run.sonar_rear)):
        topics.append(TopicSummary(name, "column", channel.time_ns.size, _rate(channel.time_ns)))
    topics += [
        TopicSummary(name, "column", n, rate)
        for name in ("commands", "gains", "truth")
        if getattr(run, name) is not None
    ]
    return topics


def _gaps(run: RunLog) -> list[str]:
    steps = np.diff(run.time_ns)
    if not steps.size:
        return []
    median = float(np.median(steps))
    gaps = np.flatnonzero(steps > _GAP_FACTOR * median)
    out = [
        f"gap of {steps[i] * 1e-9:.3f} s in the wheel samples at "
        f"{(run.time_ns[i] - run.time_ns[0]) * 1e-9:.3f} s"
        for i in gaps[:5].tolist()
    ]
    if gaps.size > 5:
        out.append(f"... {gaps.size - 5} more gaps")
    return out


def inspect_log(path: Path, robot: Robot | None = None) -> LogInspection:
    """Inspect a log without estimating anything.

    Raises:
        FormatError: The path is missing or not a log at all.
    """
    fmt = detect_format(path)
    size = (
        sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
        if path.is_dir()
        else (path.stat().st_size)
    )
    remarks: list[str] = []
    if fmt == "ros2":
        remarks += [
            f"{w.name}: {w.stat().st_size} bytes of WAL rows" for w in ros2_wal_files(path)
        ]
    error = ""
    notes: list[str] = []
    mapping: tuple[tuple[str, str, str], ...] = ()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            run: RunLog | None = read_log(path, robot)
        except NoWheelSourceError as err:
            run = None
            notes.append(f"no wheel source: {err}")
        except FormatError as err:
            error, run = str(err), None
    remarks += [str(w.message) for w in caught if not _crc_note(str(w.message))]
    topics: list[TopicSummary] = []
    duration = float("nan")
    if fmt != "csv":
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the import above reported them already
                topics, duration, listed = _log_topics(path, fmt)
            notes += listed
        except FormatError as err:
            error = error or str(err)
    notes += [f"topic {t.name} [{t.msgtype}]: ignored ({t.ignored})" for t in topics if t.ignored]
    if run is not None:
        mapping = run.metadata.mapping
        remarks += _gaps(run)
        if fmt == "csv":
            topics, duration = _csv_topics(run), run.duration
    return LogInspection(
        path=path,
        fmt=fmt,
        size_bytes=int(size),
        duration_s=duration,
        topics=tuple(topics),
        mapping=mapping,
        error=error,
        warnings=tuple(dict.fromkeys(remarks)),
        messages=run.metadata.messages if run is not None else (),
        wheel_source=_wheel_source(fmt, mapping) if run is not None else None,
        notes=tuple(dict.fromkeys(notes)),
    )


def _wheel_source(fmt: str, mapping: tuple[tuple[str, str, str], ...]) -> str:
    """The wheel topic of a mapping (the tick columns of a CSV log)."""
    if fmt == "csv":
        return "ticks_left, ticks_right"
    return next((topic for role, topic, _ in mapping if role == "wheels"), "")


def _crc_note(message: str) -> bool:
    """Whether a reader's warning only says that chunks carry no CRC (a note here)."""
    return message.endswith(
        "MCAP chunks have no stored CRC; their data could not be checked for damage"
    )

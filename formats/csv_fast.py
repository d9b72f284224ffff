"""The typed read of a clean CSV log: one ``pandas.read_csv`` with float columns.

:func:`formats.csv_log.read_csv_log` first offers the file's bytes to :func:`clean_run`,
which reads a clean log (plain numbers, no quotes, spaces, blank lines or rows longer than
the header) with one typed C-engine ``read_csv`` and the same checks, and gives None for
anything else; the full reader, which names the file, row and column of every problem,
then reads it as before.
"""

from __future__ import annotations

import io
import warnings
from typing import TYPE_CHECKING

import numpy as np

from formats.counters import unwrap_counts
from formats.csv_log import _EXACT, CSV_COLUMNS, GROUPS, REQUIRED, SONAR
from formats.errors import RunModelError, UnknownColumnWarning
from formats.run import FloatArray, RunLog, RunMetadata, SonarChannel

if TYPE_CHECKING:
    from pathlib import Path

    from formats.robot import Robot

__all__ = ["clean_run"]

_PLAIN = b"0123456789+-.eEinf,\n"  # a clean log's body holds nothing else (no quotes, spaces)
_NL, _COMMA = ord("\n"), ord(",")
_SCAN = 1 << 20  # bytes per slice of the byte scan
_NEVER_EMPTY = frozenset(CSV_COLUMNS) - set(SONAR)  # a clean log has a number in each


def _cells_fit(raw: bytes, cells: int, counts: tuple[int, int], *, may_be_empty: bool) -> bool:
    """Whether no line of ``raw`` (no quotes in it) holds more than ``cells`` cells.

    ``counts``: the numbers of commas and of line ends in ``raw``. When the last column
    never has an empty cell in a clean log, a row with fewer cells leaves it empty and is
    refused later, so every line holding exactly ``cells - 1`` commas follows from the
    total count; otherwise each line is counted.
    """
    if not may_be_empty:
        return counts[0] == (cells - 1) * counts[1]
    return max(line.count(b",") for line in raw.split(b"\n")) < cells


def _scan(raw: bytes) -> tuple[bool, tuple[int, int]]:
    """Whether ``raw`` has a blank line, and its numbers of commas and of line ends.

    A blank line: two adjacent line ends. Over numpy views of :data:`_SCAN` bytes at a
    time (a few times faster than ``bytes.find`` and ``bytes.count`` on a long log; the
    temporaries stay small). No blank line can end at the header's line end (the first),
    so the whole file is scanned.
    """
    octets = np.frombuffer(raw, dtype=np.uint8)
    blank, commas, ends = False, 0, 0
    for lo in range(0, octets.size, _SCAN):
        part = octets[lo : lo + _SCAN + 1]  # one byte of overlap: a pair across the seam
        line_end = part == _NL
        blank = blank or bool(np.any(line_end[:-1] & line_end[1:]))
        own = min(_SCAN, part.size)
        ends += int(np.count_nonzero(line_end[:own]))
        commas += int(np.count_nonzero(part[:own] == _COMMA))
    return blank, (commas, ends)


def clean_run(raw: bytes, path: Path, robot: Robot | None, sha256: str) -> RunLog | None:
    """The run of a clean log read by one typed ``pandas.read_csv``; None when not clean.

    Clean: a header of distinct non-empty names, then rows of plain numbers (only the
    characters of :data:`_PLAIN`, so no quotes, spaces, blank lines or spelled NaNs), the
    last ending with a line end, no row with more cells than the header, and every check
    of :func:`formats.csv_log.read_csv_log` passed. Then the full reader would read the
    same columns (every numeric cell is parsed by the C parser either way, an empty cell is
    NaN) and give this run; anything else (a refusal, a warning about a cut row, any doubt)
    is left to it.
    """
    import pandas as pd  # noqa: PLC0415

    end = raw.find(b"\n")
    if end < 0 or not raw.endswith(b"\n"):
        return None
    blank, counts = _scan(raw)
    if blank:
        return None
    head = raw[:end]
    if len(raw.translate(None, _PLAIN)) != len(head.translate(None, _PLAIN)):
        return None
    try:
        names = [n.strip() for n in head.decode("utf-8-sig").split(",")]
    except UnicodeDecodeError:
        return None
    if "" in names or len(set(names)) != len(names) or not set(REQUIRED) <= set(names):
        return None
    if not _cells_fit(raw, len(names), counts, may_be_empty=names[-1] not in _NEVER_EMPTY):
        return None
    known = [n for n in names if n in CSV_COLUMNS]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", pd.errors.ParserWarning)
            frame = pd.read_csv(
                io.BytesIO(raw),
                header=0,  # replaced by ``names`` (faster than skipping the row)
                names=names,
                dtype=np.float64,
                index_col=False,
                skip_blank_lines=False,
            )
    except (ValueError, pd.errors.ParserError, pd.errors.ParserWarning):
        return None
    if len(frame) == 0:
        return None
    values = {n: frame[n].to_numpy(dtype=np.float64) for n in known}
    return _checked_run(values, path, robot, sha256, [n for n in names if n not in known])


def _checked_run(
    values: dict[str, FloatArray], path: Path, robot: Robot | None, sha256: str, unknown: list[str]
) -> RunLog | None:
    """The run of parsed columns (NaN: empty cell) when every check passes, else None."""
    t = values["t"]
    steps = np.diff(t)
    if not np.all(np.isfinite(t)) or np.any(steps <= 0) or np.any(np.abs(t) >= 9.2e9):
        return None
    time_ns = np.round(t * 1e9).astype(np.int64)
    if np.any(np.diff(time_ns) <= 0):
        return None
    raw_ticks = np.column_stack([values["ticks_left"], values["ticks_right"]])
    whole = np.isfinite(raw_ticks) & (np.abs(raw_ticks) < _EXACT)
    if not np.all(whole & (raw_ticks == np.round(raw_ticks))):
        return None
    ticks = raw_ticks.astype(np.int64)
    if robot is not None and robot.encoder_bits is not None:
        ticks = unwrap_counts(ticks, robot.encoder_bits)
    channels = []
    for column in SONAR:
        ranges = values.get(column)
        if ranges is None:
            channels.append(SonarChannel.empty())
            continue
        present = ~np.isnan(ranges)
        if np.any(ranges[present] < 0):
            return None
        channels.append(SonarChannel(time_ns[present], ranges[present]))
    optional: dict[str, FloatArray | None] = {}
    for name, columns in GROUPS.items():
        have = [c for c in columns if c in values]
        if have and len(have) != len(columns):
            return None
        block = np.column_stack([values[c] for c in columns]) if have else None
        if block is not None and not np.all(np.isfinite(block)):
            return None
        optional[name] = block
    if optional["gains"] is not None and np.any(optional["gains"] <= 0):
        return None
    metadata = RunMetadata(source=str(path), sha256=sha256, robot=robot, fmt="csv")
    try:
        run = RunLog(
            time_ns=time_ns,
            ticks=ticks,
            sonar_front=channels[0],
            sonar_rear=channels[1],
            commands=optional["commands"],
            gains=optional["gains"],
            truth=optional["truth"],
            metadata=metadata,
        )
    except RunModelError:
        return None
    if unknown:
        warnings.warn(
            f"{path}: ignoring unknown column(s) {', '.join(unknown)}",
            UnknownColumnWarning,
            stacklevel=4,
        )
    return run

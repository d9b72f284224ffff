"""CSV calibration logs: one row per encoder sample.

Columns (header names, any order):

- ``t`` (s, strictly increasing), ``ticks_left``, ``ticks_right`` (integer cumulative counts):
  required;
- ``sonar_front``, ``sonar_rear`` (m): a reading on that row, an empty cell where that sonar
  gave none, ``inf`` for a reading with no echo;
- optional pairs ``cmd_left``/``cmd_right`` (counts/s), ``c_left``/``c_right`` (gains in
  force) and the triple ``x``/``y``/``theta`` (ground truth, m, m, rad).

The heading sources' raw channels (:attr:`~formats.run.RunLog.scan`, ``imu``,
``reference``) have no columns: a scan's beam count varies and is not one value per row,
and the IMU and pose reference keep their own stamps, frame and message type, which rows
of encoder samples cannot hold without losing them. Writing a run that carries one is
refused (:class:`~formats.errors.OutputError`, "CSV cannot hold laser scans: write .mcap
or a bag"); nothing is written.

Unknown columns are ignored with an :class:`~formats.errors.UnknownColumnWarning`. Encoder
wraparound is unwrapped when the robot description gives ``encoder_bits``. A last row
without a line end (a truncated log: fewer cells than the header, or a last cell that may be
cut short) is dropped with a :class:`~formats.errors.DamagedLogWarning`, or refused with
``strict``; an unclosed quote is an error naming its row.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from formats.atomic import atomic_write
from formats.counters import unwrap_counts
from formats.errors import (
    DamagedLogWarning,
    LogFormatError,
    OutputError,
    RunModelError,
    UnknownColumnWarning,
)
from formats.run import FloatArray, IntArray, RunLog, RunMetadata, SonarChannel

if TYPE_CHECKING:
    import pandas as pd

    from formats.robot import Robot

__all__ = ["CSV_COLUMNS", "read_csv_log", "unwrap_counts", "write_csv_log"]

REQUIRED = ("t", "ticks_left", "ticks_right")
SONAR = ("sonar_front", "sonar_rear")
GROUPS = {
    "commands": ("cmd_left", "cmd_right"),
    "gains": ("c_left", "c_right"),
    "truth": ("x", "y", "theta"),
}
CSV_COLUMNS = REQUIRED + SONAR + tuple(c for g in GROUPS.values() for c in g)


def _where(path: Path, row: int, column: str) -> str:
    return f"{path}: row {row}, column '{column}'"


def _numbers(frame: pd.DataFrame, column: str, path: Path, *, allow_empty: bool) -> FloatArray:
    """Float column (vectorised); errors name the file, the row and the column."""
    import pandas as pd  # noqa: PLC0415

    text = frame[column].str.strip()
    empty = (text == "").to_numpy()
    values = np.asarray(
        pd.to_numeric(text.where(~empty), errors="coerce").to_numpy(dtype=np.float64),
        dtype=np.float64,
    )
    spelled_nan = text.str.lower().isin(["nan", "-nan", "+nan"]).to_numpy()
    if not allow_empty and np.any(empty):
        raise LogFormatError(f"{_where(path, int(np.argmax(empty)) + 2, column)}: empty cell")
    if np.any(spelled_nan):
        row = int(np.argmax(spelled_nan)) + 2
        raise LogFormatError(f"{_where(path, row, column)}: NaN is not allowed")
    bad = np.isnan(values) & ~empty
    if np.any(bad):
        i = int(np.argmax(bad))
        raise LogFormatError(f"{_where(path, i + 2, column)}: {text.iloc[i]!r} is not a number")
    return values


def _finite(values: FloatArray, column: str, path: Path, allow_inf: bool = False) -> None:
    bad = ~np.isfinite(values) & ~np.isnan(values)
    if allow_inf:
        bad &= values < 0
    if np.any(bad):
        row = int(np.argmax(bad)) + 2
        raise LogFormatError(f"{_where(path, row, column)}: {values[row - 2]} is not finite")


_EXACT = 2.0**53  # integers beyond this are not exact in float64


def _counts(frame: pd.DataFrame, column: str, path: Path) -> IntArray:
    """Whole encoder counts; ``20`` and ``20.0`` are accepted, ``20.5`` and text are not."""
    import pandas as pd  # noqa: PLC0415

    text = frame[column].str.strip()
    exact = pd.to_numeric(text, errors="coerce")
    if exact.dtype.kind == "i":  # every cell an integer that fits int64
        return np.asarray(exact.to_numpy(dtype=np.int64), dtype=np.int64)
    values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=np.float64)
    whole = np.isfinite(values) & (np.abs(values) < _EXACT) & (values == np.round(values))
    if not np.all(whole):
        i = int(np.argmax(~whole))
        reason = (
            "out of range"
            if np.isfinite(values[i]) and abs(values[i]) >= _EXACT
            else ("not a whole count")
        )
        raise LogFormatError(f"{_where(path, i + 2, column)}: {text.iloc[i]!r} is {reason}")
    return np.asarray(values.astype(np.int64), dtype=np.int64)


def _check_layout(raw: bytes, path: Path, *, strict: bool) -> bytes:
    """``raw`` without a cut-short last row; refuse what pandas would misread.

    Refused: duplicate header names (pandas would silently rename one), rows with more
    non-empty cells than the header (a trailing comma, an empty extra cell, is fine) and a
    quote that opens a field without closing it on its line (the rest of the file would
    become one cell). A last row without a line end is a log cut mid-row (with fewer cells
    than the header, or with a last cell that may be cut short): it is dropped with a
    :class:`DamagedLogWarning` (refused with ``strict``).
    """
    lines = raw.decode("utf-8-sig", errors="replace").splitlines()
    rows = csv.reader(lines)
    names = [n.strip() for n in next(rows, [])]
    if rows.line_num > 1:
        raise LogFormatError(f"{path}: row 1 (header): a quote opens a field that never closes")
    seen: set[str] = set()
    for name in names:
        if name and name in seen:
            raise LogFormatError(f"{path}: row 1 (header): column '{name}' appears twice")
        seen.add(name)
    number, row = 1, names
    try:
        for row in rows:
            number += 1
            if rows.line_num != number:
                raise LogFormatError(
                    f"{path}: row {number}: a quote opens a field that does not close on its line"
                )
            if len(row) > len(names) and any(cell.strip() for cell in row[len(names) :]):
                raise LogFormatError(
                    f"{path}: row {number}: {len(row)} cells but the header names {len(names)}"
                )
    except csv.Error as err:  # a cell beyond the csv module's field size limit
        what = (
            "a quote opens a field that does not close on its line"
            if rows.line_num > number + 1
            else "unreadable row"
        )
        raise LogFormatError(f"{path}: row {number + 1}: {what} ({err})") from err
    if number > 1 and not raw.endswith((b"\n", b"\r")):
        what = (
            f"{path}: row {number}: the last row is cut short ({len(row)} of {len(names)} "
            "cells, no line end): the log is truncated"
            if len(row) < len(names)
            else f"{path}: row {number}: the last row has no line end, so its last cell may "
            "be cut short: the log is truncated"
        )
        if strict:
            raise LogFormatError(what)
        kept = f"dropped that row and kept the {number - 2} complete rows before it"
        warnings.warn(f"{what}; {kept}", DamagedLogWarning, stacklevel=3)
        return raw[: raw.rfind(b"\n") + 1]
    return raw


def read_csv_log(path: Path, robot: Robot | None = None, *, strict: bool = False) -> RunLog:
    """Read a CSV calibration log into a :class:`RunLog`.

    Args:
        path: The CSV file.
        robot: Robot description (for ``encoder_bits``); stored in the run's metadata.
        strict: Refuse a log cut mid-row instead of dropping its partial last row.

    Raises:
        LogFormatError: Unreadable file, missing column, an invalid cell or an unclosed
            quote, or (``strict``) a cut-short last row; the message names the file, the row
            (1 is the header) and the column.
    """
    import pandas as pd  # noqa: PLC0415 - pandas is slow to import

    try:
        raw = path.read_bytes()
    except OSError as err:
        raise LogFormatError(f"{path}: cannot read CSV ({err.strerror or err})") from err
    sha256 = hashlib.sha256(raw).hexdigest()
    from formats.csv_fast import clean_run  # noqa: PLC0415 - it imports this module

    fast = clean_run(raw, path, robot, sha256)
    if fast is not None:
        return fast
    raw = _check_layout(raw, path, strict=strict)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", pd.errors.ParserWarning)  # trailing commas
            frame = pd.read_csv(
                io.BytesIO(raw),
                dtype=str,
                keep_default_na=False,
                skipinitialspace=True,
                index_col=False,
                skip_blank_lines=False,
                encoding="utf-8-sig",
            ).fillna("")
    except (UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        raise LogFormatError(f"{path}: cannot read CSV ({' '.join(str(err).split())})") from err
    frame.columns = [str(c).strip() for c in frame.columns]
    blank = (frame == "").all(axis=1).to_numpy()
    last = len(frame) - int(np.argmax(~blank[::-1])) if not blank.all() else 0
    frame = frame.iloc[:last]  # trailing blank lines
    missing = [c for c in REQUIRED if c not in frame.columns]
    if missing:
        raise LogFormatError(
            f"{path}: row 1 (header): missing required column(s) {', '.join(missing)}"
        )
    unknown = [c for c in frame.columns if c not in CSV_COLUMNS]
    if unknown:
        warnings.warn(
            f"{path}: ignoring unknown column(s) {', '.join(unknown)}",
            UnknownColumnWarning,
            stacklevel=2,
        )
    if len(frame) == 0:
        raise LogFormatError(f"{path}: no data rows")

    t = _numbers(frame, "t", path, allow_empty=False)
    _finite(t, "t", path)
    steps = np.diff(t)
    if np.any(steps <= 0):
        row = int(np.argmax(steps <= 0)) + 3
        raise LogFormatError(f"{path}: row {row}, column 't': time must strictly increase")
    too_large = np.abs(t) >= 9.2e9  # int64 nanoseconds
    if np.any(too_large):
        row = int(np.argmax(too_large)) + 2
        raise LogFormatError(f"{_where(path, row, 't')}: {t[row - 2]} s is out of range")
    time_ns = np.round(t * 1e9).astype(np.int64)
    same = np.diff(time_ns) <= 0
    if np.any(same):
        row = int(np.argmax(same)) + 3
        raise LogFormatError(f"{_where(path, row, 't')}: time repeats at nanosecond resolution")
    ticks = np.column_stack([_counts(frame, c, path) for c in ("ticks_left", "ticks_right")])
    if robot is not None and robot.encoder_bits is not None:
        ticks = unwrap_counts(ticks, robot.encoder_bits)

    channels = []
    for column in SONAR:
        if column not in frame.columns:
            channels.append(SonarChannel.empty())
            continue
        values = _numbers(frame, column, path, allow_empty=True)
        _finite(values, column, path, allow_inf=True)
        if np.any(values < 0):
            row = int(np.argmax(values < 0)) + 2
            raise LogFormatError(f"{path}: row {row}, column '{column}': negative range")
        present = ~np.isnan(values)
        channels.append(SonarChannel(time_ns[present], values[present]))

    optional: dict[str, FloatArray | None] = {}
    for name, columns in GROUPS.items():
        have = [c for c in columns if c in frame.columns]
        if not have:
            optional[name] = None
            continue
        if len(have) != len(columns):
            lacking = [c for c in columns if c not in frame.columns]
            raise LogFormatError(
                f"{path}: column(s) {', '.join(lacking)} missing "
                f"(needed together with {', '.join(have)})"
            )
        block = np.column_stack([_numbers(frame, c, path, allow_empty=False) for c in columns])
        for j, c in enumerate(columns):
            _finite(block[:, j], c, path)
        optional[name] = block
    if optional["gains"] is not None and np.any(optional["gains"] <= 0):
        bad = np.argwhere(optional["gains"] <= 0)[0]
        raise LogFormatError(
            f"{path}: row {bad[0] + 2}, column '{GROUPS['gains'][bad[1]]}': gains must be positive"
        )
    metadata = RunMetadata(source=str(path), sha256=sha256, robot=robot, fmt="csv")
    try:
        return RunLog(
            time_ns=time_ns,
            ticks=ticks,
            sonar_front=channels[0],
            sonar_rear=channels[1],
            commands=optional["commands"],
            gains=optional["gains"],
            truth=optional["truth"],
            metadata=metadata,
        )
    except RunModelError as err:
        raise LogFormatError(f"{path}: {err}") from err


def _cell(value: float) -> str:
    return repr(float(value)) if math.isfinite(value) else ("inf" if value > 0 else "nan")


def write_csv_log(path: Path, run: RunLog) -> None:
    """Write ``run`` as CSV (atomically). Floats keep all digits, so a read gives them back.

    Sonar readings are placed on the row whose time equals theirs.

    Raises:
        LogFormatError: A sonar reading's time is not one of the run's sample times.
        OutputError: The run carries laser scans, IMU messages or a pose reference (CSV has
            no columns for them), or the file cannot be written.
    """
    held = (("scan", "laser scans"), ("imu", "IMU messages"), ("reference", "a pose reference"))
    for name, what in held:
        if getattr(run, name) is not None:
            raise OutputError(f"{path}: CSV cannot hold {what}: write .mcap or a bag")
    n = run.time_ns.size
    columns: dict[str, list[str]] = {
        "t": [repr(float(v)) for v in run.time_ns * 1e-9],
        "ticks_left": [str(int(v)) for v in run.ticks[:, 0]],
        "ticks_right": [str(int(v)) for v in run.ticks[:, 1]],
    }
    for name, channel in zip(SONAR, (run.sonar_front, run.sonar_rear), strict=True):
        cells = [""] * n
        rows = np.searchsorted(run.time_ns, channel.time_ns)
        if np.any(rows >= n) or np.any(run.time_ns[np.minimum(rows, n - 1)] != channel.time_ns):
            raise LogFormatError(f"{path}: {name} readings must fall on sample times for CSV")
        if np.any(np.diff(rows) == 0):
            raise LogFormatError(f"{path}: two {name} readings on one sample time")
        for row, value in zip(rows.tolist(), channel.range_m.tolist(), strict=True):
            cells[row] = _cell(value)
        columns[name] = cells
    for name, names in GROUPS.items():
        block = getattr(run, name)
        if block is not None:
            for j, c in enumerate(names):
                columns[c] = [_cell(v) for v in block[:, j]]
    header = ",".join(columns)
    body = "\n".join(",".join(row) for row in zip(*columns.values(), strict=True))
    text = header + "\n" + body + "\n"
    atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))

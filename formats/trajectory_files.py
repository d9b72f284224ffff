"""Trajectory files for trajectory-comparison tools (evo, the TUM RGB-D benchmark tools).

TUM format: one pose per line, ``t x y z qx qy qz qw`` separated by single spaces, ``t`` in
seconds (float), positions in metres, the orientation as a unit quaternion (Hamilton,
``w`` last). A planar pose ``(x, y, yaw)`` is written with ``z = 0`` and the quaternion of
the rotation by ``yaw`` about z: ``(0, 0, sin(yaw/2), cos(yaw/2))``. No header (evo reads
``#`` comments, other tools do not). The CSV form holds the same columns and the yaw
(rad), with a header line: ``time_s,x_m,y_m,z_m,qx,qy,qz,qw,yaw_rad``.

Both are written atomically (:func:`formats.atomic.atomic_write`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from formats.atomic import atomic_write
from formats.errors import OutputError

__all__ = ["TRAJECTORY_CSV_HEADER", "tum_rows", "write_trajectory_csv", "write_tum"]

FloatArray = npt.NDArray[np.float64]

TRAJECTORY_CSV_HEADER = "time_s,x_m,y_m,z_m,qx,qy,qz,qw,yaw_rad"


def tum_rows(time_s: FloatArray, x: FloatArray, y: FloatArray, yaw: FloatArray) -> FloatArray:
    """The TUM columns ``t x y z qx qy qz qw`` of a planar trajectory, shape ``(n, 8)``.

    Args:
        time_s: Times (s), shape ``(n,)``.
        x: Positions x (m), shape ``(n,)``.
        y: Positions y (m), shape ``(n,)``.
        yaw: Headings (rad), shape ``(n,)``.

    Raises:
        OutputError: Arrays of different lengths or with non-finite values.
    """
    columns = [np.asarray(v, dtype=np.float64) for v in (time_s, x, y, yaw)]
    if any(c.ndim != 1 or c.shape != columns[0].shape for c in columns):
        raise OutputError("trajectory: time, x, y and yaw must be 1-D arrays of one length")
    if not all(np.all(np.isfinite(c)) for c in columns):
        raise OutputError("trajectory: non-finite value")
    t, px, py, psi = columns
    zero = np.zeros_like(t)
    half = 0.5 * psi
    return np.column_stack([t, px, py, zero, zero, zero, np.sin(half), np.cos(half)])


def _lines(rows: FloatArray, sep: str) -> str:
    # time with nanosecond resolution; the rest round-trips exactly (17 significant digits)
    return "".join(
        sep.join([f"{row[0]:.9f}", *(f"{v:.17g}" for v in row[1:])]) + "\n" for row in rows
    )


def write_tum(
    path: Path, time_s: FloatArray, x: FloatArray, y: FloatArray, yaw: FloatArray
) -> None:
    """Write a planar trajectory as a TUM file (see the module docstring), atomically.

    Raises:
        OutputError: Bad arrays (see :func:`tum_rows`) or the write failed.
    """
    text = _lines(tum_rows(time_s, x, y, yaw), " ")
    atomic_write(path, lambda tmp: tmp.write_text(text, encoding="ascii"))


def write_trajectory_csv(
    path: Path, time_s: FloatArray, x: FloatArray, y: FloatArray, yaw: FloatArray
) -> None:
    """Write a planar trajectory as CSV with a header (see the module docstring), atomically.

    Raises:
        OutputError: Bad arrays (see :func:`tum_rows`) or the write failed.
    """
    rows = np.column_stack([tum_rows(time_s, x, y, yaw), np.asarray(yaw, dtype=np.float64)])
    text = TRAJECTORY_CSV_HEADER + "\n" + _lines(rows, ",")
    atomic_write(path, lambda tmp: tmp.write_text(text, encoding="ascii"))

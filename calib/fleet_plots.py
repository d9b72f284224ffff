"""The history plot of ``calib history --plot``: a robot's ratio against the log's date.

As :mod:`calib.plots`: the plot function takes a matplotlib ``Axes`` first and returns the
artists it drew; :func:`history_figure` builds an off-screen ``Figure`` without pyplot; only
the CLI saves it. matplotlib is imported only here, and only when a figure is built.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from calib.fleet_drift import RobotDrift
from calib.fleet_history import StoreRow

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.container import ErrorbarContainer
    from matplotlib.figure import Figure

__all__ = ["history_figure", "plot_history"]


def _dates(rows: list[StoreRow]) -> np.ndarray:
    return np.array([r.start_ns for r in rows], dtype="datetime64[ns]")


def _artists(container: ErrorbarContainer) -> list[Artist]:
    line, caps, bars = container.lines
    return [a for a in (line, *caps, *bars) if a is not None]


def _errorbars(ax: Axes, rows: list[StoreRow], label: str, fmt: str, color: str) -> list[Artist]:
    if not rows:
        return []
    ratio = np.array([r.ratio for r in rows])
    low, high = np.array([r.ratio_low for r in rows]), np.array([r.ratio_high for r in rows])
    container = ax.errorbar(
        _dates(rows),
        ratio,
        yerr=[ratio - low, high - ratio],
        fmt=fmt,
        capsize=3,
        label=label,
        color=color,
    )
    return _artists(container)


def plot_history(ax: Axes, drift: RobotDrift, bound: float) -> list[Artist]:
    """The robot's ratio (dimensionless) and 95 % interval against the log's date (UTC).

    Drawn: the converged calibrations analysed (points with error bars), those removed as
    outliers (red crosses), converged calibrations before a set baseline (grey), calibrations
    that did not converge or were refused (hollow triangles at their ratio, at the top or
    bottom edge when it is off the scale of the converged ones), failed logs (triangles
    along the bottom edge), the baseline (line) with the band
    baseline +- ``bound`` shaded, and the detected change: a level shift as a dashed vertical
    line at its first log with the two levels, a trend as its fitted line.

    Args:
        ax: Where to draw.
        drift: The robot's drift report (:func:`calib.fleet_drift.analyse`).
        bound: The drift bound (ratio, dimensionless).
    """
    artists: list[Artist] = []
    analysed = set(drift.analysed)
    outliers = set(drift.outliers)
    dated = [r for r in drift.series.rows if r.start_ns is not None]
    used = [r for r in drift.analysed if r not in outliers]
    earlier = [r for r in dated if r.usable and r not in analysed]
    others = [r for r in dated if not r.usable]
    artists += _errorbars(ax, earlier, "before the baseline", "o", color="0.6")
    artists += _errorbars(ax, used, "converged (95 % interval)", "o", color="C0")
    artists += _errorbars(ax, list(drift.outliers), "outlier (not used)", "x", color="C3")
    low, high = _scale(drift, bound)
    with_ratio = [r for r in others if math.isfinite(r.ratio)]
    if with_ratio:
        artists += ax.plot(
            _dates(with_ratio),
            np.clip([r.ratio for r in with_ratio], low, high),
            "v",
            markerfacecolor="none",
            color="C1",
            clip_on=False,
            label="not converged / refused",
        )
    without = [r for r in others if not math.isfinite(r.ratio)]
    if without:
        artists += ax.plot(
            _dates(without),
            np.full(len(without), 0.03),
            "v",
            color="C1",
            transform=ax.get_xaxis_transform(),
            clip_on=False,
            label="failed (no ratio)",
        )
    base = drift.baseline
    if base is not None:
        artists.append(ax.axhline(base.ratio, color="C2", linewidth=1, label="baseline"))
        artists.append(
            ax.axhspan(
                base.ratio - bound,
                base.ratio + bound,
                color="C2",
                alpha=0.12,
                label=f"baseline \N{PLUS-MINUS SIGN} bound ({bound:g})",
            )
        )
    artists += _change(ax, drift, used)
    if math.isfinite(low):
        ax.set_ylim(low, high)
    ax.set_xlabel("log date (UTC)")
    ax.set_ylabel("wheel diameter ratio $d_R/d_L$")
    ax.grid(visible=True, alpha=0.3)
    return artists


def _scale(drift: RobotDrift, bound: float) -> tuple[float, float]:
    """The ratio axis: the converged rows' intervals and the band, 5 % margins (NaN: none)."""
    ends = [v for r in drift.series.usable for v in (r.ratio_low, r.ratio_high)]
    if drift.baseline is not None:
        ends += [drift.baseline.ratio - bound, drift.baseline.ratio + bound]
    if not ends:
        return math.nan, math.nan
    margin = 0.05 * (max(ends) - min(ends))
    return min(ends) - margin, max(ends) + margin


def _change(ax: Axes, drift: RobotDrift, used: list[StoreRow]) -> list[Artist]:
    change, at = drift.change, drift.change_row
    if at is None or not used:
        return []
    if change.kind == "shift" and change.shift is not None:
        s = change.shift
        before = [r for r in used if (r.start_ns or 0) < (at.start_ns or 0)]
        after = [r for r in used if (r.start_ns or 0) >= (at.start_ns or 0)]
        drawn: list[Artist] = [
            ax.axvline(
                _dates([at])[0],
                color="C3",
                linestyle="--",
                label=f"level shift {s.size:+.2e} \N{PLUS-MINUS SIGN} {s.size_sigma:.1e}",
            )
        ]
        for rows, level in ((before, s.before), (after, s.after)):
            if rows:
                drawn += ax.plot(_dates([rows[0], rows[-1]]), [level, level], color="C3")
        return drawn
    if change.kind == "trend" and change.trend is not None:
        t = change.trend
        return list(
            ax.plot(
                _dates([used[0], used[-1]]),
                [t.start, t.end],
                color="C3",
                linestyle="--",
                label=f"trend {t.total:+.2e} \N{PLUS-MINUS SIGN} {t.total_sigma:.1e} "
                "over the period",
            )
        )
    return []


def history_figure(drift: RobotDrift, bound: float) -> Figure:
    """The history plot of one robot as an off-screen figure (see :func:`plot_history`)."""
    from matplotlib.figure import Figure  # noqa: PLC0415 - keep the CLI fast to start

    fig = Figure(figsize=(9, 5), layout="constrained")
    ax = fig.add_subplot()
    plot_history(ax, drift, bound)
    check = drift.bound
    verdict = (
        "no converged calibration"
        if check is None
        else f"latest - baseline = {check.difference:+.2e}, "
        + ("BEYOND the bound" if check.beyond else "within the bound")
    )
    ax.set_title(
        f"{drift.series.robot_id} ({drift.series.method}): change: {drift.change.kind}; {verdict}",
        fontsize="medium",
    )
    ax.legend(fontsize="small", loc="best")
    fig.autofmt_xdate()
    return fig

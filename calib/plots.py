"""Plot functions: each takes a matplotlib ``Axes`` first and returns the artists it drew.

Only the CLI (and :mod:`calib.results_dir`, for ``--save-results``) saves figures; the
``*_figure`` functions build off-screen ``Figure`` objects without touching pyplot's global
state.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from replay.scenarios import Scenario
from replay.simulator import SimResult

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from calib.replaying import VariantReplay
    from calib.simulation import SimulationReport
    from calib.trajectory import LateralError, Trajectory

__all__ = [
    "comparison_figure",
    "no_data",
    "path_figure",
    "plot_gain_convergence",
    "plot_lateral_error",
    "plot_orientation_error",
    "plot_paths",
    "plot_trajectory",
    "scenario_figure",
    "summary_table",
]


def plot_orientation_error(ax: Axes, result: SimResult, label: str) -> list[Artist]:
    """Orientation error (deg) against distance travelled (m), as Fig. 13(a)/16(a)."""
    lines = ax.plot(result.distance, np.degrees(result.errors.orientation), label=label)
    ax.set_xlabel("distance travelled (m)")
    ax.set_ylabel("orientation error (deg)")
    return list(lines)


def plot_gain_convergence(ax: Axes, result: SimResult, label: str) -> list[Artist]:
    """Encoder compensation gain ``c2^R`` in force against distance (m), as Fig. 13(b)."""
    lines = ax.step(result.distance, result.compensation[:, 1], where="post", label=label)
    ax.set_xlabel("distance travelled (m)")
    ax.set_ylabel("encoder compensation gain $c_2^R$")
    return list(lines)


def plot_trajectory(ax: Axes, result: SimResult, label: str) -> list[Artist]:
    """True path ``y`` against ``x`` (m), as Fig. 13(c) and Fig. 17."""
    lines = ax.plot(result.pose[:, 0], result.pose[:, 1], label=label)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return list(lines)


def scenario_figure(report: SimulationReport) -> Figure:
    """The scenario's figure: three panels (orientation, gain, path) or the square's path."""
    from matplotlib.figure import Figure  # noqa: PLC0415 - keep the CLI fast to start

    runs = report.runs
    labelled = [
        (s.label, r)
        for s, r in zip(
            report.summaries,
            [r for r in (runs.calibration, runs.without, runs.with_) if r is not None],
            strict=True,
        )
    ]
    if runs.scenario is Scenario.SQUARE:
        fig = Figure(figsize=(6, 6), layout="constrained")
        ax = fig.add_subplot()
        for label, run in labelled:
            if run is not runs.calibration:
                plot_trajectory(ax, run, label)
                ax.plot(*run.final_pose[:2], "o")
        ax.set_aspect("equal")
        ax.set_title(f"2 m x 2 m square, clockwise (d^R/d^L = {report.ratio:g})")
        ax.legend()
        return fig
    fig = Figure(figsize=(7, 10), layout="constrained")
    axes = fig.subplots(3, 1)
    for label, run in labelled:
        plot_orientation_error(axes[0], run, label)
        plot_gain_convergence(axes[1], run, label)
        plot_trajectory(axes[2], run, label)
    titles = ("(a) orientation error", "(b) encoder compensation gain", "(c) trajectory")
    for ax, title in zip(axes, titles, strict=True):
        ax.set_title(title)
        ax.grid(visible=True, alpha=0.3)
        ax.legend()
    fig.suptitle(f"{runs.scenario.value}: d^R/d^L = {report.ratio:g}, seed {report.seed}")
    return fig


def comparison_figure(replays: Sequence[VariantReplay]) -> Figure:
    """Replayed gain and counterfactual orientation of each variant against travel."""
    from matplotlib.figure import Figure  # noqa: PLC0415

    fig = Figure(figsize=(7, 7), layout="constrained")
    gain_ax, theta_ax = fig.subplots(2, 1)
    for r in replays:
        gain_ax.step(r.travel, r.gains, where="post", label=r.variant.name)
        theta_ax.plot(r.travel, np.degrees(r.theta), label=r.variant.name)
    gain_ax.set_ylabel("encoder compensation gain $c_2^R$")
    theta_ax.set_ylabel("orientation error (deg)")
    for ax in (gain_ax, theta_ax):
        ax.set_xlabel("distance travelled (m)")
        ax.grid(visible=True, alpha=0.3)
        ax.legend()
    return fig


def no_data(ax: Axes, message: str) -> list[Artist]:
    """Say on the axes that there is nothing to plot (instead of empty axes)."""
    ax.set_axis_off()
    text = ax.text(
        0.5,
        0.5,
        "\n".join(textwrap.wrap(message, 60)),
        ha="center",
        va="center",
        transform=ax.transAxes,
        fontsize=11,
        color="0.3",
    )
    return [text]


_TRACK_STYLES = {"nominal": "-", "calibrated": "-", "reference": "k:"}


def plot_paths(ax: Axes, trajectories: Sequence[Trajectory]) -> list[Artist]:
    """Paths ``y`` against ``x`` (m), each labelled by its ``label``.

    The aspect is left to fill the axes (not equal): a drift of centimetres over metres
    stays visible (:func:`path_figure` uses equal axes only when the lateral extent is at
    least 0.3 of the longitudinal one, where equal axes hide nothing).
    """
    artists: list[Artist] = []
    for tr in trajectories:
        style = _TRACK_STYLES.get(tr.label.split(":")[0], "-")
        artists += ax.plot(tr.x, tr.y, style, label=tr.label)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return artists


def plot_lateral_error(ax: Axes, errors: Sequence[tuple[str, LateralError]]) -> list[Artist]:
    """Lateral error (m) of each dead reckoning against distance travelled (m)."""
    artists: list[Artist] = []
    for label, err in errors:
        artists += ax.plot(err.distance, err.error, label=label)
    artists.append(ax.axhline(0.0, color="k", lw=0.8))
    ax.set_xlabel("distance travelled (m)")
    ax.set_ylabel("lateral error (m)")
    return artists


def path_figure(
    trajectories: Sequence[Trajectory],
    errors: Sequence[tuple[str, LateralError]],
    against: str,
    missing: str = "",
) -> Figure:
    """The path (a) and the lateral error against distance (b) of the dead reckonings.

    Args:
        trajectories: Dead reckonings and the reference (already in the odometry frame).
        errors: ``(label, lateral error)`` of each dead reckoning.
        against: What the errors are against (``reference``, ``wall line``).
        missing: Why there are no lateral errors (shown on panel b when ``errors`` is empty).
    """
    from matplotlib.figure import Figure  # noqa: PLC0415

    fig = Figure(figsize=(8, 6), layout="constrained")
    path_ax, lateral_ax = fig.subplots(2, 1, height_ratios=(3, 2))
    plot_paths(path_ax, trajectories)
    spans = [
        float(np.ptp(np.concatenate([getattr(t, axis) for t in trajectories])))
        for axis in ("x", "y")
        if trajectories
    ]
    if len(spans) == 2 and spans[1] >= 0.3 * spans[0]:
        path_ax.set_aspect("equal", adjustable="datalim")
        path_ax.set_title("(a) path (axes to scale)")
    else:
        path_ax.set_title("(a) path (axes not to scale: y is stretched to show the drift)")
    path_ax.grid(visible=True, alpha=0.3)
    path_ax.legend(fontsize=8)
    if errors:
        plot_lateral_error(lateral_ax, errors)
        lateral_ax.set_title(f"(b) lateral error against the {against}")
        lateral_ax.grid(visible=True, alpha=0.3)
        lateral_ax.legend(fontsize=8)
    else:
        no_data(lateral_ax, missing or "no reference in this log: no lateral error")
    return fig


def summary_table(
    ax: Axes, rows: Sequence[tuple[str, str]], fontsize: float = 8.0
) -> list[Artist]:
    """A two-column table (quantity, value) filling the axes; long values wrap.

    Values wrap at the number of characters the value column holds at ``fontsize`` with the
    widest common glyphs (0.7 em, a conservative bound), so no text leaves its cell; they
    wrap at spaces (not inside a hyphenated word such as ``least-squares``).

    Args:
        ax: Axes to draw in (its frame is switched off).
        rows: ``(quantity, value)`` pairs.
        fontsize: Font size (pt).
    """
    from matplotlib.transforms import Bbox  # noqa: PLC0415

    ax.set_axis_off()
    widths = (0.24, 0.76)
    figure = ax.get_figure(root=True)
    inches = figure.get_figwidth() if figure is not None else 8.0
    axes_pt = ax.get_position().width * inches * 72.0
    chars = [max(8, int(w * axes_pt / (0.7 * fontsize)) - 2) for w in widths]
    wrapped = [
        tuple(
            "\n".join(
                textwrap.wrap(text, n, break_long_words=True, break_on_hyphens=False) or [""]
            )
            for text, n in zip(row, chars, strict=True)
        )
        for row in rows
    ]
    lines = [max(cell.count("\n") for cell in row) + 1 for row in wrapped]
    unit = 1.0 / max(sum(lines), 1)
    table = ax.table(
        cellText=[list(r) for r in wrapped],
        colWidths=widths,
        cellLoc="left",
        loc="upper center",
        bbox=Bbox.from_bounds(0.0, 0.0, 1.0, 1.0),
    )
    table.auto_set_font_size(False)
    table.set_fontsize(fontsize)
    for (row, _), cell in table.get_celld().items():
        cell.set_height(unit * lines[row])
        cell.PAD = 0.02
    return [table]

"""The ``report`` job: the paper's figures for one recorded run, as PDF pages and PNGs.

Pages: (1) orientation error without and with adaptation (Fig. 13a/16a), (2) gain
convergence (Fig. 13b/16b), (3) the path dead-reckoned with nominal and calibrated gains and
the log's reference where it has one (Fig. 13c; axes not to scale), with the lateral error
of both dead reckonings against the reference, or else against the sonars' wall line,
against the distance travelled, (4) raw and filtered sonar readings with the discarded ones
marked, (5) a summary page (a table, :mod:`calib.report_summary`: the estimate used, with
its method, interval and verdict, and "n/a" where a quantity does not apply); for a run that
turns through a full circle (a square), also (6) the final positions with and without
compensation (Fig. 17). A page whose data the log does not have says so on the page.

The calibrated path uses the gain file when given, else this log's estimate: the MRAC's
(sonar wall runs) or, when that gives none, the least-squares estimate's (ratio, and its
wheelbase when it estimates one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from calib.comparing import compare_variants
from calib.errors import CalibError
from calib.estimate import Estimate, estimate_gains
from calib.plots import no_data, path_figure, summary_table
from calib.report_summary import SummaryInputs, fmt, summary_numbers, summary_rows
from calib.robot_config import filter_config, sim_config
from calib.trajectory import (
    LateralError,
    Trajectory,
    aligned,
    dead_reckoned,
    lateral_error,
    reference_trajectory,
    wall_lateral_error,
)
from calib.variants import parse_variant
from formats.errors import FormatError
from formats.gains import GainFile
from formats.odom_wheels import wheel_source
from formats.robot import Robot
from formats.run import RunLog
from replay.path import square_path
from replay.scenarios import wall_config
from replay.simulator import OrientationSource, simulate
from replay.sonar import trimmed_mean

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from calib.methods import MethodResult

__all__ = [
    "Calibration",
    "Report",
    "build_report",
    "calibration_for",
    "path_page",
    "tracks",
]


@dataclass(frozen=True)
class Calibration:
    """The calibrated parameters a dead reckoning uses.

    Attributes:
        ratio: Diameter ratio ``d_R / d_L`` (NaN: none).
        wheelbase: Estimated wheelbase (m), or None for the nominal one.
        source: Where they came from (``gain file``, ``mrac``, ``lsq``, or ``none``).
        result: The least-squares estimate when ``source`` is ``lsq`` (its interval and
            verdict), else None.
        why: Why there is no ratio (``source`` ``none``), else empty.
    """

    ratio: float
    wheelbase: float | None = None
    source: str = "none"
    result: MethodResult | None = None
    why: str = ""


def _log_calibration(
    run: RunLog, robot: Robot, estimate: Estimate | None, wheelbase_source: str | None = None
) -> Calibration:
    """This log's estimate: the MRAC's when it gives a gain, else the least squares'.

    For wheels rebuilt from a controller's odometry the least squares get ``calib
    estimate``'s odometry verdict (refused on the built-in geometry, ``wheelbase_source``
    ``defaults``; None: where the wheelbase came from is unknown, only the separation is
    checked).
    """
    if estimate is not None and math.isfinite(estimate.ratio):
        return Calibration(estimate.ratio, None, "mrac")
    from calib.methods import run_method  # noqa: PLC0415 - avoid an import cycle

    mrac = f"mrac: {estimate.reason}; " if estimate is not None and estimate.reason else ""
    try:
        result = run_method("lsq", [run], robot)
    except (CalibError, FormatError, ValueError) as err:
        return Calibration(math.nan, why=f"{mrac}lsq: {err}")
    if not math.isfinite(result.ratio):
        return Calibration(math.nan, why=f"{mrac}lsq: {result.reason or 'no ratio'}")
    if wheel_source(run.metadata.mapping) == "odometry":
        from calib.job import _odometry_verdict  # noqa: PLC0415 - avoid an import cycle

        result = _odometry_verdict(result, robot, wheelbase_source or "unknown")
    wheelbase = result.wheelbase if result.wheelbase is not None and result.wheelbase > 0 else None
    return Calibration(result.ratio, wheelbase, "lsq", result)


def calibration_for(
    run: RunLog, robot: Robot, gains: GainFile | None, estimate: Estimate | None
) -> Calibration:
    """The gain file's parameters, else :func:`_log_calibration`'s."""
    if gains is not None:
        return Calibration(gains.ratio, gains.wheelbase, "gain file")
    return _log_calibration(run, robot, estimate)


def tracks(run: RunLog, robot: Robot, calibration: Calibration) -> tuple[Trajectory, ...]:
    """The nominal and (when there is a ratio) calibrated dead reckonings, and the reference.

    See :mod:`calib.trajectory` for the conventions; labels ``nominal``, ``calibrated`` and
    ``reference``.
    """
    out = [dead_reckoned(run, robot, label="nominal")]
    if math.isfinite(calibration.ratio):
        out.append(
            dead_reckoned(run, robot, calibration.ratio, calibration.wheelbase, "calibrated")
        )
    reference = reference_trajectory(run)
    if reference is not None:
        out.append(reference)
    return tuple(out)


def _errors(
    run: RunLog, robot: Robot, found: tuple[Trajectory, ...]
) -> tuple[list[tuple[str, LateralError]], str, str]:
    """Lateral errors of the dead reckonings, what they are against, or why there are none."""
    reference = next((t for t in found if t.label == "reference"), None)
    dead = [t for t in found if t.label != "reference"]
    if reference is not None:
        errors = [(t.label, lateral_error(t, reference)) for t in dead]
        if all(e.error.size for _, e in errors):
            return errors, "reference", ""
        return [], "reference", "the reference does not overlap the encoders in time"
    if run.sonar_front.time_ns.size == 0 or run.sonar_rear.time_ns.size == 0:
        return [], "", "no reference (ground truth or pose) and no sonar readings in this log"
    from calib.sources import NoHeadingSourceError, sonar_series  # noqa: PLC0415

    try:
        series = sonar_series(run, robot)
        return [(t.label, wall_lateral_error(t, series)) for t in dead], "wall line", ""
    except (NoHeadingSourceError, ValueError) as err:
        return [], "", f"no reference in this log and no usable wall line ({err})"


def path_page(run: RunLog, robot: Robot, found: tuple[Trajectory, ...]) -> Figure:
    """Page 3: the paths (the reference moved into the odometry frame) and lateral errors."""
    errors, against, missing = _errors(run, robot, found)
    nominal = found[0]
    shown = tuple(aligned(t, nominal) if t.label == "reference" else t for t in found)
    labels = {"nominal": "dead-reckoned, nominal", "reference": "reference"}
    shown = tuple(
        replace(t, label=labels.get(t.label, f"dead-reckoned, {t.label}")) for t in shown
    )
    named = [(labels.get(name, f"dead-reckoned, {name}"), e) for name, e in errors]
    fig = path_figure(shown, named, against, missing)
    fig.suptitle("path (Fig. 13c) and lateral error")
    return fig


@dataclass(frozen=True)
class Report:
    """The report's figures, in page order, with their short names, and what they show.

    Attributes:
        pages: ``(name, figure)`` in page order.
        trajectories: The dead reckonings and the reference (:func:`tracks`).
        summary: JSON-ready numbers of the summary page.
    """

    pages: tuple[tuple[str, Figure], ...]
    trajectories: tuple[Trajectory, ...] = ()
    summary: dict[str, Any] = field(default_factory=dict)


def _sonar_page(run: RunLog, robot: Robot) -> Figure:
    from matplotlib.figure import Figure  # noqa: PLC0415

    fig = Figure(figsize=(8, 6), layout="constrained")
    fig.suptitle("sonar readings: raw, discarded by the filter, filtered")
    if run.sonar_front.time_ns.size == 0 and run.sonar_rear.time_ns.size == 0:
        no_data(fig.subplots(), "no sonar readings in this log")
        return fig
    axes = fig.subplots(2, 1, sharex=True)
    config = filter_config(robot)
    n = config.readings_per_measurement
    for ax, (name, channel) in zip(
        axes, (("front", run.sonar_front), ("rear", run.sonar_rear)), strict=True
    ):
        if channel.time_ns.size == 0:
            no_data(ax, f"no {name} sonar readings in this log")
            continue
        t = run.seconds(channel.time_ns)
        k = t.size // n
        values, kept = trimmed_mean(channel.range_m[: k * n].reshape(k, n), config)
        drop = ~kept.reshape(-1)
        finite = np.isfinite(channel.range_m)
        ax.plot(t[finite], channel.range_m[finite], ".", ms=2, label="readings")
        ax.plot(
            t[: k * n][drop & finite[: k * n]],
            channel.range_m[: k * n][drop & finite[: k * n]],
            "x",
            color="red",
            ms=4,
            label="discarded",
        )
        ax.step(t[n - 1 : k * n : n], values, where="post", label="filtered")
        ax.set_ylabel(f"{name} range (m)")
        ax.legend(loc="best")
    axes[-1].set_xlabel("time (s)")
    return fig


def _square_page(run: RunLog, robot: Robot, ratio: float, found: tuple[Trajectory, ...]) -> Figure:
    """Fig. 17: final positions of a 2 m x 2 m clockwise square with and without the gain.

    Simulated with the robot file's robot whose true diameter ratio is the calibrated one
    (when known); the log's own dead-reckoned and true final positions are marked too.
    """
    from matplotlib.figure import Figure  # noqa: PLC0415

    fig = Figure(figsize=(6, 6), layout="constrained")
    ax = fig.subplots()
    if math.isfinite(ratio):
        base = replace(wall_config(ratio), orientation_source=OrientationSource.NONE)
        config = sim_config(robot, ratio, False, base)
        path = square_path(2.0, 0.4, 0.15, clockwise=True)
        for label, gain, marker in (
            ("without compensation", 1.0, "o"),
            ("with the calibrated gain", ratio, "s"),
        ):
            end = simulate(replace(config, compensation=(1.0, gain)), path).final_pose
            ax.plot(end[0], end[1], marker, ms=8, label=f"simulated square, {label}")
    for tr in found:
        if tr.label == "nominal":
            ax.plot(tr.x[-1], tr.y[-1], "x", label="this log: dead-reckoned, nominal gains")
        elif tr.label == "calibrated":
            ax.plot(tr.x[-1], tr.y[-1], "+", ms=10, label="this log: dead-reckoned, calibrated")
    if run.truth is not None:
        end = run.truth[-1, :2] - run.truth[0, :2]
        ax.plot(*end, "k*", ms=10, label="this log: true final position")
    ax.plot(0.0, 0.0, "k.", ms=6, label="start")
    ax.set(xlabel="x (m)", ylabel="y (m)", title="square path: final positions (Fig. 17)")
    ax.axis("equal")
    ax.legend(fontsize=7)
    return fig


def _replay_pages(
    replays: list[Any], estimate: Estimate
) -> tuple[tuple[str, Figure], tuple[str, Figure]]:
    """Pages 1 and 2: orientation error and gain convergence of the replayed MRAC."""
    from matplotlib.figure import Figure  # noqa: PLC0415

    orient = Figure(figsize=(8, 5), layout="constrained")
    gain = Figure(figsize=(8, 5), layout="constrained")
    o_ax, g_ax = orient.subplots(), gain.subplots()
    orient.suptitle("orientation error (Fig. 13a / 16a)")
    gain.suptitle("gain convergence (Fig. 13b / 16b)")
    if replays[0].gains.size == 0:
        why = (
            "no sonar orientations in this log: the orientation error and the gain "
            "convergence are the MRAC replayed over the side sonars' wall orientations"
        )
        no_data(o_ax, why)
        no_data(g_ax, why)
        return ("orientation", orient), ("gain", gain)
    for label, r in zip(("A: without adaptation", "B: with adaptation"), replays, strict=True):
        o_ax.plot(r.travel, np.degrees(r.theta), label=label)
    o_ax.set(xlabel="distance travelled (m)", ylabel="orientation error (deg)")
    o_ax.legend()
    g_ax.step(replays[1].travel, replays[1].gains, where="post", label="replayed adaptation")
    if math.isfinite(estimate.c_right):
        g_ax.axhline(estimate.c_right, color="k", ls="--", label="converged gain")
        g_ax.axhspan(*estimate.ci95, color="k", alpha=0.1, label="95 % interval")
    g_ax.set(xlabel="distance travelled (m)", ylabel="encoder compensation gain $c_2^R$")
    g_ax.legend()
    return ("orientation", orient), ("gain", gain)


def _num(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _final_errors(run: RunLog, robot: Robot, found: tuple[Trajectory, ...]) -> dict[str, Any]:
    errors, against, missing = _errors(run, robot, found)
    return {
        "against": against or None,
        "final_m": {name: _num(float(e.error[-1])) for name, e in errors},
        "missing": missing or None,
    }


def build_report(
    run: RunLog,
    robot: Robot,
    gains: GainFile | None = None,
    *,
    wheelbase_source: str | None = None,
) -> Report:
    """Figures of the report (matplotlib ``Figure`` objects, not saved) and its numbers.

    The summary page and ``Report.summary`` show this log's estimate (:func:`_log_calibration`:
    the one the calibrated path uses without a gain file) and the calibration used.

    Args:
        run: The log.
        robot: Its robot description.
        gains: Gain file for the calibrated path (None: this log's estimate).
        wheelbase_source: Where the robot's wheelbase came from (``ResolvedRobot.key_sources``;
            ``defaults`` refuses an estimate from wheels rebuilt from odometry, as ``calib
            estimate`` does); None when unknown.
    """
    from matplotlib.figure import Figure  # noqa: PLC0415

    estimate: Estimate = estimate_gains(run, robot)
    own = _log_calibration(run, robot, estimate, wheelbase_source)
    calibration = calibration_for(run, robot, gains, estimate) if gains is not None else own
    replays, rows = compare_variants(
        run, robot, [parse_variant("without:adapt=off"), parse_variant("with")]
    )
    pages: list[tuple[str, Figure]] = list(_replay_pages(replays, estimate))
    found = tracks(run, robot, calibration)
    pages.append(("path", path_page(run, robot, found)))
    pages.append(("sonar", _sonar_page(run, robot)))
    inputs = SummaryInputs(
        run=run,
        robot=robot,
        estimate=estimate,
        used=own.source,
        lsq=own.result,
        why_none=own.why,
        calibration=(calibration.ratio, calibration.wheelbase, calibration.source),
        contours=(rows[0].final_contour_m, rows[1].final_contour_m),
        lateral=_final_errors(run, robot, found),
    )
    table = summary_rows(inputs)
    if gains is not None:
        file_row = ("gain file", f"c_right/c_left = {fmt(gains.ratio)} ({gains.source_file})")
        table.insert(2, file_row)
    summary = Figure(figsize=(8, 6), layout="constrained")
    summary_table(summary.subplots(), table)
    summary.suptitle("summary")
    pages.append(("summary", summary))
    nominal = found[0]
    if abs(nominal.yaw[-1] - nominal.yaw[0]) > 1.5 * math.pi:
        pages.append(("square", _square_page(run, robot, calibration.ratio, found)))
    numbers = summary_numbers(inputs, [name for name, _ in pages])
    return Report(tuple(pages), found, numbers)

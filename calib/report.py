"""The ``report`` job: the paper's figures for one recorded run, as PDF pages and PNGs.

Pages: (1) orientation error without and with adaptation (Fig. 13a/16a), (2) gain
convergence (Fig. 13b/16b), (3) path dead-reckoned with nominal and calibrated gains, and the
ground truth where the log has it (Fig. 13c), (4) raw and filtered sonar readings with the
discarded ones marked, (5) a summary page; for a run that turns through a full circle
(a square), also (6) the final positions with and without compensation (Fig. 17).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from calib.comparing import compare_variants
from calib.estimate import Estimate, estimate_gains
from calib.robot_config import filter_config, sim_config
from calib.variants import parse_variant
from formats.gains import GainFile
from formats.robot import Robot
from formats.run import RunLog
from replay._types import FloatArray
from replay.odometry import dead_reckon
from replay.path import square_path
from replay.scenarios import wall_config
from replay.simulator import OrientationSource, simulate
from replay.sonar import trimmed_mean

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["Report", "build_report"]


@dataclass(frozen=True)
class Report:
    """The report's figures, in page order, with their short names."""

    pages: tuple[tuple[str, Figure], ...]


def _split(ratio: float) -> tuple[float, float]:
    return 2.0 / (1.0 + ratio), 2.0 * ratio / (1.0 + ratio)


def _sonar_page(run: RunLog, robot: Robot) -> Figure:
    from matplotlib.figure import Figure  # noqa: PLC0415

    fig = Figure(figsize=(8, 6), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    config = filter_config(robot)
    n = config.readings_per_measurement
    for ax, (name, channel) in zip(
        axes, (("front", run.sonar_front), ("rear", run.sonar_rear)), strict=True
    ):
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
    fig.suptitle("sonar readings: raw, discarded by the filter, filtered")
    return fig


def _square_page(
    run: RunLog, robot: Robot, ratio: float, nominal: FloatArray, calibrated: FloatArray
) -> Figure:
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
    ax.plot(*nominal[-1, :2], "x", label="this log: dead-reckoned, nominal gains")
    ax.plot(*calibrated[-1, :2], "+", ms=10, label="this log: dead-reckoned, calibrated")
    if run.truth is not None:
        end = run.truth[-1, :2] - run.truth[0, :2]
        ax.plot(*end, "k*", ms=10, label="this log: true final position")
    ax.plot(0.0, 0.0, "k.", ms=6, label="start")
    ax.set(xlabel="x (m)", ylabel="y (m)", title="square path: final positions (Fig. 17)")
    ax.axis("equal")
    ax.legend(fontsize=7)
    return fig


def build_report(run: RunLog, robot: Robot, gains: GainFile | None = None) -> Report:
    """Figures of the report (matplotlib ``Figure`` objects, not saved)."""
    from matplotlib.figure import Figure  # noqa: PLC0415

    estimate: Estimate = estimate_gains(run, robot)
    ratio = gains.ratio if gains is not None else estimate.ratio
    replays, rows = compare_variants(
        run, robot, [parse_variant("without:adapt=off"), parse_variant("with")]
    )
    pages: list[tuple[str, Figure]] = []
    orient = Figure(figsize=(8, 5), layout="constrained")
    ax = orient.subplots()
    for label, r in zip(("A: without adaptation", "B: with adaptation"), replays, strict=True):
        ax.plot(r.travel, np.degrees(r.theta), label=label)
    ax.set(
        xlabel="distance travelled (m)",
        ylabel="orientation error (deg)",
        title="orientation error (Fig. 13a / 16a)",
    )
    ax.legend()
    pages.append(("orientation", orient))

    gain = Figure(figsize=(8, 5), layout="constrained")
    ax = gain.subplots()
    ax.step(replays[1].travel, replays[1].gains, where="post", label="replayed adaptation")
    if math.isfinite(estimate.c_right):
        ax.axhline(estimate.c_right, color="k", ls="--", label="converged gain")
        ax.axhspan(*estimate.ci95, color="k", alpha=0.1, label="95 % interval")
    ax.set(
        xlabel="distance travelled (m)",
        ylabel="encoder compensation gain $c_2^R$",
        title="gain convergence (Fig. 13b / 16b)",
    )
    ax.legend()
    pages.append(("gain", gain))

    nominal = dead_reckon(
        run.ticks, robot.encoder_counts_per_rev, robot.wheel_diameter, robot.wheelbase
    )
    calibrated = dead_reckon(
        run.ticks,
        robot.encoder_counts_per_rev,
        robot.wheel_diameter,
        robot.wheelbase,
        _split(ratio) if math.isfinite(ratio) else (1, 1),
    )
    path = Figure(figsize=(8, 6), layout="constrained")
    ax = path.subplots()
    ax.plot(nominal[:, 0], nominal[:, 1], label="dead-reckoned, nominal gains")
    ax.plot(
        calibrated[:, 0], calibrated[:, 1], label=f"dead-reckoned, c_right/c_left = {ratio:.5f}"
    )
    if run.truth is not None:
        ax.plot(
            run.truth[:, 0] - run.truth[0, 0],
            run.truth[:, 1] - run.truth[0, 1],
            "k:",
            label="ground truth",
        )
    ax.set(xlabel="x (m)", ylabel="y (m)", title="path (Fig. 13c)")
    ax.axis("equal")
    ax.legend()
    pages.append(("path", path))
    pages.append(("sonar", _sonar_page(run, robot)))

    summary = Figure(figsize=(8, 6))
    lines = [
        f"log: {run.metadata.source}",
        f"duration {run.duration:.1f} s, distance {estimate.distance_m:.2f} m",
        (
            f"c_left = 1, c_right = {estimate.c_right:.6f}  "
            f"(95 % interval {estimate.ci95[0]:.6f} .. {estimate.ci95[1]:.6f})"
        ),
        (
            f"method {estimate.method}: {estimate.mrac.law.value} law, gamma "
            f"{estimate.mrac.gamma:g}, "
            f"gamma_p {estimate.mrac.effective_gamma_p:g}, u1 {estimate.mrac.u1.value}"
        ),
        f"verdict: {'converged' if estimate.converged else 'NOT converged: ' + estimate.reason}",
        (
            f"{estimate.n_steps} adaptation steps, {estimate.n_measurements} orientations, "
            f"{estimate.n_discarded} discarded"
        ),
        (
            f"final contour error: without {rows[0].final_contour_m * 1000:.1f} mm, "
            f"with {rows[1].final_contour_m * 1000:.1f} mm"
        ),
        "",
        (
            f"robot: wheelbase {robot.wheelbase} m, wheel diameter {robot.wheel_diameter} m, "
            f"{robot.encoder_counts_per_rev} counts/rev, T = {robot.control_period} s"
        ),
        (
            f"drive ka {robot.drive.ka}, kb {robot.drive.kb}; cross-coupling kp "
            f"{robot.cross_coupling.kp}, ki {robot.cross_coupling.ki} "
            f"({robot.cross_coupling.coupled_on})"
        ),
        (
            f"sonar: wall {robot.sonar.wall_side}, separation {robot.sonar.separation} m, filter "
            f"{robot.sonar.filter_threshold} m / {robot.sonar.filter_min_readings} of "
            f"{robot.sonar.readings_per_measurement}"
        ),
    ]
    if gains is not None:
        lines.insert(3, f"gain file: c_right/c_left = {gains.ratio:.6f} ({gains.source_file})")
    summary.text(0.05, 0.95, "\n".join(lines), va="top", family="monospace", fontsize=8)
    summary.suptitle("summary")
    pages.append(("summary", summary))

    if abs(nominal[-1, 2] - nominal[0, 2]) > 1.5 * math.pi:
        pages.append(("square", _square_page(run, robot, ratio, nominal, calibrated)))
    return Report(tuple(pages))

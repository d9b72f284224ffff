"""The ``simulate`` job: run a named scenario and summarise it."""

from __future__ import annotations

import contextlib
import os
import shutil
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from calib.errors import CalibError
from calib.robot_config import robot_from_sim, sim_config
from calib.thinned_logs import write_thinned
from formats.atomic import atomic_write, output_folder
from formats.channels import ImuChannel, PoseChannel, ScanChannel
from formats.errors import OutputError
from formats.registry import write_log
from formats.robot import Robot, robot_yaml
from formats.run import RunLog, RunMetadata, SonarChannel
from replay.scenarios import Scenario, ScenarioRuns, run_scenario, wall_config
from replay.sensors import ImuConfig, LaserConfig, PoseReferenceConfig
from replay.simulator import SimConfig, SimResult
from replay.steering import SteeringConfig

__all__ = [
    "LogShape",
    "RunSummary",
    "SimulationReport",
    "run_log_from_sim",
    "shaped_run",
    "sim_robot",
    "simulate_scenario",
    "write_simulated_log",
]


@dataclass(frozen=True)
class RunSummary:
    """Numbers a person checks after one run.

    Attributes:
        label: Which run (for example ``"without adaptation"``).
        final_pose: ``(x, y, theta)`` at the end (m, m, rad).
        final_gain: ``c2^R`` in force at the end (``c2^L = 1``).
        distance: True centre travel (m).
        max_orientation_error: Largest ``|theta - theta_d|`` over the run (rad).
        final_contour_error: Contour error at the end (m).
        n_adaptation_steps: MRAC steps taken.
    """

    label: str
    final_pose: tuple[float, float, float]
    final_gain: float
    distance: float
    max_orientation_error: float
    final_contour_error: float
    n_adaptation_steps: int


@dataclass(frozen=True)
class SimulationReport:
    """The runs of a scenario and their summaries."""

    runs: ScenarioRuns
    summaries: tuple[RunSummary, ...]
    ratio: float
    seed: int


@dataclass(frozen=True)
class LogShape:
    """Which topics a simulated log carries beside the encoders and sonars, and how often.

    The defaults write what the simulator has: the wheel commands and the ground truth at
    every control sample (100 Hz in the built-in scenarios).

    Attributes:
        cmd_rate: Rate of the velocity command topic (Hz), or None for every control sample.
            The commands are sampled on a ``1/cmd_rate`` grid from the first sample and held
            in between (zero-order hold), as a robot's ``cmd_vel`` publisher and the importer
            see them; a CSV log has one row per control sample and writes the held values. A
            rate at or above the control rate keeps every sample.
        truth: Whether the ground-truth pose is written.
    """

    cmd_rate: float | None = None
    truth: bool = True

    def __post_init__(self) -> None:
        """Refuse a rate that is not positive and finite.

        Raises:
            CalibError: ``cmd_rate`` is not a positive finite number.
        """
        if self.cmd_rate is not None and not 0.0 < self.cmd_rate < float("inf"):
            raise CalibError(f"command rate must be positive, got {self.cmd_rate} Hz")


def simulate_scenario(
    scenario: Scenario | str,
    *,
    ratio: float = 1.0,
    distance: float | None = None,
    seed: int = 0,
    adapt: bool = True,
    robot: Robot | None = None,
    steering: SteeringConfig | None = None,
    laser: LaserConfig | None = None,
    imu: ImuConfig | None = None,
    pose_reference: PoseReferenceConfig | None = None,
) -> SimulationReport:
    """Run ``scenario`` (see :func:`replay.scenarios.run_scenario`) and summarise each run.

    ``robot`` replaces the default robot's nominal parameters (wall, square and legs
    scenarios), and its ``laser`` and ``imu`` mountings those of ``laser`` and ``imu``.
    ``steering`` adds the outer wall-following loop (:mod:`replay.steering`) to a ``wall`` run.
    ``laser``, ``imu`` and ``pose_reference`` add those sensors to every run of the scenario.

    Raises:
        CalibError: ``steering`` for another scenario than ``wall``; sensors for
            ``paper-fig13``.
    """
    which = Scenario(scenario)
    wall = sim_config(robot, ratio, adapt, wall_config(ratio)) if robot is not None else None
    if steering is not None:
        if which is not Scenario.WALL:
            raise CalibError("steering corrections (--steer-every) apply to the wall scenario")
        wall = replace(wall if wall is not None else wall_config(ratio), steering=steering)
    if laser is not None or imu is not None or pose_reference is not None:
        if which is Scenario.PAPER_FIG13:
            raise CalibError(
                "paper-fig13 has no laser, IMU or pose sensors (wall, square and legs do)"
            )
        if robot is not None:
            mount = robot.laser
            laser = replace(laser, x=mount.x, y=mount.y, yaw=mount.yaw) if laser else None
            axes = robot.imu
            imu = replace(imu, roll=axes.roll, pitch=axes.pitch, yaw=axes.yaw) if imu else None
        wall = replace(
            wall if wall is not None else wall_config(ratio),
            laser=laser,
            imu=imu,
            pose_reference=pose_reference,
        )
    runs = run_scenario(
        scenario, ratio=ratio, distance=distance, seed=seed, adapt=adapt, wall=wall
    )
    labels = {
        Scenario.WALL: ("", f"wall run, adaptation {'on' if adapt else 'off'}"),
        Scenario.LEGS: ("", "legs run, fixed gains"),
        Scenario.PAPER_FIG13: ("A: without adaptation", "B: with adaptation"),
        Scenario.SQUARE: ("square without compensation", "square with the calibrated gain"),
    }[runs.scenario]
    labelled = [
        ("calibration wall run", runs.calibration),
        (labels[0], runs.without),
        (labels[1], runs.with_),
    ]
    summaries = []
    for label, run in labelled:
        if run is None:
            continue
        x, y, th = (float(v) for v in run.final_pose)
        summaries.append(
            RunSummary(
                label=label,
                final_pose=(x, y, th),
                final_gain=run.final_gain,
                distance=float(run.distance[-1]),
                max_orientation_error=float(np.max(np.abs(run.errors.orientation))),
                final_contour_error=float(run.errors.contour[-1]),
                n_adaptation_steps=len(run.adaptation.time),
            )
        )
    return SimulationReport(runs=runs, summaries=tuple(summaries), ratio=ratio, seed=seed)


def sim_robot(config: SimConfig) -> Robot:
    """The robot description of a simulated run, sensor mountings included.

    :func:`calib.robot_config.robot_from_sim` with the laser's and the IMU's mountings when
    the run has them. A run with a laser names its scan topic ``/scan`` as ``heading.topic``
    (a wall run also has sonars, which would otherwise be the heading source).
    """
    robot = robot_from_sim(config)
    if config.laser is not None:
        laser = config.laser
        robot = replace(
            robot,
            laser=replace(robot.laser, x=laser.x, y=laser.y, yaw=laser.yaw),
            heading=replace(robot.heading, topic="/scan"),
        )
    if config.imu is not None:
        imu = config.imu
        robot = replace(robot, imu=replace(robot.imu, roll=imu.roll, pitch=imu.pitch, yaw=imu.yaw))
    return robot


def _channels(
    result: SimResult,
) -> tuple[ScanChannel | None, ImuChannel | None, PoseChannel | None]:
    """The run's laser, IMU and pose reference as raw channels, stamped like the encoders."""
    scan = imu = reference = None
    if result.scan is not None:
        s = result.scan
        k = s.time.size
        scan = ScanChannel(
            time_ns=np.round(s.time * 1e9).astype(np.int64),
            angle_min=np.full(k, s.angle_min),
            angle_increment=np.full(k, s.angle_increment),
            ranges=s.ranges,
            range_min=np.full(k, s.range_min),
            range_max=np.full(k, s.range_max),
            frame_id="laser",
        )
    if result.imu is not None:
        imu = ImuChannel(
            time_ns=np.round(result.imu.time * 1e9).astype(np.int64),
            orientation=result.imu.orientation,
            angular_velocity=result.imu.angular_velocity,
            frame_id="imu_link",
        )
    if result.reference is not None:
        reference = PoseChannel(
            time_ns=np.round(result.reference.time * 1e9).astype(np.int64),
            pose=result.reference.pose,
            frame_id="map",
        )
    return scan, imu, reference


def run_log_from_sim(result: SimResult, source: str | None = None) -> RunLog:
    """A simulated run as a recorded log: what the robot's own sensors and controller saw.

    Sonar readings are stamped with the control sample at which they were taken; readings
    after the last sample are dropped. Gains are the encoder compensation gains in force.
    The laser, IMU and pose reference (when simulated) fill ``scan``, ``imu`` and
    ``reference``, stamped at their control samples (frames ``laser``, ``imu_link``, ``map``);
    the metadata's robot is :func:`sim_robot`.
    """
    time_ns = np.round(result.time * 1e9).astype(np.int64)
    period_ns = round(result.config.drive.period * 1e9)
    channels = []
    for sensor in (0, 1):
        mine = result.sonar.sensor == sensor
        stamp = np.round(result.sonar.time[mine] * 1e9).astype(np.int64)
        rows = np.round(stamp / period_ns).astype(np.int64)
        keep = rows < time_ns.size
        channels.append(SonarChannel(time_ns[rows[keep]], result.sonar.range[mine][keep]))
    scan, imu, reference = _channels(result)
    return RunLog(
        time_ns=time_ns,
        ticks=result.counts,
        sonar_front=channels[0],
        sonar_rear=channels[1],
        commands=result.commands,
        gains=result.compensation,
        truth=result.pose,
        scan=scan,
        imu=imu,
        reference=reference,
        metadata=RunMetadata(source=source, robot=sim_robot(result.config), fmt="sim"),
    )


def write_simulated_log(
    report: SimulationReport,
    output: Path,
    robot: Robot | None = None,
    fmt: str = "csv",
    shape: LogShape | None = None,
    *,
    start_ns: int = 0,
) -> tuple[Path, Path | None]:
    """Write the scenario's main run as a log, and its robot file beside it.

    Args:
        report: The simulation.
        output: Log file (or ROS 2 bag folder) to write.
        robot: The robot file the run was simulated with: its topics name the log's topics.
            When None, ``<stem>.robot.yaml`` is written beside the log with the nominal
            parameters used.
        fmt: ``csv``, ``mcap``, ``ros1``, ``ros2-sqlite`` or ``ros2-mcap``.
        shape: Command rate and ground truth of the log (default :class:`LogShape`: both at
            every control sample).
        start_ns: Stamp of the first sample, ns since the epoch (UTC); every stamp of the
            log is shifted by it (``calib simulate --start``; 0: the simulation's clock).

    Returns:
        The log path and the robot file path (None when not written).

    Raises:
        OutputError: Either file cannot be written; missing folders are created, and a
            failed run leaves neither file nor the folders it created.
    """
    shape = shape if shape is not None else LogShape()
    main = report.runs.main
    description = robot if robot is not None else sim_robot(main.config)
    robot_path = None if robot is not None else output.with_name(f"{output.stem}.robot.yaml")
    log_existed = os.path.lexists(output)
    run, kept = shaped_run(_dated(run_log_from_sim(main, str(output)), start_ns), shape)
    with output_folder(output.parent, output):
        if kept is None or fmt == "csv":
            write_log(output, run, description, fmt)
        else:
            write_thinned(output, run, description, fmt, kept)
        if robot_path is None:
            return output, None
        header = (
            f"Robot file for {output.name}: simulated {report.runs.scenario.value} run, "
            f"true d_right/d_left = {report.ratio:g}, seed {report.seed}."
        )
        text = robot_yaml(description, header)
        try:
            atomic_write(robot_path, lambda tmp: tmp.write_text(text, encoding="utf-8"))
        except OutputError:
            if not log_existed:  # a failed run leaves no file: drop the log written above
                _remove(output)
            raise
    return output, robot_path


def _dated(run: RunLog, start_ns: int) -> RunLog:
    """``run`` with every stamp shifted by ``start_ns`` (ns); unchanged for 0."""
    if start_ns == 0:
        return run

    def shift(channel: Any) -> Any:
        return None if channel is None else replace(channel, time_ns=channel.time_ns + start_ns)

    return replace(
        run,
        time_ns=run.time_ns + start_ns,
        sonar_front=shift(run.sonar_front),
        sonar_rear=shift(run.sonar_rear),
        scan=shift(run.scan),
        imu=shift(run.imu),
        reference=shift(run.reference),
    )


def shaped_run(run: RunLog, shape: LogShape) -> tuple[RunLog, frozenset[int] | None]:
    """``run`` with the commands held at ``shape.cmd_rate`` and without truth if asked.

    Args:
        run: A simulated run (commands, if any, at every control sample).
        shape: The log's shape.

    Returns:
        The run (a new one; ``run`` is not modified) and the sample times (ns) at which a
        command message is written, or None when every sample carries one (no
        ``cmd_rate``, or a run without commands).
    """
    if not shape.truth:
        run = replace(run, truth=None)
    if shape.cmd_rate is None or run.commands is None or run.time_ns.size == 0:
        return run, None
    offset = (run.time_ns - run.time_ns[0]).astype(np.float64) * 1e-9
    bucket = np.floor(offset * shape.cmd_rate + 1e-6).astype(np.int64)  # 1e-6: 0.1 s * 10 Hz
    new = np.concatenate([[True], bucket[1:] != bucket[:-1]])
    if bool(np.all(new)):
        return run, None
    held = np.maximum.accumulate(np.where(new, np.arange(new.size), 0))
    return replace(run, commands=run.commands[held]), frozenset(run.time_ns[new].tolist())


def _remove(path: Path) -> None:
    """Remove a log this run wrote (a file, or a ROS 2 bag folder)."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            path.unlink()

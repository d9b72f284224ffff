"""``calib simulate SCENARIO``: closed-loop runs whose truth is known."""

from __future__ import annotations

import math
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from calib.cli.common import Quiet, Verbose, echo_json, reported_errors, save_figure, timed

if TYPE_CHECKING:
    from calib.simulation import SimulationReport

__all__ = ["LogFormat", "Scenario", "simulate"]


class Scenario(StrEnum):
    """The scenario argument: the values of :class:`replay.scenarios.Scenario` (no numpy)."""

    WALL = "wall"
    SQUARE = "square"
    PAPER_FIG13 = "paper-fig13"
    LEGS = "legs"


class LogFormat(StrEnum):
    """Log formats ``calib simulate -o`` writes."""

    CSV = "csv"
    MCAP = "mcap"
    ROS1 = "ros1"
    ROS2_SQLITE = "ros2-sqlite"
    ROS2_MCAP = "ros2-mcap"


def simulate(
    scenario: Annotated[
        Scenario,
        typer.Argument(
            help="wall, square, paper-fig13, or legs (straight legs with half turns in place "
            "and 2 s stops, for IMU and pose runs)."
        ),
    ],
    ratio: Annotated[
        float, typer.Option(help="True right/left wheel diameter ratio d^R/d^L.", min=0.5, max=1.5)
    ] = 1.004,
    distance: Annotated[
        float | None,
        typer.Option(
            help="Wall length driven, m (default 8 m; 20 m for paper-fig13); for legs the "
            "length of each leg (default 3 m).",
            min=0.5,
        ),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of all simulated noise.")] = 0,
    adapt: Annotated[
        bool,
        typer.Option(
            "--adapt/--no-adapt",
            help="wall: run the MRAC. square: calibrate on a wall first and drive with the gain.",
        ),
    ] = True,
    plot: Annotated[
        Path | None, typer.Option(help="Write the scenario's figure to this PNG file.")
    ] = None,
    output: Annotated[
        Path | None,
        typer.Option(
            "--output", "-o", help="Write the run as a log (and <stem>.robot.yaml beside it)."
        ),
    ] = None,
    robot: Annotated[
        Path | None,
        typer.Option(help="Robot file whose nominal parameters the simulated robot has."),
    ] = None,
    fmt: Annotated[
        LogFormat, typer.Option("--format", help="Format of the log written with -o.")
    ] = LogFormat.CSV,
    steer_every: Annotated[
        float | None,
        typer.Option(
            help="wall: every SECONDS a wall follower steers back to parallel (commands).",
            min=0.5,
        ),
    ] = None,
    steer_for: Annotated[
        float, typer.Option(help="Length of each steering correction, s.", min=0.1)
    ] = 2.0,
    cmd_rate: Annotated[
        float | None,
        typer.Option(
            metavar="HZ",
            help="Write the velocity commands (-o) at this rate, Hz, held in between "
            "(default: every 10 ms control sample, 100 Hz).",
            min=0.1,
        ),
    ] = None,
    truth: Annotated[
        bool,
        typer.Option(
            "--truth/--no-truth",
            help="Write the ground-truth pose (-o) at every control sample, or not at all.",
        ),
    ] = True,
    laser: Annotated[
        bool,
        typer.Option(
            "--laser",
            help="Add a 2D laser seeing the wall: 360 beams over 360 deg at 10 Hz, 0.2 m ahead "
            "of the centre (or the robot file's laser mounting), 2 % dropouts, 2 % outliers.",
        ),
    ] = False,
    laser_noise: Annotated[
        float, typer.Option(help="Laser range noise (standard deviation), m.", min=0.0)
    ] = 0.01,
    imu: Annotated[
        bool,
        typer.Option(
            "--imu",
            help="Add an IMU at 100 Hz (mounting: the robot file's imu roll, pitch, yaw).",
        ),
    ] = False,
    gyro_bias: Annotated[
        float,
        typer.Option(
            metavar="RAD_S", help="Constant gyro bias about the vertical axis, rad/s (--imu)."
        ),
    ] = 0.0,
    gyro_noise: Annotated[
        float,
        typer.Option(
            metavar="RAD_S",
            help="Gyro white noise per message (standard deviation), rad/s (--imu).",
            min=0.0,
        ),
    ] = 0.002,
    imu_orientation: Annotated[
        bool,
        typer.Option(
            "--imu-orientation",
            help="The IMU messages carry an orientation (yaw noise 0.002 rad) (--imu).",
        ),
    ] = False,
    pose: Annotated[
        bool,
        typer.Option(
            "--pose",
            help="Add an external pose reference at 20 Hz (noise 5 mm on x and y, 5 mrad on yaw).",
        ),
    ] = False,
    start: Annotated[
        str | None,
        typer.Option(
            metavar="ISO-TIME",
            help="Stamp the log written with -o from this UTC time on (ISO 8601, for example "
            "2026-03-01T08:30:00Z; no zone: UTC); default: the simulation's clock, from 0.",
        ),
    ] = None,
    as_json: Annotated[
        bool,
        typer.Option(
            "--json", help="Print JSON Lines: one 'run' line per run, then a 'summary' line."
        ),
    ] = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
) -> None:
    """Simulate a calibration scenario and print its final pose and gain."""
    from calib.fleet_dates import StartTimeError, parse_start  # noqa: PLC0415 - lazy
    from calib.simulation import (  # noqa: PLC0415 - lazy
        LogShape,
        simulate_scenario,
        write_simulated_log,
    )
    from formats.robot import load_robot  # noqa: PLC0415 - lazy
    from replay.sensors import ImuConfig, LaserConfig, PoseReferenceConfig  # noqa: PLC0415 - lazy
    from replay.steering import SteeringConfig  # noqa: PLC0415 - lazy

    if steer_every is not None and scenario is not Scenario.WALL:
        raise typer.BadParameter("only the wall scenario has steering", param_hint="--steer-every")
    if steer_every is not None and not steer_for < steer_every:
        raise typer.BadParameter("must be shorter than --steer-every", param_hint="--steer-for")
    steering = (
        SteeringConfig(every=steer_every, duration=steer_for) if steer_every is not None else None
    )
    if output is None and (cmd_rate is not None or not truth):
        hint = "--cmd-rate" if cmd_rate is not None else "--no-truth"
        raise typer.BadParameter("shapes the log written with -o; give -o", param_hint=hint)
    if not imu and (gyro_bias != 0.0 or imu_orientation):
        hint = "--gyro-bias" if gyro_bias != 0.0 else "--imu-orientation"
        raise typer.BadParameter("needs --imu", param_hint=hint)
    if (laser or imu or pose) and scenario is Scenario.PAPER_FIG13:
        raise typer.BadParameter(
            "paper-fig13 has no laser, IMU or pose sensors", param_hint="--laser, --imu, --pose"
        )
    try:
        start_ns = parse_start(start) if start is not None else 0
    except StartTimeError as err:
        raise typer.BadParameter(str(err), param_hint="--start") from err
    with reported_errors(), timed(verbose, f"simulation of {scenario.value}"):
        description = load_robot(robot) if robot is not None else None
        report = simulate_scenario(
            scenario.value,
            ratio=ratio,
            distance=distance,
            seed=seed,
            adapt=adapt,
            robot=description,
            steering=steering,
            laser=LaserConfig(noise_sigma=laser_noise) if laser else None,
            imu=ImuConfig(gyro_noise=gyro_noise, gyro_bias=gyro_bias, orientation=imu_orientation)
            if imu
            else None,
            pose_reference=PoseReferenceConfig() if pose else None,
        )
        if plot is not None:
            from calib.plots import scenario_figure  # noqa: PLC0415 - lazy matplotlib

            save_figure(scenario_figure(report), plot)
        written = (
            write_simulated_log(
                report,
                output,
                description,
                fmt.value,
                LogShape(cmd_rate=cmd_rate, truth=truth),
                start_ns=start_ns,
            )
            if output is not None
            else None
        )
    if as_json:
        _print_json(report, scenario, plot, written)
        return
    if not quiet:
        typer.echo(f"scenario {scenario.value}: d^R/d^L = {ratio:g}, seed {seed}")
    for s in report.summaries if not quiet else ():
        x, y, th = s.final_pose
        typer.echo(
            f"  {s.label}: {s.distance:.2f} m, final pose x={x:.4f} m y={y:.4f} m "
            f"theta={math.degrees(th):.3f} deg, final gain c2_right={s.final_gain:.6f}, "
            f"max |orientation error| {math.degrees(s.max_orientation_error):.3f} deg, "
            f"final contour error {s.final_contour_error * 1000:.1f} mm, "
            f"{s.n_adaptation_steps} adaptation steps"
        )
    if plot is not None:
        typer.echo(f"  figure written to {plot}")
    if written is not None:
        log_path, robot_path = written
        typer.echo(
            f"  log written to {log_path}" + (f", robot file {robot_path}" if robot_path else "")
        )


def _print_json(
    report: SimulationReport,
    scenario: Scenario,
    plot: Path | None,
    written: tuple[Path, Path | None] | None,
) -> None:
    for s in report.summaries:
        x, y, th = s.final_pose
        echo_json(
            {
                "label": s.label,
                "distance_m": s.distance,
                "final_pose": {"x_m": x, "y_m": y, "theta_rad": th},
                "final_gain": s.final_gain,
                "max_orientation_error_rad": s.max_orientation_error,
                "final_contour_error_m": s.final_contour_error,
                "n_adaptation_steps": s.n_adaptation_steps,
            },
            kind="run",
        )
    log_path, robot_path = written if written is not None else (None, None)
    echo_json(
        {
            "scenario": scenario.value,
            "ratio": report.ratio,
            "seed": report.seed,
            "figure": str(plot) if plot is not None else None,
            "log": str(log_path) if log_path is not None else None,
            "robot_file": str(robot_path) if robot_path is not None else None,
        },
        kind="summary",
    )

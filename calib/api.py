"""Python API for notebooks: the ``calib`` commands as functions returning result objects.

Each function calls the library function its command calls (``estimate``:
:func:`calib.job.run_estimate`, ``validate``: :func:`calib.validation.run_validation`,
``plan``: :func:`calib.plans.plan`, ...), so the API and the command line cannot disagree;
each returns a result of :mod:`calib.api_results` with ``to_frame()`` (pandas) and
``plot(ax=None)`` (matplotlib), the library's own result as ``.result``.

``robot`` is a robot-file path, a :class:`formats.robot.Robot`, a
:class:`calib.robot_config.RobotOptions` (robot file, controller YAML, URDF, topic overrides:
resolved by :func:`calib.robot_config.resolve`, as the command line is) or None (the robot
file beside the log, else the built-in defaults, with a warning); a ``Robot`` given as such
counts as a robot file (``geometry_source`` ``robot-file``, no path). Errors are the library's
exceptions (:class:`calib.CalibError`, :class:`formats.FormatError`, ``replay.ReplayError``
subclasses), never ``SystemExit``; what the command prints as ``calib: warning:`` lines is
issued as Python warnings. A non-converged estimate (the command's exit 4) is a result with
``converged`` False, not an error.

Functions named after modules of :mod:`calib` (``estimate``, ``report``) are not re-exported
by the package: use ``from calib import api``.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from calib.api_results import (
    CompareResult,
    EstimateResult,
    ExportResult,
    InspectResult,
    PlanResult,
    ReplayResult,
    ReportResult,
    SimulateResult,
    ValidateResult,
)
from calib.comparing import compare_variants, inner_loop_comparison
from calib.errors import CalibError, ExitCode
from calib.exporting import ExportJob, run_export
from calib.job import EstimateJob, run_estimate
from calib.loading import load_run
from calib.plans import plan as run_plan
from calib.replaying import replay_variants
from calib.report import build_report
from calib.robot_config import ResolvedRobot, RobotOptions, resolve, with_topics
from calib.simulation import simulate_scenario, write_simulated_log
from calib.validation import ValidationJob, run_validation
from calib.variants import Variant, grid, parse_variant
from formats.gains import read_gains
from formats.inspect import inspect_log
from formats.robot import Robot, load_robot, robot_yaml
from replay.scenarios import Scenario
from replay.sensors import ImuConfig, LaserConfig, PoseReferenceConfig
from replay.steering import SteeringConfig

__all__ = [
    "ApiUsageError",
    "PathArg",
    "RobotArg",
    "compare",
    "estimate",
    "export",
    "inspect",
    "plan",
    "replay",
    "report",
    "simulate",
    "validate",
]

PathArg = str | os.PathLike[str]
"""A file or folder path."""

RobotArg = PathArg | Robot | RobotOptions | None
"""A robot-file path, a robot description, command-line-like options, or None (beside the log)."""

VariantArg = str | Variant
"""A variant: ``NAME:key=value,...`` (as ``--variant``) or a :class:`calib.variants.Variant`."""

DEFAULT_COMPARE = ("cross-coupling:adapt=off", "robot-file")
"""Variants ``compare`` uses when none is given (as ``calib compare``)."""


class ApiUsageError(CalibError, ValueError):
    """A call the command line would refuse as a usage error (its exit code 2)."""

    exit_code = ExitCode.USAGE


def _path(value: PathArg | None) -> Path | None:
    return Path(value) if value is not None else None


def _options(robot: RobotArg, heading: str | None) -> RobotOptions | Robot:
    """``robot`` as options (or a description), with ``heading`` as a topic override."""
    extra = (("heading", heading),) if heading is not None else ()
    if isinstance(robot, Robot):
        return with_topics(robot, extra)
    if isinstance(robot, RobotOptions):
        robot = replace(
            robot,
            robot_file=_path(robot.robot_file),
            controller_yaml=_path(robot.controller_yaml),
            urdf=_path(robot.urdf),
        )
        kept = tuple((role, t) for role, t in robot.topics if not (extra and role == "heading"))
        return replace(robot, topics=(*kept, *extra))
    if robot is None or isinstance(robot, str | os.PathLike):
        return RobotOptions(robot_file=Path(robot) if robot is not None else None, topics=extra)
    raise ApiUsageError(
        f"robot: expected a path, a formats.Robot or a RobotOptions, got {type(robot).__name__}"
    )


def _resolved(log: Path, given: RobotOptions | Robot) -> ResolvedRobot:
    """The robot description for ``log``; its warnings are issued as Python warnings."""
    if isinstance(given, Robot):
        return ResolvedRobot(given, None, "robot-file")
    done = resolve(log, given)
    for note in done.warnings:
        warnings.warn(note, UserWarning, stacklevel=3)
    return done


@contextmanager
def _job_robot(given: RobotOptions | Robot, resolved: ResolvedRobot) -> Iterator[RobotOptions]:
    """The :class:`RobotOptions` a job gets for ``given``.

    Options go to the job as they are (it resolves them as the command line's). A
    :class:`formats.Robot` given directly has no file: it is handed over as a temporary robot
    file of that description (written by :func:`formats.robot.robot_yaml`, which
    :func:`formats.robot.load_robot` reads back).
    """
    if isinstance(given, RobotOptions):
        yield given
        return
    with tempfile.TemporaryDirectory(prefix="calib-api-") as folder:
        path = Path(folder) / "robot.yaml"
        path.write_text(robot_yaml(resolved.robot), encoding="utf-8")
        yield RobotOptions(robot_file=path)


def _logs(path: PathArg | Sequence[PathArg]) -> tuple[Path, ...]:
    if isinstance(path, str | os.PathLike):
        return (Path(path),)
    logs = tuple(Path(p) for p in path)
    if not logs:
        raise ApiUsageError("estimate: no log given")
    return logs


def estimate(
    path: PathArg | Sequence[PathArg],
    robot: RobotArg = None,
    *,
    method: str = "auto",
    heading: str | None = None,
    law: str | None = None,
    gamma: float | None = None,
    output: PathArg | None = None,
    force: bool = False,
    checks: bool = True,
    strict: bool = False,
) -> EstimateResult:
    """Estimate the encoder compensation gain, as ``calib estimate``.

    Args:
        path: One log, or a list of logs of one robot pooled into one estimate (``lsq``).
        robot: See the module docstring (with several logs: a path or None applies to each
            log as on the command line; other descriptions are resolved beside the first).
        method: ``auto``, ``mrac``, ``lsq`` or ``all`` (every method the log supports).
        heading: Heading reference topic (``--heading``).
        law: Adaptation law override (``--adaptation``; ``mrac``).
        gamma: Integral adaptation gain override, 1/rad^2 (> 0; ``mrac``).
        output: Write the gain file here (when converged, or with ``force``).
        force: Write the gain file even when not converged.
        checks: Run the plausibility checks (``--no-checks`` is False).
        strict: Refuse a truncated or damaged log.

    Raises:
        ApiUsageError: Several logs with a method other than lsq/auto; law or gamma with
            lsq; a non-positive gamma.
        FormatError: Unreadable or invalid log or robot file; unwritable output.
        CalibError: Implausible log (checks) or an inconsistent request.
    """
    logs = _logs(path)
    if len(logs) > 1 and method not in ("lsq", "auto"):
        raise ApiUsageError(f"{len(logs)} logs: only method lsq pools several logs")
    if method == "lsq" and (law is not None or gamma is not None):
        raise ApiUsageError("law and gamma set the MRAC's law; not with method lsq")
    if gamma is not None and not gamma > 0:
        raise ApiUsageError(f"gamma must be > 0, got {gamma}")
    given = _options(robot, heading)
    resolved = _resolved(logs[0], given)
    with _job_robot(given, resolved) as job_robot:
        outcome = run_estimate(
            EstimateJob(
                log=logs[0],
                robot=job_robot,
                law=law,
                gamma=gamma,
                output=Path(output) if output is not None else None,
                force=force,
                checks=checks,
                strict=strict,
                method=method,
                more_logs=logs[1:],
            )
        )
    if isinstance(given, Robot):
        outcome = replace(outcome, robot_path=resolved.path)
    return EstimateResult(outcome, resolved.geometry_source, resolved.warnings)


def inspect(path: PathArg, robot: RobotArg = None, *, heading: str | None = None) -> InspectResult:
    """What a log holds and how the importer maps it, as ``calib inspect``.

    A log that cannot be imported is a result whose ``error`` says why (the command exits 3).

    Raises:
        RobotFileError: An invalid robot file.
    """
    log = Path(path)
    resolved = _resolved(log, _options(robot, heading))
    return InspectResult(
        inspect_log(log, resolved.robot), resolved.geometry_source, resolved.warnings
    )


def _variants(
    variants: Sequence[VariantArg] | None, gamma: str | Sequence[float] | None
) -> list[Variant]:
    out = [v if isinstance(v, Variant) else parse_variant(v) for v in variants or ()]
    if gamma is not None:
        out += grid("gamma", gamma if isinstance(gamma, str) else ",".join(map(repr, gamma)))
    return out


def replay(
    path: PathArg,
    robot: RobotArg = None,
    *,
    variants: Sequence[VariantArg] | None = None,
    gamma: str | Sequence[float] | None = None,
    heading: str | None = None,
    checks: bool = True,
    strict: bool = False,
) -> ReplayResult:
    """Replay adaptation variants over one recorded run, as ``calib replay``.

    Args:
        path: The log.
        robot: See the module docstring.
        variants: ``NAME:key=value,...`` strings or variants (default: the robot file's law).
        gamma: A grid of gamma values (1/rad^2): ``"0.1,0.3,1"``, ``"log:0.01:100:64"`` or a
            sequence of numbers.
        heading: Heading reference topic.
        checks: Run the plausibility checks.
        strict: Refuse a truncated or damaged log.

    Raises:
        CalibError: A malformed variant or grid; an implausible log.
        FormatError: Unreadable log or robot file.
    """
    log = Path(path)
    chosen = _variants(variants, gamma) or [Variant("robot")]
    resolved = _resolved(log, _options(robot, heading))
    description = resolved.robot
    run = load_run(log, description, checks=checks, strict=strict)
    replays = replay_variants(run, description, chosen, sonar_only=True)
    return ReplayResult(tuple(replays), resolved.geometry_source)


def compare(
    path: PathArg,
    robot: RobotArg = None,
    *,
    variants: Sequence[VariantArg] | None = None,
    gamma: str | Sequence[float] | None = None,
    heading: str | None = None,
    inner_loop: bool = False,
    checks: bool = True,
    strict: bool = False,
) -> CompareResult:
    """The compare table of adaptation variants, as ``calib compare``.

    Args:
        path: The log.
        robot: See the module docstring.
        variants: Variants (default: cross-coupling alone vs the robot file's law).
        gamma: A grid of gamma values, as for :func:`replay`.
        heading: Heading reference topic.
        inner_loop: Also identify the drives and compare conventional vs cross-coupling.
        checks: Run the plausibility checks.
        strict: Refuse a truncated or damaged log.

    Raises:
        CalibError: A malformed variant; an implausible log; with ``inner_loop``, no
            commands or too little excitation.
        FormatError: Unreadable log or robot file.
    """
    log = Path(path)
    chosen = _variants(variants, gamma) or [parse_variant(s) for s in DEFAULT_COMPARE]
    resolved = _resolved(log, _options(robot, heading))
    description = resolved.robot
    run = load_run(log, description, checks=checks, strict=strict)
    replays, rows = compare_variants(run, description, chosen, sonar_only=True)
    inner = inner_loop_comparison(run, description) if inner_loop else None
    return CompareResult(tuple(rows), tuple(replays), inner, resolved.geometry_source)


def validate(
    gains: PathArg,
    path: PathArg,
    robot: RobotArg = None,
    *,
    heading: str | None = None,
    checks: bool = True,
    strict: bool = False,
) -> ValidateResult:
    """Check a gain file on a held-out run of the same robot, as ``calib validate``.

    A calibration that makes the run worse is a result with ``worse`` True (the command
    exits 4), not an error.

    Raises:
        GainFileError: Invalid gain file.
        FormatError: Unreadable log or robot file.
        CalibError: No or too few absolute measurements in the log.
    """
    log = Path(path)
    given = _options(robot, heading)
    resolved = _resolved(log, given)
    with _job_robot(given, resolved) as job_robot:
        outcome = run_validation(
            ValidationJob(
                gains=Path(gains),
                log=log,
                robot=job_robot,
                checks=checks,
                strict=strict,
            )
        )
    if isinstance(given, Robot):
        outcome = replace(outcome, robot_path=resolved.path)
    return ValidateResult(outcome, resolved.geometry_source, resolved.warnings)


def _description(robot: RobotArg, what: str) -> Robot | None:
    """The robot of a command that reads no log (plan, simulate)."""
    given = _options(robot, None)
    if isinstance(given, Robot):
        return given
    if given.robot_file is None:
        if given.controller_yaml is not None or given.urdf is not None:
            raise ApiUsageError(f"{what}: give the robot as a robot file or a formats.Robot")
        return None
    return load_robot(given.robot_file)


def plan(
    robot: RobotArg,
    noise: float,
    target: float,
    source: str = "sonar",
    *,
    lateral_noise: float | None = None,
    position_noise: float | None = None,
    rate: float = 10.0,
    wheelbase_target: float | None = None,
    speed: float = 0.4,
) -> PlanResult:
    """Plan a calibration run for a target ratio precision, as ``calib plan``.

    Args:
        robot: Robot file or description (required, as ``--robot``).
        noise: Standard deviation of one heading measurement, rad.
        target: Target standard deviation of the wheel diameter ratio.
        source: ``sonar``, ``laser``, ``imu`` or ``pose``.
        lateral_noise: Wall-distance noise, m.
        position_noise: Pose position noise, m.
        rate: Laser, IMU or pose measurement rate, Hz.
        wheelbase_target: Target wheelbase standard deviation, m (plans the turns).
        speed: Driving speed, m/s.

    Raises:
        ApiUsageError: No robot.
        RobotFileError: An invalid robot file.
        PlanningError: An unknown source, a bad noise or target, a target out of reach.
    """
    description = _description(robot, "plan")
    if description is None:
        raise ApiUsageError("plan: a robot (file or description) is required")
    return PlanResult(
        run_plan(
            description,
            noise,
            target,
            source,
            lateral_noise=lateral_noise,
            position_noise=position_noise,
            rate=rate,
            wheelbase_target=wheelbase_target,
            speed=speed,
        )
    )


def simulate(
    scenario: str | Scenario,
    *,
    ratio: float = 1.004,
    distance: float | None = None,
    seed: int = 0,
    adapt: bool = True,
    robot: RobotArg = None,
    steer_every: float | None = None,
    steer_for: float = 2.0,
    laser: bool = False,
    laser_noise: float = 0.01,
    imu: bool = False,
    gyro_bias: float = 0.0,
    gyro_noise: float = 0.002,
    imu_orientation: bool = False,
    pose: bool = False,
    output: PathArg | None = None,
    fmt: str = "csv",
) -> SimulateResult:
    """Simulate a calibration scenario whose truth is known, as ``calib simulate``.

    Arguments and defaults are the command's options (``ratio`` d_R/d_L, ``distance`` m,
    ``steer_every``/``steer_for`` s, ``laser_noise`` m, ``gyro_bias``/``gyro_noise`` rad/s);
    ``output`` writes the run as a log of format ``fmt`` (``csv``, ``mcap``, ``ros1``,
    ``ros2-sqlite``, ``ros2-mcap``) with its robot file beside it.

    Raises:
        ApiUsageError: Steering for another scenario than wall, ``steer_for`` not shorter
            than ``steer_every``, IMU settings without ``imu``.
        CalibError: Sensors for paper-fig13.
        FormatError: An invalid robot file; an unwritable output.
    """
    which = Scenario(scenario)
    if steer_every is not None and which is not Scenario.WALL:
        raise ApiUsageError("steer_every: only the wall scenario has steering")
    if steer_every is not None and not steer_for < steer_every:
        raise ApiUsageError("steer_for must be shorter than steer_every")
    if not imu and (gyro_bias != 0.0 or imu_orientation):
        raise ApiUsageError("gyro_bias and imu_orientation need imu=True")
    description = _description(robot, "simulate")
    report = simulate_scenario(
        which,
        ratio=ratio,
        distance=distance,
        seed=seed,
        adapt=adapt,
        robot=description,
        steering=SteeringConfig(every=steer_every, duration=steer_for)
        if steer_every is not None
        else None,
        laser=LaserConfig(noise_sigma=laser_noise) if laser else None,
        imu=ImuConfig(gyro_noise=gyro_noise, gyro_bias=gyro_bias, orientation=imu_orientation)
        if imu
        else None,
        pose_reference=PoseReferenceConfig() if pose else None,
    )
    written = (
        write_simulated_log(report, Path(output), description, fmt) if output is not None else None
    )
    return SimulateResult(report, written)


def export(
    gains: PathArg,
    fmt: str = "ros2-control",
    *,
    into: PathArg | None = None,
    controller: str | None = None,
    keep_left: bool = False,
    output: PathArg | None = None,
    force: bool = False,
    dry_run: bool = False,
) -> ExportResult:
    """Export a gain file as the file the robot loads, as ``calib export``.

    Without ``into`` or ``output`` nothing is written: the text is the result's ``text``.

    Raises:
        GainFileError: Invalid gain file.
        ExportError: A refused export.
        OutputError: An output that cannot be written.
    """
    job = ExportJob(
        gains=Path(gains),
        fmt=fmt,
        into=Path(into) if into is not None else None,
        controller=controller,
        keep_left=keep_left,
        output=Path(output) if output is not None else None,
        force=force,
        dry_run=dry_run,
    )
    outcome = run_export(job)
    return ExportResult(outcome, read_gains(job.gains), fmt)


def report(
    path: PathArg,
    robot: RobotArg = None,
    *,
    gains: PathArg | None = None,
    heading: str | None = None,
    checks: bool = True,
    strict: bool = False,
) -> ReportResult:
    """The report's figures for a recorded run, as ``calib report`` builds them (not saved).

    Args:
        path: The log.
        robot: See the module docstring.
        gains: Gain file for the calibrated path (default: the estimate).
        heading: Heading reference topic.
        checks: Run the plausibility checks.
        strict: Refuse a truncated or damaged log.

    Raises:
        FormatError: Unreadable log, robot file or gain file.
        CalibError: An implausible log.
    """
    log = Path(path)
    resolved = _resolved(log, _options(robot, heading))
    description = resolved.robot
    run = load_run(log, description, checks=checks, strict=strict)
    return ReportResult(
        build_report(
            run,
            description,
            read_gains(Path(gains)) if gains is not None else None,
            wheelbase_source=resolved.key_sources.get("wheelbase", resolved.geometry_source),
        )
    )

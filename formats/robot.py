"""Robot description file (YAML): nominal geometry, drive, sonars, topics, adaptation.

All values SI. Every key is optional (defaults describe a LabMate-like robot); an unknown
key is an error that suggests the closest valid one. :func:`robot_yaml` writes a file with
every key documented by a comment, which :func:`load_robot` reads back.

The file also takes ``diff_drive_controller``'s names (:data:`ROS_KEYS`): ``wheel_separation``
(``wheelbase = wheel_separation * wheel_separation_multiplier``, the effective track the
controller's odometry uses), ``wheel_radius`` (``wheel_diameter = 2 r``),
``left_wheel_radius_multiplier`` / ``right_wheel_radius_multiplier`` (the gains in force,
``recorded_gains.c_left`` / ``c_right``) and ``left_wheel_names`` / ``right_wheel_names`` (a
name or a list, the first is the JointState joint: ``wheels.left_joint`` / ``right_joint``).
Giving a key in both spellings (a radius and a diameter, a separation and a wheelbase) is an
error. :func:`load_robot_file` also says which keys the file set.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import typing
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from formats.errors import RobotFileError
from formats.robot_ros import ROS_KEYS, ros_names

__all__ = [
    "ROS_KEYS",
    "AdaptationParams",
    "CrossCouplingParams",
    "DriveParams",
    "HeadingParams",
    "ImuParams",
    "LaserParams",
    "PoseParams",
    "RecordedGains",
    "Robot",
    "RobotFile",
    "SonarParams",
    "TopicsParams",
    "WheelsParams",
    "load_robot",
    "load_robot_file",
    "parse_robot",
    "parse_robot_keys",
    "robot_yaml",
]

_POSITIVE = "positive"
_NON_NEGATIVE = "non-negative"


def _f(default: Any, doc: str, check: str | None = None, choices: tuple[str, ...] = ()) -> Any:
    return field(default=default, metadata={"doc": doc, "check": check, "choices": choices})


def _section(cls: type, doc: str) -> Any:
    return field(default_factory=cls, metadata={"doc": doc})


@dataclass(frozen=True)
class DriveParams:
    """Drive loop parameters (paper Fig. 9)."""

    ka: float = _f(0.0157, "proportional loop gain, drive-input units per (count/s)", _POSITIVE)
    kb: float = _f(1.0, "motor static gain, rad/s per drive-input unit", _POSITIVE)
    h: float | None = _f(
        None, "encoder gain, counts/rad (null: encoder_counts_per_rev / 2 pi)", _POSITIVE
    )
    tau_left: float = _f(0.1, "left drive time constant, s", _POSITIVE)
    tau_right: float = _f(0.1, "right drive time constant, s", _POSITIVE)


@dataclass(frozen=True)
class CrossCouplingParams:
    """PI gains of the cross-coupling loop."""

    kp: float = _f(
        0.094, "proportional gain, input units per count (or per count/s)", _NON_NEGATIVE
    )
    ki: float = _f(0.236, "integral gain, input units per count s (or per count)", _NON_NEGATIVE)
    coupled_on: str = _f(
        "position",
        "coupled error on encoder positions or velocities",
        choices=("position", "velocity"),
    )


@dataclass(frozen=True)
class SonarParams:
    """The two side sonars and the reading filter (paper §6.2)."""

    wall_side: str = _f("left", "side of the robot the wall is on", choices=("left", "right"))
    separation: float = _f(0.5, "distance between the two sonars along the robot, m", _POSITIVE)
    front_topic: str | None = _f(None, "sensor_msgs/Range topic of the front sonar")
    rear_topic: str | None = _f(None, "sensor_msgs/Range topic of the rear sonar")
    min_range: float = _f(0.15, "shortest valid range, m", _NON_NEGATIVE)
    max_range: float = _f(3.0, "longest valid range, m", _POSITIVE)
    filter_threshold: float = _f(0.01, "largest spread of kept readings, m", _NON_NEGATIVE)
    filter_min_readings: int = _f(4, "fewest readings kept, else discard", _POSITIVE)
    readings_per_measurement: int = _f(10, "readings per sonar per orientation", _POSITIVE)
    mount_offset: float = _f(
        0.0, "lateral offset of the sonar faces from the centre line towards the wall, m"
    )


@dataclass(frozen=True)
class HeadingParams:
    """Which source gives the absolute heading (sonars, laser, IMU or pose topic)."""

    topic: str | None = _f(
        None,
        "heading reference topic: LaserScan, Imu, PoseStamped or Odometry "
        "(null: the two sonars, else the only LaserScan, Imu or PoseStamped; "
        "Odometry only when named)",
    )


@dataclass(frozen=True)
class LaserParams:
    """Mounting pose of the laser on the robot and the wall-line fit."""

    x: float = _f(0.0, "laser origin ahead of the robot centre, m")
    y: float = _f(0.0, "laser origin left of the robot centre, m")
    yaw: float = _f(0.0, "laser yaw on the robot (counter-clockwise), rad")
    sector_min: float | None = _f(
        None, "first beam angle of the wall sector in the robot frame, rad (null: side)"
    )
    sector_max: float | None = _f(
        None, "last beam angle of the wall sector in the robot frame, rad (null: side)"
    )
    inlier_threshold: float = _f(0.03, "RANSAC inlier distance from the wall line, m", _POSITIVE)
    min_inliers: int = _f(10, "fewest inlier beams for a wall fit, else no measurement", _POSITIVE)


@dataclass(frozen=True)
class ImuParams:
    """Mounting rotation of the IMU (keyed by the messages' frame_id)."""

    frame_id: str | None = _f(None, "frame_id the mounting applies to (null: any)")
    roll: float = _f(0.0, "IMU frame roll on the robot, rad")
    pitch: float = _f(0.0, "IMU frame pitch on the robot, rad")
    yaw: float = _f(0.0, "IMU frame yaw on the robot, rad")
    orientation: str = _f(
        "auto",
        "yaw from the orientation quaternion when present (auto) or always from the gyro",
        choices=("auto", "gyro"),
    )


@dataclass(frozen=True)
class PoseParams:
    """An external pose reference (motion capture, scan matching)."""

    use_position: bool = _f(False, "the position is usable (fixes the absolute scale)")
    position_sigma: float | None = _f(
        None, "position noise, m (null: estimated from the residuals)", _POSITIVE
    )


@dataclass(frozen=True)
class WheelsParams:
    """Where the wheel encoders are in ROS logs."""

    joint_states_topic: str | None = _f(
        None, "sensor_msgs/JointState topic with the wheels (or nav_msgs/Odometry to rebuild them)"
    )
    odometry_topic: str | None = _f(
        None, "nav_msgs/Odometry wheel odometry to rebuild the wheels from (no JointState)"
    )
    left_joint: str | None = _f(None, "name of the left wheel joint")
    right_joint: str | None = _f(None, "name of the right wheel joint")


@dataclass(frozen=True)
class TopicsParams:
    """Optional topics of ROS logs (detected when there is exactly one of the type)."""

    cmd_vel: str | None = _f(None, "geometry_msgs/Twist or TwistStamped wheel commands")
    gains: str | None = _f(None, "std_msgs/Float64MultiArray [c_left, c_right] in force")
    ground_truth: str | None = _f(None, "geometry_msgs/PoseStamped ground truth")
    odometry: str | None = _f(None, "nav_msgs/Odometry onboard odometry")


@dataclass(frozen=True)
class AdaptationParams:
    """MRAC law used to estimate the gain (paper §5.4)."""

    law: str = _f("pi", "integral or pi", choices=("integral", "pi"))
    gamma: float = _f(0.02, "integral adaptation gain, 1/rad^2", _POSITIVE)
    gamma_p: float = _f(0.1, "proportional adaptation gain (pi law), 1/rad^2")
    u1: str = _f(
        "measured", "adaptation input from encoders or commands", choices=("measured", "model")
    )


@dataclass(frozen=True)
class RecordedGains:
    """Encoder compensation gains in force while a log without gain data was recorded."""

    c_left: float = _f(1.0, "left gain", _POSITIVE)
    c_right: float = _f(1.0, "right gain", _POSITIVE)


@dataclass(frozen=True)
class Robot:
    """A robot description; all lengths in m, times in s."""

    wheelbase: float = _f(
        0.52, "nominal (effective) distance between the wheel contact points, m", _POSITIVE
    )
    wheel_diameter: float = _f(0.152, "nominal wheel diameter, m", _POSITIVE)
    wheel_separation_multiplier: float = _f(
        1.0, "diff_drive_controller wheel_separation_multiplier (already in wheelbase)", _POSITIVE
    )
    encoder_counts_per_rev: int = _f(2000, "encoder counts per wheel revolution", _POSITIVE)
    encoder_bits: int | None = _f(
        None, "encoder counter width, bits (null: counts never wrap)", _POSITIVE
    )
    control_period: float = _f(0.01, "drive control period T, s", _POSITIVE)
    drive: DriveParams = _section(DriveParams, "drive loops")
    cross_coupling: CrossCouplingParams = _section(CrossCouplingParams, "cross-coupling PI")
    sonar: SonarParams = _section(SonarParams, "side sonars and reading filter")
    heading: HeadingParams = _section(HeadingParams, "heading reference source")
    laser: LaserParams = _section(LaserParams, "laser mounting and wall fit")
    imu: ImuParams = _section(ImuParams, "IMU mounting")
    pose: PoseParams = _section(PoseParams, "external pose reference")
    wheels: WheelsParams = _section(WheelsParams, "wheel encoders in ROS logs")
    topics: TopicsParams = _section(TopicsParams, "other topics in ROS logs")
    adaptation: AdaptationParams = _section(AdaptationParams, "adaptation law")
    recorded_gains: RecordedGains = _section(RecordedGains, "gains in force when recorded")

    @property
    def wheel_separation(self) -> float:
        """The controller's ``wheel_separation`` (m): ``wheelbase`` without its multiplier."""
        return self.wheelbase / self.wheel_separation_multiplier

    @property
    def encoder_gain(self) -> float:
        """Encoder gain ``h`` (counts/rad)."""
        if self.drive.h is not None:
            return self.drive.h
        return self.encoder_counts_per_rev / (2.0 * math.pi)


def _coerce(value: Any, hint: Any, where: str) -> Any:
    options = typing.get_args(hint) if typing.get_origin(hint) is not None else (hint,)
    if value is None:
        if type(None) in options:
            return None
        raise RobotFileError(f"{where}: a value is required")
    if bool in options:
        if not isinstance(value, bool):
            raise RobotFileError(f"{where}: expected true or false, got {value!r}")
        return value
    if float in options:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise RobotFileError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise RobotFileError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if int in options:
        if isinstance(value, bool) or not isinstance(value, int):
            raise RobotFileError(f"{where}: expected a whole number, got {value!r}")
        return value
    if not isinstance(value, str):
        raise RobotFileError(f"{where}: expected text, got {value!r}")
    return value


def _check(value: Any, meta: typing.Mapping[str, Any], where: str) -> None:
    check, choices = meta.get("check"), meta.get("choices", ())
    if value is None:
        return
    if choices and value not in choices:
        raise RobotFileError(f"{where}: expected one of {', '.join(choices)}, got {value!r}")
    if check == _POSITIVE and not value > 0:
        raise RobotFileError(f"{where}: must be positive, got {value!r}")
    if check == _NON_NEGATIVE and not value >= 0:
        raise RobotFileError(f"{where}: must be >= 0, got {value!r}")


def _build(cls: type, data: Any, source: str, prefix: str) -> Any:
    if not isinstance(data, dict):
        raise RobotFileError(f"{source}: '{prefix.rstrip('.') or 'top level'}' must be a mapping")
    hints = typing.get_type_hints(cls)
    by_name = {f.name: f for f in fields(cls)}
    for key in data:
        if key not in by_name:
            close = difflib.get_close_matches(str(key), list(by_name), n=1, cutoff=0.5)
            hint = f"; did you mean '{prefix}{close[0]}'?" if close else ""
            raise RobotFileError(
                f"{source}: unknown key '{prefix}{key}'{hint} (valid: {', '.join(by_name)})"
            )
    values: dict[str, Any] = {}
    for name, f in by_name.items():
        if name not in data:
            continue
        where = f"{source}: {prefix}{name}"
        if is_dataclass(hints[name]):
            values[name] = _build(hints[name], data[name], source, f"{prefix}{name}.")
        else:
            values[name] = _coerce(data[name], hints[name], where)
            _check(values[name], f.metadata, where)
    return cls(**values)


def parse_robot_keys(data: Any, source: str = "robot description") -> tuple[Robot, frozenset[str]]:
    """:func:`parse_robot`, and the dotted keys the data set as written (ROS names kept).

    Raises:
        RobotFileError: As :func:`parse_robot`.
    """
    keys: set[str] = set()
    if isinstance(data, dict):
        for key, value in data.items():
            if isinstance(value, dict) and key not in ROS_KEYS:
                keys.update(f"{key}.{inner}" for inner in value)
            else:
                keys.add(str(key))
    return parse_robot(data, source), frozenset(keys)


def parse_robot(data: Any, source: str = "robot description") -> Robot:
    """Build a :class:`Robot` from parsed YAML data (a mapping; None means all defaults).

    Raises:
        RobotFileError: Unknown key, wrong type or out-of-range value, or a key given in its
            ROS name and the tool's both; the message names the source, the key and what is
            expected.
    """
    if isinstance(data, dict):
        data = ros_names(data, source)
    robot: Robot = _build(Robot, {} if data is None else data, source, "")
    s = robot.sonar
    if s.min_range >= s.max_range:
        raise RobotFileError(f"{source}: sonar.min_range must be below sonar.max_range")
    if s.filter_min_readings > s.readings_per_measurement:
        raise RobotFileError(
            f"{source}: sonar.filter_min_readings must not exceed readings_per_measurement"
        )
    a = robot.adaptation
    if a.law == "pi" and a.gamma_p < -a.gamma / 2:
        raise RobotFileError(f"{source}: adaptation.gamma_p must be >= -gamma/2 for stability")
    if robot.encoder_bits is not None and not 1 <= robot.encoder_bits <= 62:
        raise RobotFileError(f"{source}: encoder_bits must lie in 1..62, got {robot.encoder_bits}")
    nominal_h = robot.encoder_counts_per_rev / (2.0 * math.pi)
    if robot.drive.h is not None and abs(robot.drive.h - nominal_h) > 1e-6 * nominal_h:
        raise RobotFileError(
            f"{source}: drive.h = {robot.drive.h} counts/rad disagrees with "
            f"encoder_counts_per_rev / 2 pi = {nominal_h:.6g}; remove one of them"
        )
    return robot


@dataclass(frozen=True)
class RobotFile:
    """A robot file as read.

    Attributes:
        robot: The description (defaults for the keys it does not set).
        path: The file.
        keys: The dotted keys it sets, as written (``wheel_radius``, ``heading.topic``, ...).
    """

    robot: Robot
    path: Path
    keys: frozenset[str]


def load_robot(path: Path) -> Robot:
    """Read and validate a robot description YAML file.

    Raises:
        RobotFileError: Unreadable file, invalid YAML or invalid content.
    """
    return load_robot_file(path).robot


def load_robot_file(path: Path) -> RobotFile:
    """Read and validate a robot description YAML file, with the keys it sets.

    Raises:
        RobotFileError: Unreadable file, invalid YAML or invalid content.
    """
    from ruamel.yaml import YAML  # noqa: PLC0415 - keep imports light
    from ruamel.yaml.error import YAMLError  # noqa: PLC0415

    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise RobotFileError(f"{path}: cannot read robot file ({err})") from err
    try:
        data = YAML(typ="safe", pure=True).load(text)
    except YAMLError as err:
        raise RobotFileError(f"{path}: invalid YAML: {str(err).splitlines()[0]}") from err
    robot, keys = parse_robot_keys(data, str(path))
    return RobotFile(robot, path, keys)


def _scalar(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str) and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", value):
        return json.dumps(value)  # a double-quoted YAML scalar
    return str(value)


def robot_yaml(robot: Robot, header: str = "") -> str:
    """YAML text for ``robot`` with every key documented by a comment."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    lines.append("# diffdrive-calib robot description; all values SI (m, s, rad).")
    for f in fields(robot):
        value = getattr(robot, f.name)
        if is_dataclass(value):
            lines.append(f"{f.name}:  # {f.metadata['doc']}")
            for g in fields(value):
                line = f"  {g.name}: {_scalar(getattr(value, g.name))}"
                lines.append(f"{line:<34}  # {g.metadata['doc']}")
        else:
            line = f"{f.name}: {_scalar(value)}"
            lines.append(f"{line:<34}  # {f.metadata['doc']}")
    return "\n".join(lines) + "\n"

"""Translate a robot description (formats) into the replay package's configurations."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from calib.errors import CalibError, ExitCode
from calib.geometry_sources import (
    GEOMETRY_KEYS,
    GEOMETRY_SOURCES,
    ROS_COUNTS_PER_REV,
    GeometrySource,
    merge_geometry,
    set_key,
)
from formats.robot import (
    AdaptationParams,
    CrossCouplingParams,
    DriveParams,
    Robot,
    SonarParams,
    load_robot,
    load_robot_file,
)
from replay.conventional import DriveConfig
from replay.cross_coupling import CouplingConfig
from replay.mrac import MracConfig
from replay.scenarios import true_diameters
from replay.simulator import NominalRobot, SimConfig
from replay.sonar import SonarFilterConfig

__all__ = [
    "DEFAULTS_WARNING",
    "GEOMETRY_KEYS",
    "GEOMETRY_SOURCES",
    "ROS_COUNTS_PER_REV",
    "TOPIC_OVERRIDES",
    "GeometrySource",
    "HeadingTopicError",
    "ResolvedRobot",
    "RobotOptions",
    "coupling_config",
    "drive_config",
    "filter_config",
    "find_robot_file",
    "mrac_config",
    "nominal_robot",
    "resolve",
    "resolve_robot",
    "robot_from_sim",
    "sim_config",
    "with_heading",
    "with_topics",
]


class HeadingTopicError(CalibError, ValueError):
    """An empty ``--heading`` topic name."""

    exit_code = ExitCode.USAGE


def drive_config(robot: Robot) -> DriveConfig:
    """Nominal drive loops of the robot."""
    return DriveConfig(
        ka=robot.drive.ka,
        kb=robot.drive.kb,
        counts_per_rev=robot.encoder_counts_per_rev,
        period=robot.control_period,
    )


def nominal_robot(robot: Robot) -> NominalRobot:
    """Nominal geometry of the robot."""
    return NominalRobot(wheel_diameter=robot.wheel_diameter, wheelbase=robot.wheelbase)


def coupling_config(robot: Robot) -> CouplingConfig:
    """Cross-coupling PI of the robot."""
    cc = robot.cross_coupling
    return CouplingConfig(kp=cc.kp, ki=cc.ki, coupled_on=cc.coupled_on)  # type: ignore[arg-type]


def mrac_config(
    robot: Robot,
    *,
    law: str | None = None,
    gamma: float | None = None,
    gamma_p: float | None = None,
    u1: str | None = None,
) -> MracConfig:
    """Adaptation law of the robot file, with optional overrides."""
    a = robot.adaptation
    return MracConfig(
        law=law or a.law,  # type: ignore[arg-type]
        gamma=a.gamma if gamma is None else gamma,
        gamma_p=a.gamma_p if gamma_p is None else gamma_p,
        u1=u1 or a.u1,  # type: ignore[arg-type]
    )


def filter_config(robot: Robot) -> SonarFilterConfig:
    """Sonar reading filter of the robot file."""
    s = robot.sonar
    return SonarFilterConfig(
        threshold=s.filter_threshold,
        min_readings=s.filter_min_readings,
        readings_per_measurement=s.readings_per_measurement,
        min_range=s.min_range,
        max_range=s.max_range,
    )


def sim_config(robot: Robot, ratio: float, adapt: bool, base: SimConfig) -> SimConfig:
    """``base`` with the robot's nominal parameters, the true plant built around them."""
    plant = replace(
        base.plant,
        wheel_diameter=true_diameters(ratio, robot.wheel_diameter),
        wheelbase=robot.wheelbase,
        time_constant=(robot.drive.tau_left, robot.drive.tau_right),
        motor_gain=(robot.drive.kb, robot.drive.kb),
    )
    sonar = replace(
        base.sonar,
        wall_side=robot.sonar.wall_side,  # type: ignore[arg-type]
        separation=robot.sonar.separation,
        min_range=robot.sonar.min_range,
        max_range=robot.sonar.max_range,
        mount_offset=robot.sonar.mount_offset,
    )
    return replace(
        base,
        plant=plant,
        drive=drive_config(robot),
        nominal=nominal_robot(robot),
        coupling=coupling_config(robot) if base.coupling is not None else None,
        adapt=adapt,
        mrac=mrac_config(robot),
        sonar=sonar,
        sonar_filter=filter_config(robot),
    )


def robot_from_sim(config: SimConfig) -> Robot:
    """The robot description a simulated run was made with (nominal values only)."""
    drive, nominal, coupling = config.drive, config.nominal, config.coupling or CouplingConfig()
    f = config.sonar_filter
    return Robot(
        wheelbase=nominal.wheelbase,
        wheel_diameter=nominal.wheel_diameter,
        encoder_counts_per_rev=drive.counts_per_rev,
        control_period=drive.period,
        drive=DriveParams(
            ka=drive.ka,
            kb=drive.kb,
            tau_left=config.plant.time_constant[0],
            tau_right=config.plant.time_constant[1],
        ),
        cross_coupling=CrossCouplingParams(
            kp=coupling.kp, ki=coupling.ki, coupled_on=coupling.coupled_on.value
        ),
        sonar=SonarParams(
            wall_side=config.sonar.wall_side.value,
            separation=config.sonar.separation,
            min_range=f.min_range,
            max_range=f.max_range,
            filter_threshold=f.threshold,
            filter_min_readings=f.min_readings,
            readings_per_measurement=f.readings_per_measurement,
            mount_offset=config.sonar.mount_offset,
        ),
        adaptation=AdaptationParams(
            law=config.mrac.law.value,
            gamma=config.mrac.gamma,
            gamma_p=config.mrac.gamma_p,
            u1=config.mrac.u1.value,
        ),
    )


def find_robot_file(log: Path) -> Path | None:
    """The robot file beside a log: ``<stem>.robot.yaml``, else ``robot.yaml``, else None."""
    for candidate in (log.with_name(f"{log.stem}.robot.yaml"), log.with_name("robot.yaml")):
        if candidate.is_file():
            return candidate
    return None


def with_heading(robot: Robot, topic: str | None) -> Robot:
    """``robot`` with ``heading.topic`` set to ``topic`` (None keeps the robot file's).

    Raises:
        HeadingTopicError: An empty topic name.
    """
    if topic is None:
        return robot
    if not topic.strip():
        raise HeadingTopicError("--heading: the topic name is empty")
    return replace(robot, heading=replace(robot.heading, topic=topic.strip()))


def resolve_robot(
    log: Path, robot_file: Path | None, *, heading: str | None = None
) -> tuple[Robot, Path | None]:
    """Load the given robot file, or the one found beside the log, or the defaults.

    Args:
        log: The log the robot drove.
        robot_file: Robot file given on the command line, or None to look beside the log.
        heading: Heading reference topic overriding the robot file's ``heading.topic``
            (``--heading``); None keeps it.
    """
    path = robot_file if robot_file is not None else find_robot_file(log)
    robot = load_robot(path) if path is not None else Robot()
    return with_heading(robot, heading), path


TOPIC_OVERRIDES: dict[str, str] = {
    "wheels": "wheels.joint_states_topic",
    "heading": "heading.topic",
    "sonar_front": "sonar.front_topic",
    "sonar_rear": "sonar.rear_topic",
    "cmd_vel": "topics.cmd_vel",
    "gains": "topics.gains",
    "ground_truth": "topics.ground_truth",
    "odometry": "topics.odometry",
}
"""Topic roles a command line may override, and the robot-file key each one replaces."""


@dataclass(frozen=True)
class RobotOptions:
    """Where a command's robot description comes from, as given on the command line.

    Attributes:
        robot_file: ``--robot FILE``, or None to look beside the log.
        controller_yaml: ``--controller-yaml FILE`` (diff_drive_controller parameters).
        urdf: ``--urdf FILE``.
        topics: Topic overrides as ``(role, topic)`` pairs, roles from
            :data:`TOPIC_OVERRIDES` (``--wheels-topic``, ``--heading``, ...); they win over
            the robot file's keys.
        controller: The controller node in ``controller_yaml`` (``--controller NAME``); None:
            the one node with ``wheel_radius``.
    """

    robot_file: Path | None = None
    controller_yaml: Path | None = None
    urdf: Path | None = None
    topics: tuple[tuple[str, str], ...] = ()
    controller: str | None = None

    @property
    def heading(self) -> str | None:
        """The ``--heading`` topic, or None."""
        return dict(self.topics).get("heading")


@dataclass(frozen=True)
class ResolvedRobot:
    """A robot description with where it came from.

    Attributes:
        robot: The description the command uses (overrides applied).
        path: The robot file read, or None.
        geometry_source: Where the nominal geometry (wheelbase, wheel diameter) came from:
            the highest-precedence source that gave either of them (``defaults`` when none
            did); ``geometry_keys`` says it per key.
        warnings: What the caller must tell the user (for example that the geometry is the
            built-in defaults).
        geometry_keys: ``(key, source)`` for every key of :data:`GEOMETRY_KEYS`.
    """

    robot: Robot
    path: Path | None
    geometry_source: GeometrySource
    warnings: tuple[str, ...] = ()
    geometry_keys: tuple[tuple[str, GeometrySource], ...] = ()

    @property
    def key_sources(self) -> dict[str, GeometrySource]:
        """``geometry_keys`` as a mapping."""
        return dict(self.geometry_keys)


def with_topics(robot: Robot, topics: tuple[tuple[str, str], ...]) -> Robot:
    """``robot`` with command-line topic overrides applied (see :data:`TOPIC_OVERRIDES`).

    Raises:
        HeadingTopicError: An empty topic name (a usage error).
    """
    for role, topic in topics:
        if role not in TOPIC_OVERRIDES:
            raise HeadingTopicError(f"unknown topic role {role!r}")
        if not topic.strip():
            flag = "--heading" if role == "heading" else f"--{role.replace('_', '-')}-topic"
            raise HeadingTopicError(f"{flag}: the topic name is empty")
        robot = set_key(robot, TOPIC_OVERRIDES[role], topic.strip())
    return robot


_D = Robot()
DEFAULTS_WARNING = (
    "no robot geometry given (no robot file, --controller-yaml or --urdf): using the built-in "
    f"defaults (wheelbase {_D.wheelbase:g} m, wheel diameter {_D.wheel_diameter:g} m, "
    f"{_D.encoder_counts_per_rev} counts/rev); the estimate is only as right as they are"
)
"""The warning every command gives when it runs on the built-in geometry."""


def resolve(log: Path, options: RobotOptions) -> ResolvedRobot:
    """The robot description a command on ``log`` uses, and where it came from.

    Precedence, per key of :data:`GEOMETRY_KEYS`: command-line flags > robot file >
    controller YAML > URDF > built-in defaults; the robot file wins only for the keys it
    sets (in either spelling, ``wheel_radius`` or ``wheel_diameter``). The wheelbase is the
    effective one, ``wheel_separation * wheel_separation_multiplier``: a separation from any
    source is multiplied by the multiplier of the highest-precedence source that gives one
    (a robot file's ``wheelbase`` is already effective and is taken as it is).
    ``geometry_source`` is the highest-precedence source of the wheelbase and the wheel
    diameter; :data:`DEFAULTS_WARNING` is in ``warnings`` exactly when neither came from a
    source, another warning names the one that did not when only one did.

    Args:
        log: The log the robot drove (a robot file beside it is found).
        options: What the command line gave.

    Raises:
        RobotFileError: An unreadable or invalid robot file, controller YAML or URDF.
        HeadingTopicError: An empty topic override.
    """
    log = Path(log)
    if options.controller is not None and options.controller_yaml is None:
        raise HeadingTopicError("--controller names a node of --controller-yaml; give that file")
    path = options.robot_file if options.robot_file is not None else find_robot_file(log)
    path = Path(path) if path is not None else None
    loaded = load_robot_file(path) if path is not None else None
    robot = loaded.robot if loaded is not None else Robot()
    written = loaded.keys if loaded is not None else frozenset()
    robot, sources = merge_geometry(
        robot,
        written,
        Path(options.controller_yaml) if options.controller_yaml is not None else None,
        Path(options.urdf) if options.urdf is not None else None,
        options.controller,
    )
    csv_counts: tuple[str, ...] = ()
    if _is_csv(log) and sources["encoder_counts_per_rev"] in ("controller-yaml", "urdf"):
        # ROS wheel angles are radians, counted at a virtual resolution; a CSV log's ticks
        # are the encoders' own counts, which only the robot file can give.
        robot = replace(robot, encoder_counts_per_rev=_D.encoder_counts_per_rev)
        sources["encoder_counts_per_rev"] = "defaults"
        csv_counts = (
            (
                f"{log.name} is a CSV log of encoder counts: its encoder_counts_per_rev comes "
                "from the robot file only (the controller YAML and URDF do not know it); "
                f"using {_D.encoder_counts_per_rev}"
            ),
        )
    geometry = [sources["wheelbase"], sources["wheel_diameter"]]
    source = min(geometry, key=GEOMETRY_SOURCES.index)
    notes: tuple[str, ...] = ()
    if source == "defaults":
        notes = (DEFAULTS_WARNING,)
    elif "defaults" in geometry:
        key = "wheelbase" if sources["wheelbase"] == "defaults" else "wheel_diameter"
        default = getattr(_D, key)
        notes = (f"no {key} given (robot file, --controller-yaml or --urdf): using {default:g} m",)
    keys = tuple((k, sources[k]) for k in GEOMETRY_KEYS)
    return ResolvedRobot(
        with_topics(robot, options.topics), path, source, (*notes, *csv_counts), keys
    )


def _is_csv(log: Path) -> bool:
    """Whether ``log`` is a CSV log (by its content; a missing file by its suffix)."""
    from formats.registry import detect_format  # noqa: PLC0415 - avoid an import cycle

    try:
        return detect_format(log) == "csv"
    except (OSError, ValueError):
        return log.suffix.lower() == ".csv"

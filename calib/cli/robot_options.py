"""The robot and topic options of every command that reads a log, as one RobotOptions."""

from __future__ import annotations

import functools
import inspect
import typing
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from calib.cli.common import reported_errors

if TYPE_CHECKING:
    from calib.robot_config import ResolvedRobot, RobotOptions

__all__ = [
    "ROBOT_FLAGS",
    "ControllerOpt",
    "ControllerYamlOpt",
    "HeadingOpt",
    "RobotOpt",
    "UrdfOpt",
    "resolve_for",
    "robot_options",
    "with_robot_options",
]

RobotOpt = Annotated[
    Path | None,
    typer.Option(
        "--robot",
        metavar="FILE",
        help="Robot file (default: <log>.robot.yaml or robot.yaml beside the log).",
    ),
]
ControllerYamlOpt = Annotated[
    Path | None,
    typer.Option(
        "--controller-yaml",
        metavar="FILE",
        help="diff_drive_controller parameters (ROS 2 or ROS 1 YAML): wheel separation, "
        "radius, multipliers, joint names; the robot file wins over it.",
    ),
]
ControllerOpt = Annotated[
    str | None,
    typer.Option(
        "--controller",
        metavar="NAME",
        help="The controller node in --controller-yaml (default: the one node whose "
        "parameters hold wheel_radius or wheel joint names).",
    ),
]
UrdfOpt = Annotated[
    Path | None,
    typer.Option(
        "--urdf",
        metavar="FILE",
        help="URDF of the robot: wheel joints' origins and cylinder radii (below the robot "
        "file and the controller YAML).",
    ),
]
HeadingOpt = Annotated[
    str | None,
    typer.Option(
        "--heading",
        metavar="TOPIC",
        help="Heading reference topic (LaserScan, Imu, PoseStamped or Odometry) for this run, "
        "overriding the robot file's heading.topic.",
    ),
]


def _topic_option(flag: str, what: str) -> Any:
    return Annotated[
        str | None,
        typer.Option(flag, metavar="TOPIC", help=f"{what} topic, overriding the robot file's."),
    ]


ROBOT_FLAGS: tuple[tuple[str, str | None, Any], ...] = (
    ("robot_file", None, RobotOpt),
    ("controller_yaml", None, ControllerYamlOpt),
    ("controller", None, ControllerOpt),
    ("urdf", None, UrdfOpt),
    ("heading", "heading", HeadingOpt),
    ("wheels_topic", "wheels", _topic_option("--wheels-topic", "Wheel JointState or Odometry")),
    ("sonar_front_topic", "sonar_front", _topic_option("--sonar-front-topic", "Front sonar")),
    ("sonar_rear_topic", "sonar_rear", _topic_option("--sonar-rear-topic", "Rear sonar")),
    ("cmd_vel_topic", "cmd_vel", _topic_option("--cmd-vel-topic", "Velocity command")),
    ("gains_topic", "gains", _topic_option("--gains-topic", "Compensation gains")),
    ("truth_topic", "ground_truth", _topic_option("--truth-topic", "Ground-truth pose")),
    ("odom_topic", "odometry", _topic_option("--odom-topic", "Odometry")),
)
"""The options of every command that reads a log: ``(parameter, topic role or None, type)``.

The roles are :data:`calib.robot_config.TOPIC_OVERRIDES`'."""


def robot_options(
    robot_file: Path | None = None,
    controller_yaml: Path | None = None,
    urdf: Path | None = None,
    controller: str | None = None,
    **topics: str | None,
) -> RobotOptions:
    """The :class:`RobotOptions` of the command-line values (parameter names of ROBOT_FLAGS).

    Args:
        robot_file: ``--robot``.
        controller_yaml: ``--controller-yaml``.
        urdf: ``--urdf``.
        controller: ``--controller`` (the node in the controller YAML).
        **topics: The topic flags by parameter name (``heading``, ``wheels_topic``, ...);
            None for a flag not given.

    Raises:
        HeadingTopicError: An empty topic name (a usage error), named by its flag.
    """
    from calib.robot_config import HeadingTopicError, RobotOptions  # noqa: PLC0415 - numpy

    roles = {name: role for name, role, _ in ROBOT_FLAGS if role is not None}
    unknown = set(topics) - set(roles)
    if unknown:
        raise TypeError(f"not topic options: {', '.join(sorted(unknown))}")
    pairs = tuple(
        (roles[name], topic)
        for name, _, _ in ROBOT_FLAGS
        if (topic := topics.get(name)) is not None
    )
    for name, topic in topics.items():
        if topic is not None and not topic.strip():
            flag = "--heading" if name == "heading" else f"--{name.replace('_', '-')}"
            raise HeadingTopicError(f"{flag}: the topic name is empty")
    if controller is not None and controller_yaml is None:
        raise HeadingTopicError("--controller names a node of --controller-yaml; give that file")
    return RobotOptions(
        robot_file=robot_file,
        controller_yaml=controller_yaml,
        urdf=urdf,
        topics=pairs,
        controller=controller,
    )


def with_robot_options(command: Callable[..., None]) -> Callable[..., None]:
    """Give a command the options of :data:`ROBOT_FLAGS` in place of its ``robot`` parameter.

    The command declares ``robot: RobotOptions`` (no default); the command line shows
    ``--robot FILE``, ``--controller-yaml FILE``, ``--urdf FILE``, ``--heading TOPIC`` and the
    other topic flags there, and the command receives them as one :class:`RobotOptions`.
    ``robot``'s annotation is replaced, never evaluated: the command module may import
    :class:`RobotOptions` for type checking only (:mod:`calib.robot_config` loads numpy).
    """
    signature = inspect.signature(command)
    if "robot" not in signature.parameters:
        raise TypeError(f"{command.__name__} has no 'robot' parameter")
    hints = typing.get_type_hints(command, localns={"RobotOptions": None}, include_extras=True)
    flags = [
        inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=None, annotation=kind)
        for name, _, kind in ROBOT_FLAGS
    ]
    params: list[inspect.Parameter] = []
    for p in signature.parameters.values():
        if p.name == "robot":
            params += flags
        else:
            kind = inspect.Parameter.KEYWORD_ONLY
            params.append(p.replace(kind=kind, annotation=hints.get(p.name, p.annotation)))

    @functools.wraps(command)
    def wrapper(**kwargs: Any) -> None:
        values = {name: kwargs.pop(name) for name, _, _ in ROBOT_FLAGS}
        with reported_errors():
            options = robot_options(**values)
        command(robot=options, **kwargs)

    wrapper.__signature__ = signature.replace(  # type: ignore[attr-defined]
        parameters=params, return_annotation=hints.get("return", signature.return_annotation)
    )
    wrapper.__annotations__ = {p.name: p.annotation for p in params} | {"return": None}
    return wrapper


def resolve(log: Path, options: RobotOptions) -> ResolvedRobot:
    """:func:`calib.robot_config.resolve`, imported on first use (tests patch this name)."""
    from calib.robot_config import resolve as resolving  # noqa: PLC0415 - numpy

    return resolving(log, options)


def resolve_for(log: Path, options: RobotOptions) -> ResolvedRobot:
    """:func:`calib.robot_config.resolve`, its warnings shown as ``calib: warning:`` lines."""
    resolved = resolve(log, options)
    for note in resolved.warnings:
        typer.echo(f"calib: warning: {note}", err=True)
    return resolved

"""Where each key of a robot's geometry comes from: robot file, controller YAML, URDF, defaults.

:func:`merge_geometry` fills the keys of :data:`GEOMETRY_KEYS` a robot file does not set from
a ``diff_drive_controller`` parameters YAML (:mod:`formats.ros_geometry`), then a URDF
(:mod:`formats.urdf`); :func:`calib.robot_config.resolve` uses it.
"""

from __future__ import annotations

from dataclasses import fields, is_dataclass, replace
from pathlib import Path
from typing import Any, Literal

from formats.robot import Robot

__all__ = [
    "GEOMETRY_KEYS",
    "GEOMETRY_SOURCES",
    "ROS_COUNTS_PER_REV",
    "GeometrySource",
    "merge_geometry",
    "set_key",
]

GeometrySource = Literal["robot-file", "controller-yaml", "urdf", "defaults"]
"""Where a robot's nominal geometry came from (``geometry_source`` in the JSON)."""

GEOMETRY_SOURCES: tuple[GeometrySource, ...] = (
    "robot-file",
    "controller-yaml",
    "urdf",
    "defaults",
)

GEOMETRY_KEYS: tuple[str, ...] = (
    "wheelbase",
    "wheel_diameter",
    "wheel_separation_multiplier",
    "left_wheel_radius_multiplier",
    "right_wheel_radius_multiplier",
    "left_joint",
    "right_joint",
    "encoder_counts_per_rev",
)
"""Keys :func:`calib.robot_config.resolve` takes from the robot file, the controller YAML or
the URDF, each from the highest-precedence source that gives it
(``ResolvedRobot.geometry_keys``). The radius
multipliers are the gains in force (``recorded_gains``), the joints ``wheels.left_joint`` /
``right_joint``."""

ROS_COUNTS_PER_REV = 1 << 20
"""``encoder_counts_per_rev`` a controller YAML or URDF gives (a robot file's wins): ROS wheel
angles are float radians, so the counts are a virtual resolution, fine enough (about 6e-6
rad) that rounding the angles to counts is negligible."""


def set_key(robot: Robot, key: str, value: Any) -> Robot:
    """``robot`` with the dotted robot-file ``key`` (``section.name``) set to ``value``."""
    head, _, rest = key.partition(".")
    if not rest:
        if head not in {f.name for f in fields(robot)}:
            raise ValueError(f"no robot-file key {key}")  # a programming error, not a user's
        return replace(robot, **{head: value})
    section: Any = getattr(robot, head)
    if not is_dataclass(section) or rest not in {f.name for f in fields(section)}:
        raise ValueError(f"no robot-file key {key}")  # a programming error, not a user's
    changed: Any = replace(section, **{rest: value})  # type: ignore[type-var]
    return replace(robot, **{head: changed})


_FILE_KEYS: dict[str, tuple[str, ...]] = {
    "wheelbase": ("wheelbase", "wheel_separation"),
    "wheel_diameter": ("wheel_diameter", "wheel_radius"),
    "wheel_separation_multiplier": ("wheel_separation_multiplier",),
    "left_wheel_radius_multiplier": ("left_wheel_radius_multiplier", "recorded_gains.c_left"),
    "right_wheel_radius_multiplier": ("right_wheel_radius_multiplier", "recorded_gains.c_right"),
    "left_joint": ("wheels.left_joint", "left_wheel_names"),
    "right_joint": ("wheels.right_joint", "right_wheel_names"),
    "encoder_counts_per_rev": ("encoder_counts_per_rev",),
}
_TARGET = {
    "wheel_diameter": "wheel_diameter",
    "wheel_separation_multiplier": "wheel_separation_multiplier",
    "left_wheel_radius_multiplier": "recorded_gains.c_left",
    "right_wheel_radius_multiplier": "recorded_gains.c_right",
    "left_joint": "wheels.left_joint",
    "right_joint": "wheels.right_joint",
    "encoder_counts_per_rev": "encoder_counts_per_rev",
}


def _ros_values(
    robot: Robot, controller_yaml: Path | None, urdf_path: Path | None, controller: str | None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The geometry keys the controller YAML and the URDF give (absent keys left out)."""
    from formats.ros_geometry import load_controller_geometry  # noqa: PLC0415
    from formats.urdf import load_urdf_geometry  # noqa: PLC0415

    yaml: dict[str, Any] = {}
    if controller_yaml is not None:
        c = load_controller_geometry(controller_yaml, controller)
        pairs = {
            "wheelbase": c.wheel_separation,
            "wheel_diameter": None if c.wheel_radius is None else 2.0 * c.wheel_radius,
            "wheel_separation_multiplier": c.separation_multiplier,
            "left_wheel_radius_multiplier": c.left_multiplier,
            "right_wheel_radius_multiplier": c.right_multiplier,
            "left_joint": c.left_wheels[0] if c.left_wheels else None,
            "right_joint": c.right_wheels[0] if c.right_wheels else None,
        }
        yaml = {k: v for k, v in pairs.items() if v is not None}
        yaml["_left"], yaml["_right"] = c.left_wheels, c.right_wheels
        if "wheel_diameter" in yaml:
            yaml["encoder_counts_per_rev"] = ROS_COUNTS_PER_REV
    urdf: dict[str, Any] = {}
    if urdf_path is not None:
        left = (robot.wheels.left_joint,) if robot.wheels.left_joint else yaml.get("_left", ())
        right = (robot.wheels.right_joint,) if robot.wheels.right_joint else yaml.get("_right", ())
        u = load_urdf_geometry(urdf_path, tuple(left), tuple(right))
        urdf = {
            "wheelbase": u.wheel_separation,
            "wheel_diameter": 2.0 * u.wheel_radius,
            "left_joint": u.left_joints[0],
            "right_joint": u.right_joints[0],
            "encoder_counts_per_rev": ROS_COUNTS_PER_REV,
        }
    return yaml, urdf


def merge_geometry(
    robot: Robot,
    written: frozenset[str],
    controller_yaml: Path | None,
    urdf_path: Path | None,
    controller: str | None = None,
) -> tuple[Robot, dict[str, GeometrySource]]:
    """``robot`` with the geometry keys its file did not set taken from the ROS files.

    Args:
        robot: The robot file's description (defaults for the keys it does not set).
        written: The keys the robot file set, as written (:func:`formats.load_robot_file`).
        controller_yaml: The controller parameters YAML, or None.
        urdf_path: The URDF, or None.
        controller: The controller node in ``controller_yaml`` (None: found).

    Returns:
        The description, and the source of every key of :data:`GEOMETRY_KEYS`.

    Raises:
        RobotFileError: An unreadable or invalid controller YAML or URDF.
    """
    file_separation = robot.wheel_separation  # a robot file's wheel_separation, as written
    yaml, urdf = _ros_values(robot, controller_yaml, urdf_path, controller)
    chain: tuple[tuple[GeometrySource, dict[str, Any]], ...] = (
        ("controller-yaml", yaml),
        ("urdf", urdf),
    )
    sources: dict[str, GeometrySource] = {}
    for key in GEOMETRY_KEYS:
        if any(k in written for k in _FILE_KEYS[key]):
            sources[key] = "robot-file"
            continue
        sources[key] = next((name for name, values in chain if key in values), "defaults")
        if key in _TARGET and sources[key] != "defaults":
            value = dict(chain)[sources[key]][key]
            robot = set_key(robot, _TARGET[key], value)
    if sources["wheelbase"] != "defaults" and "wheelbase" not in written:
        raw = (
            file_separation
            if sources["wheelbase"] == "robot-file"
            else dict(chain)[sources["wheelbase"]]["wheelbase"]
        )
        robot = replace(robot, wheelbase=raw * robot.wheel_separation_multiplier)
    return robot, sources

"""Which topic of a ROS or MCAP log plays which role (wheels, sonars, heading, the rest).

Roles come from the robot file's topic keys, else are detected when unambiguous (see the
README's table); :func:`formats.heading_topics.resolve_heading` chooses the heading
reference. A missing or mistyped configured topic and an ambiguous needed role are errors
naming the log, the topics and the robot-file key to set. Without a wheel JointState topic, a
wheel controller's ``nav_msgs/Odometry`` stands in (``wheels.odometry_topic``, or the one
topic whose name says so); its twist is turned into wheel angles by
:mod:`formats.odom_wheels`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from formats.errors import LogFormatError, NoWheelSourceError, UnknownColumnWarning
from formats.heading_topics import TRUTH_HINTS, resolve_heading
from formats.topic_map import (
    JOINT_STATE,
    MULTI_ARRAY,
    ODOMETRY,
    POSE_STAMPED,
    RANGE,
    TWIST,
    TWIST_STAMPED,
    TopicInfo,
    TopicMap,
    configured_topic,
    log_error,
    topic_listing,
)

if TYPE_CHECKING:
    from pathlib import Path

    from formats.robot import Robot

__all__ = ["Peek", "joint_names", "resolve_topics"]

Peek = Callable[[str], Any]
"""Returns the first decoded message of a topic (or None)."""


def _frame_id(message: Any) -> str:
    header = getattr(message, "header", None)
    return str(getattr(header, "frame_id", "") or "")


def _side_of(text: str) -> str | None:
    low = text.lower()
    hits = [s for s in ("front", "rear") if s in low]
    return hits[0] if len(hits) == 1 else None


def joint_names(message: Any) -> list[str]:
    """Joint names of a JointState message (empty when it has none)."""
    return [str(n) for n in (getattr(message, "name", None) or [])]


def _pick_joints(path: Path, topic: str, names: Sequence[str], robot: Robot) -> tuple[str, str]:
    left, right = robot.wheels.left_joint, robot.wheels.right_joint
    if left is not None and right is not None:
        for key, joint in (("wheels.left_joint", left), ("wheels.right_joint", right)):
            if joint not in names:
                raise log_error(
                    path,
                    f"topic {topic} has no joint {joint!r} (robot file key {key}); joints: "
                    f"{', '.join(names) or 'none'}",
                )
        return left, right
    lefts = [n for n in names if "left" in n.lower()]
    rights = [n for n in names if "right" in n.lower()]
    if len(lefts) == 1 and len(rights) == 1:
        return left or lefts[0], right or rights[0]
    raise log_error(
        path,
        f"cannot tell the wheel joints of topic {topic} (joints: {', '.join(names) or 'none'});"
        " set robot file keys wheels.left_joint and wheels.right_joint",
    )


def _sonars(
    path: Path,
    topics: Sequence[TopicInfo],
    robot: Robot,
    peek: Peek,
    reasons: dict[str, str],
    *,
    required: bool,
) -> dict[str, str | None]:
    """Front and rear sonar topics; unresolved ones are None when not ``required``."""
    by_name = {t.name: t for t in topics}
    sonar = {"front": robot.sonar.front_topic, "rear": robot.sonar.rear_topic}
    for side, name in sonar.items():
        if name is not None:
            configured_topic(path, by_name, name, f"sonar.{side}_topic", (RANGE,))
            reasons[f"sonar_{side}"] = f"robot file sonar.{side}_topic"
    missing = [side for side, name in sonar.items() if name is None]
    if not missing:
        return sonar
    ranges = [t for t in topics if t.msgtype == RANGE and t.count > 0]
    ranges = [t for t in ranges if t.name not in sonar.values()]
    found: dict[str, list[str]] = {"front": [], "rear": []}
    for t in ranges:
        which = _side_of(t.name) or _side_of(_frame_id(peek(t.name)))
        if which is not None:
            found[which].append(t.name)
    unknown = []
    for side in missing:
        if len(found[side]) == 1:
            sonar[side] = found[side][0]
            reasons[f"sonar_{side}"] = f"Range topic whose name or frame_id says {side}"
        elif required:
            raise log_error(
                path,
                f"cannot tell the {side} sonar among Range topics {topic_listing(ranges)}; set "
                f"robot file key sonar.{side}_topic (or name another heading source with "
                "robot file key heading.topic, --heading TOPIC)",
            )
        else:
            unknown.append(side)
    if unknown and ranges:
        warnings.warn(
            f"{path}: cannot tell the {' and '.join(unknown)} sonar among Range topics "
            f"{topic_listing(ranges)}; not read (set robot file key "
            f"{', '.join(f'sonar.{side}_topic' for side in unknown)})",
            UnknownColumnWarning,
            stacklevel=4,
        )
    return sonar


def _optional(
    path: Path, topics: Sequence[TopicInfo], robot: Robot, heading: str | None, wheels: str
) -> tuple[dict[str, str | None], dict[str, str]]:
    """Commands, gains, ground truth and odometry topics (None when absent or ambiguous)."""
    by_name = {t.name: t for t in topics}
    optional: dict[str, str | None] = {}
    reasons: dict[str, str] = {}
    keys: dict[str, tuple[str | None, tuple[str, ...]]] = {
        "cmd_vel": (robot.topics.cmd_vel, (TWIST, TWIST_STAMPED)),
        "gains": (robot.topics.gains, (MULTI_ARRAY,)),
        "ground_truth": (robot.topics.ground_truth, (POSE_STAMPED,)),
        "odometry": (robot.topics.odometry, (ODOMETRY,)),
    }
    for role, (configured, types) in keys.items():
        if configured is not None:
            optional[role] = configured_topic(path, by_name, configured, f"topics.{role}", types)
            reasons[role] = f"robot file topics.{role}"
            if configured in (heading, wheels):
                what = "the heading reference (heading.topic, --heading)"
                raise log_error(
                    path,
                    f"topic {configured} is named both by robot file key topics.{role} and as "
                    f"{what if configured == heading else 'the wheel source'}; one topic plays "
                    "one role",
                )
            continue
        candidates = [
            t
            for t in topics
            if t.msgtype in types and t.count > 0 and t.name not in (heading, wheels)
        ]
        of_type = len(candidates)
        hint = _NAME_HINTS.get(role)
        if hint is not None:
            candidates = [t for t in candidates if any(h in t.name.lower() for h in hint)]
        words = hint
        if role == "ground_truth" and len(candidates) > 1:
            telling = [t for t in candidates if any(h in t.name.lower() for h in TRUTH_HINTS)]
            if len(telling) == 1:
                candidates, words = telling, TRUTH_HINTS
        if len(candidates) == 1:
            optional[role] = candidates[0].name
            reasons[role] = (
                f"the only {candidates[0].msgtype} topic"
                if of_type == 1
                else f"the only {candidates[0].msgtype} topic whose name contains "
                + " or ".join(f"'{w}'" for w in words or ())
            )
        else:
            optional[role] = None
            if candidates:
                warnings.warn(
                    f"{path}: several {'/'.join(types)} topics ({topic_listing(candidates)}); "
                    f"none used for {role}, set robot file key topics.{role}",
                    UnknownColumnWarning,
                    stacklevel=4,
                )
    return optional, reasons


def _says_wheel_odometry(name: str, frame: str) -> bool:
    """Whether an Odometry topic's name (or frame_id) says it is a wheel controller's."""
    low = name.lower().strip("/")
    if any(word in low for word in _NOT_WHEEL_ODOMETRY):
        return False
    parts = low.split("/")
    if low == "odom" or ("wheel" in parts[-1] and "odom" in parts[-1]):
        return True
    controller = len(parts) > 1 and any(w in parts[-2] for w in _WHEEL_CONTROLLER)
    if parts[-1] in ("odom", "odometry") and controller:
        return True
    return "wheel" in frame.lower()


def _wheel_topic(
    path: Path, topics: Sequence[TopicInfo], robot: Robot, peek: Peek, reasons: dict[str, str]
) -> tuple[str, str]:
    """The wheel source topic and its kind (``joint_states`` or ``odometry``).

    Raises:
        LogFormatError: A configured topic missing or mistyped, several JointState topics.
        NoWheelSourceError: No JointState topic and no Odometry topic that can stand in.
    """
    by_name = {t.name: t for t in topics}
    heading = robot.heading.topic
    named = robot.wheels.odometry_topic
    if named is not None:
        configured_topic(path, by_name, named, "wheels.odometry_topic", (ODOMETRY,))
        reasons["wheels"] = "robot file wheels.odometry_topic"
        reasons["wheel_source"] = _rebuilt(robot, named)
        return named, "odometry"
    wheels = robot.wheels.joint_states_topic
    if wheels is not None:
        key = "wheels.joint_states_topic"
        configured_topic(path, by_name, wheels, key, (JOINT_STATE, ODOMETRY))
        reasons["wheels"] = f"robot file {key}"
        if by_name[wheels].msgtype == ODOMETRY:
            reasons["wheel_source"] = _rebuilt(robot, wheels)
            return wheels, "odometry"
        return wheels, "joint_states"
    candidates = [t for t in topics if t.msgtype == JOINT_STATE and t.count > 0]
    if len(candidates) == 1:
        reasons["wheels"] = "the only sensor_msgs/JointState topic"
        return candidates[0].name, "joint_states"
    if candidates:
        raise LogFormatError(
            f"{path}: found {len(candidates)} sensor_msgs/JointState topics (topics: "
            f"{topic_listing(candidates)}); set robot file key wheels.joint_states_topic to "
            "the JointState topic with the wheel joints",
        )
    odometry = [t for t in topics if t.msgtype == ODOMETRY and t.count > 0 and t.name != heading]
    telling = [t for t in odometry if _says_wheel_odometry(t.name, _frame_id(peek(t.name)))]
    if len(telling) == 1:
        name = telling[0].name
        reasons["wheels"] = (
            "no JointState topic; the only nav_msgs/Odometry topic whose name or frame says "
            "wheel odometry"
        )
        reasons["wheel_source"] = _rebuilt(robot, name)
        return name, "odometry"
    found = (
        f"{len(telling)} Odometry topics that look like wheel odometry ({topic_listing(telling)})"
        if telling
        else f"no wheel Odometry topic among {topic_listing(odometry)}"
        if odometry
        else f"no Odometry topic other than the heading reference {heading}"
        if heading in by_name and by_name[heading].msgtype == ODOMETRY
        else "no Odometry topic either"
    )
    raise NoWheelSourceError(
        f"{path}: found 0 sensor_msgs/JointState topics and {found} (topics: "
        f"{topic_listing(topics)}); set robot file key wheels.joint_states_topic to the "
        "JointState topic with the wheel joints, or wheels.odometry_topic to the wheel "
        "controller's nav_msgs/Odometry topic",
    )


def _rebuilt(robot: Robot, topic: str) -> str:
    g = robot.recorded_gains
    return (
        f"wheel angles rebuilt from the twist of {topic} with separation {robot.wheelbase:.6g} m "
        f"(multiplier included), wheel radius {robot.wheel_diameter / 2:.6g} m, radius "
        f"multipliers {g.c_left:.6g}, {g.c_right:.6g}"
    )


def resolve_topics(path: Path, topics: Sequence[TopicInfo], robot: Robot, peek: Peek) -> TopicMap:
    """Map topics to roles from the robot file, or detect them when unambiguous.

    The heading source is the two sonars when the log has Range topics (or the robot file
    names one), else the heading reference of :func:`formats.heading_topics.resolve_heading`
    (always that one when ``heading.topic`` is set; the sonars are then read too when they
    can be told apart).

    Raises:
        LogFormatError: Empty log, missing or mistyped configured topic, an ambiguous
            mapping, or the wheel source named as the heading reference; the message names
            the file, the topics and the robot-file key to set.
        NoWheelSourceError: No wheel JointState topic and no Odometry topic to stand in.
    """
    if not topics or sum(t.count for t in topics) == 0:
        raise log_error(
            path,
            "the log holds no messages (needed: sensor_msgs/JointState wheel encoders, robot "
            "file key wheels.joint_states_topic, and a heading source: sensor_msgs/Range "
            "sonars, keys sonar.front_topic and sonar.rear_topic, or a LaserScan, Imu, "
            "PoseStamped or Odometry topic, key heading.topic)",
        )
    reasons: dict[str, str] = {}
    wheels, source = _wheel_topic(path, topics, robot, peek, reasons)
    if source == "odometry":
        left = right = ""
    else:
        left, right = _pick_joints(path, wheels, joint_names(peek(wheels)), robot)
        reasons["joints"] = (
            "robot file wheels.left_joint/right_joint"
            if robot.wheels.left_joint and robot.wheels.right_joint
            else "joint names containing 'left' and 'right'"
        )

    sonars = bool(robot.sonar.front_topic or robot.sonar.rear_topic) or any(
        t.msgtype == RANGE and t.count > 0 for t in topics
    )
    heading = resolve_heading(path, topics, robot, sonars=sonars)
    if heading is not None:
        reasons["heading"] = heading[2]
    sonar = _sonars(path, topics, robot, peek, reasons, required=heading is None)
    if heading is not None and heading[0] == wheels:
        raise log_error(
            path,
            f"topic {wheels} is both the wheel source and the heading reference (heading.topic,"
            " --heading): the wheels would be calibrated against themselves",
        )
    optional, more = _optional(path, topics, robot, heading[0] if heading else None, wheels)
    reasons.update(more)
    return TopicMap(
        wheel_source=source,
        wheels=wheels,
        left_joint=left,
        right_joint=right,
        front=sonar["front"],
        rear=sonar["rear"],
        cmd=optional["cmd_vel"],
        gains=optional["gains"],
        truth=optional["ground_truth"],
        odometry=optional["odometry"],
        heading=heading[0] if heading else None,
        heading_type=heading[1] if heading else None,
        reasons=reasons,
    )


_WHEEL_CONTROLLER = ("cont", "wheel", "diff", "drive")
"""Words in the namespace of an ``odom`` topic that say a wheel controller publishes it
(``/husky_velocity_controller/odom``, ``/diff_cont/odom``, ``/diff_drive/odom``)."""

_NOT_WHEEL_ODOMETRY = (
    "filtered", "ekf", "ukf", "fused", "gps", "global", "truth", "ground", "mocap", "visual",
    "lidar", "laser", "icp", "slam", "reference",
)  # fmt: skip
"""Words in an Odometry topic's name that say it is not a wheel controller's odometry."""

_NAME_HINTS = {"gains": ("gain",), "ground_truth": ("truth", "ground", "mocap")}
"""Without a robot-file key these roles need a telling topic name: Float64MultiArray and
PoseStamped are common types (controller commands, goal poses) that must not be mistaken.
Among several ground-truth candidates the only one named ``truth`` or ``ground`` wins (a
``/mocap/pose`` beside ``/ground_truth/pose`` is a heading reference)."""

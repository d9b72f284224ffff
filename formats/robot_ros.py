"""``diff_drive_controller``'s parameter names in a robot file (see :mod:`formats.robot`).

``wheel_separation`` sets ``wheelbase = wheel_separation * wheel_separation_multiplier`` (the
effective track the controller's odometry uses), ``wheel_radius`` sets ``wheel_diameter =
2 r``, the radius multipliers set the gains in force (``recorded_gains``) and the wheel names
(a name or a list, the first kept) the JointState joints.
"""

from __future__ import annotations

import math
from typing import Any

from formats.errors import RobotFileError

__all__ = ["ROS_KEYS", "ros_names"]

ROS_KEYS: dict[str, str] = {
    "wheel_separation": "wheelbase",
    "wheel_radius": "wheel_diameter",
    "left_wheel_radius_multiplier": "recorded_gains.c_left",
    "right_wheel_radius_multiplier": "recorded_gains.c_right",
    "left_wheel_names": "wheels.left_joint",
    "right_wheel_names": "wheels.right_joint",
}
"""``diff_drive_controller`` parameter names a robot file may use, and the key each sets."""


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RobotFileError(f"{where}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise RobotFileError(f"{where}: expected a finite number, got {value!r}")
    if not value > 0:
        raise RobotFileError(f"{where}: must be positive, got {value!r}")
    return float(value)


def _joint_name(value: Any, where: str) -> str:
    names = value if isinstance(value, list) else [value]
    if not names or not all(isinstance(n, str) and n.strip() for n in names):
        raise RobotFileError(f"{where}: expected a joint name or a list of names, got {value!r}")
    return str(names[0]).strip()


def ros_names(data: dict[Any, Any], source: str) -> dict[Any, Any]:
    """``data`` with the ROS names of :data:`ROS_KEYS` turned into the tool's keys.

    Raises:
        RobotFileError: A ROS name and the key it sets both given, or a ROS name's value
            not a finite positive number (not joint names, for the wheel names).
    """
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for ros, key in ROS_KEYS.items():
        if ros not in out:
            continue
        value = out.pop(ros)
        head, _, rest = key.partition(".")
        section = out.setdefault(head, {}) if rest else out
        if not isinstance(section, dict):
            continue  # _build says the section must be a mapping
        if (rest or head) in section:
            raise RobotFileError(
                f"{source}: both {ros} and {key} are given; they set the same value, keep one"
            )
        where = f"{source}: {ros}"
        if ros == "wheel_separation":
            multiplier = out.get("wheel_separation_multiplier", 1.0)
            factor = _number(multiplier, f"{source}: wheel_separation_multiplier")
            section[head] = _number(value, where) * factor
        elif ros == "wheel_radius":
            section[head] = 2.0 * _number(value, where)
        elif ros.endswith("_names"):
            section[rest] = _joint_name(value, where)
        else:
            section[rest] = _number(value, where)
    return out

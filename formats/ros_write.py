"""Turn a canonical run into standard ROS messages (for the bag and MCAP writers).

Topics come from the robot file, with defaults ``/joint_states`` (joints ``left_wheel_joint``
and ``right_wheel_joint``), ``/sonar/front``, ``/sonar/rear``, ``/cmd_vel`` (``Twist``),
``/calib/gains`` (``Float64MultiArray``, written when the gains change) and
``/ground_truth/pose`` (``PoseStamped``). Every message is stamped with its sample time, which
is also its log time.
"""

from __future__ import annotations

import contextlib
import heapq
import math
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from formats.errors import OutputError
from formats.ros_common import JOINT_STATE, MULTI_ARRAY, POSE_STAMPED, RANGE, TWIST

if TYPE_CHECKING:
    from formats.robot import Robot
    from formats.run import RunLog

__all__ = ["Event", "atomic_output", "ros_events", "topic_names"]

Event = tuple[int, int, str, str, Any]
"""``(log_ns, order, topic, msgtype, message)``."""


def topic_names(robot: Robot) -> dict[str, str]:
    """Topic per role for writing (robot file values, else the defaults)."""
    t, s, w = robot.topics, robot.sonar, robot.wheels
    return {
        "wheels": w.joint_states_topic or "/joint_states",
        "left_joint": w.left_joint or "left_wheel_joint",
        "right_joint": w.right_joint or "right_wheel_joint",
        "sonar_front": s.front_topic or "/sonar/front",
        "sonar_rear": s.rear_topic or "/sonar/rear",
        "cmd_vel": t.cmd_vel or "/cmd_vel",
        "gains": t.gains or "/calib/gains",
        "ground_truth": t.ground_truth or "/ground_truth/pose",
    }


def _header(types: dict[str, Any], stamp: int, frame: str) -> Any:
    time_type, header_type = types["builtin_interfaces/msg/Time"], types["std_msgs/msg/Header"]
    time = time_type(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
    if "seq" in header_type.__dataclass_fields__:
        return header_type(seq=0, stamp=time, frame_id=frame)
    return header_type(stamp=time, frame_id=frame)


def ros_events(run: RunLog, robot: Robot, types: dict[str, Any]) -> Iterator[Event]:
    """Messages for ``run`` in log-time order, built with a typestore's classes."""
    names = topic_names(robot)
    empty = np.zeros(0, dtype=np.float64)
    rev = (2.0 * math.pi) / robot.encoder_counts_per_rev
    rim = math.pi * robot.wheel_diameter / robot.encoder_counts_per_rev

    def joints() -> Iterator[Event]:
        cls = types[JOINT_STATE]
        for stamp, ticks in zip(run.time_ns.tolist(), run.ticks.tolist(), strict=True):
            yield (
                stamp,
                0,
                names["wheels"],
                JOINT_STATE,
                cls(
                    header=_header(types, stamp, ""),
                    name=[names["left_joint"], names["right_joint"]],
                    position=np.array(ticks, dtype=np.float64) * rev,
                    velocity=empty,
                    effort=empty,
                ),
            )

    def sonar(role: str, channel: Any, order: int) -> Iterator[Event]:
        cls = types[RANGE]
        frame = role
        for stamp, value in zip(channel.time_ns.tolist(), channel.range_m.tolist(), strict=True):
            yield (
                stamp,
                order,
                names[role],
                RANGE,
                cls(
                    header=_header(types, stamp, frame),
                    radiation_type=0,
                    field_of_view=0.35,
                    min_range=robot.sonar.min_range,
                    max_range=robot.sonar.max_range,
                    range=value,
                ),
            )

    def commands() -> Iterator[Event]:
        if run.commands is None:
            return
        twist, vector = types[TWIST], types["geometry_msgs/msg/Vector3"]
        for stamp, (left, right) in zip(run.time_ns.tolist(), run.commands.tolist(), strict=True):
            v = 0.5 * (left + right) * rim
            omega = (right - left) * rim / robot.wheelbase
            yield (
                stamp,
                3,
                names["cmd_vel"],
                TWIST,
                twist(linear=vector(x=v, y=0.0, z=0.0), angular=vector(x=0.0, y=0.0, z=omega)),
            )

    def gains() -> Iterator[Event]:
        if run.gains is None:
            return
        cls = types[MULTI_ARRAY]
        layout = types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
        previous = None
        for stamp, pair in zip(run.time_ns.tolist(), run.gains.tolist(), strict=True):
            if pair != previous:
                previous = pair
                yield (
                    stamp,
                    4,
                    names["gains"],
                    MULTI_ARRAY,
                    cls(layout=layout, data=np.array(pair, dtype=np.float64)),
                )

    def truth() -> Iterator[Event]:
        if run.truth is None:
            return
        pose_stamped = types[POSE_STAMPED]
        pose, point = types["geometry_msgs/msg/Pose"], types["geometry_msgs/msg/Point"]
        quat = types["geometry_msgs/msg/Quaternion"]
        for stamp, (x, y, th) in zip(run.time_ns.tolist(), run.truth.tolist(), strict=True):
            yield (
                stamp,
                5,
                names["ground_truth"],
                POSE_STAMPED,
                pose_stamped(
                    header=_header(types, stamp, "map"),
                    pose=pose(
                        position=point(x=x, y=y, z=0.0),
                        orientation=quat(x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2)),
                    ),
                ),
            )

    yield from heapq.merge(
        joints(),
        sonar("sonar_front", run.sonar_front, 1),
        sonar("sonar_rear", run.sonar_rear, 2),
        commands(),
        gains(),
        truth(),
        key=lambda e: (e[0], e[1]),
    )


@contextlib.contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """A fresh path in a temporary folder beside ``path``; renamed onto it on success.

    Works for files and folders (ROS 2 bags). An existing folder target is refused; an
    existing file is replaced only by a complete new one.

    Raises:
        OutputError: The target folder is missing, the target is an existing folder, or the
            rename failed; nothing is left behind.
    """
    parent = path.parent if str(path.parent) else Path()
    if not parent.is_dir():
        raise OutputError(f"{path}: folder {parent} does not exist")
    if path.is_dir():
        raise OutputError(f"{path}: already exists (remove it first)")
    scratch: Path | None = None
    try:
        scratch = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=parent))
        target = scratch / path.name
        yield target
        target.replace(path)
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err})") from err
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)

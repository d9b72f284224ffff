"""Which family decoder reads a mapped topic, by its role and message type."""

from __future__ import annotations

from typing import TYPE_CHECKING

from formats.decode_gains import gain_columns
from formats.decode_imu import imu_columns
from formats.decode_joints import joint_columns
from formats.decode_range import range_columns
from formats.decode_scan import scan_columns
from formats.decode_twist import pose_columns, twist_columns
from formats.topic_map import IMU, LASER_SCAN, ODOMETRY

if TYPE_CHECKING:
    from pathlib import Path

    from formats.payloads import Messages, Payloads
    from formats.run_assembly import Columns
    from formats.topic_map import TopicMap

__all__ = ["decode_topic"]


def decode_topic(
    path: Path,
    payloads: Payloads,
    messages: Messages,
    role: str,
    mapping: TopicMap,
    joints: tuple[int, int] | None = None,
) -> Columns:
    """The columns of a topic playing ``role`` (in bulk when its payloads allow).

    Args:
        path: The log (for error messages).
        payloads: The topic's payloads.
        messages: Decodes them one by one (the fallback).
        role: The topic's role (:meth:`formats.topic_map.TopicMap.roles`).
        mapping: The log's topic mapping (wheel joint names, heading type).
        joints: Where the previous block of a JointState topic found the wheel joints.

    Raises:
        LogFormatError: A message lacks a field the role needs, or has a wrong value.
    """
    where = f"{path}: topic {payloads.topic}"
    if role == "wheels" and mapping.wheel_source == "odometry":
        return twist_columns(payloads, messages, where, odometry=True)
    if role == "wheels":
        left, right = mapping.left_joint, mapping.right_joint
        return joint_columns(payloads, messages, left, right, where, joints)
    if role in ("sonar_front", "sonar_rear"):
        return range_columns(payloads, messages, where)
    if role == "cmd_vel":
        return twist_columns(payloads, messages, where, odometry=False)
    if role == "gains":
        return gain_columns(payloads, messages, where)
    if role == "heading" and mapping.heading_type == LASER_SCAN:
        return scan_columns(payloads, messages, where)
    if role == "heading" and mapping.heading_type == IMU:
        return imu_columns(payloads, messages, where)
    if role == "heading":
        odometry = mapping.heading_type == ODOMETRY
        return pose_columns(payloads, messages, where, odometry=odometry)
    return pose_columns(payloads, messages, where, odometry=role == "odometry")

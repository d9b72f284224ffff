"""What the ROS and MCAP importers share, by concern (this module re-exports them).

- Topic mapping: :mod:`formats.topic_map` (type names, :class:`TopicInfo`,
  :class:`TopicMap`), :mod:`formats.topic_roles` (:func:`resolve_topics`).
- Decoding: :mod:`formats.payloads` (a topic's raw payloads), :mod:`formats.layout` (one
  structured dtype per topic), one module per message family (:mod:`formats.decode_joints`,
  :mod:`formats.decode_range`, :mod:`formats.decode_twist`, :mod:`formats.decode_imu`,
  :mod:`formats.decode_scan`, :mod:`formats.decode_gains`), shared values
  (:mod:`formats.ros_values`: the time rule, yaw).
- Run assembly: :mod:`formats.run_assembly` (:class:`RunAccumulator`) and
  :mod:`formats.heading_topics` (the heading reference).

Time rule: a message's header stamp when it is non-zero, else the log (receive) time.
"""

from __future__ import annotations

from formats.ros_values import as_namespace
from formats.ros_values import stamp_of as _stamp
from formats.run_assembly import RunAccumulator
from formats.topic_map import (
    HEADING_TYPES,
    IMU,
    JOINT_STATE,
    LASER_SCAN,
    MULTI_ARRAY,
    ODOMETRY,
    POSE_STAMPED,
    RANGE,
    TWIST,
    TWIST_STAMPED,
    TopicInfo,
    TopicMap,
    normalize_type,
)
from formats.topic_roles import resolve_topics

__all__ = [
    "HEADING_TYPES",
    "IMU",
    "JOINT_STATE",
    "LASER_SCAN",
    "MULTI_ARRAY",
    "ODOMETRY",
    "POSE_STAMPED",
    "RANGE",
    "TWIST",
    "TWIST_STAMPED",
    "RunAccumulator",
    "TopicInfo",
    "TopicMap",
    "_stamp",
    "as_namespace",
    "normalize_type",
    "resolve_topics",
]

"""ROS 1 bags and ROS 2 bags (sqlite3 and mcap storage), by concern (re-exported here).

- :mod:`formats.ros1_read`: :func:`read_ros1`.
- :mod:`formats.ros2_read`: :func:`read_ros2`, :func:`checkpointed`.
- :mod:`formats.log_read`: the decode-and-assemble loop both share (and the MCAP reader):
  raw payloads collected per topic, each topic decoded in bulk.
- :mod:`formats.bag_write`: :func:`write_ros1`, :func:`write_ros2`.
"""

from __future__ import annotations

from formats.bag_write import write_ros1, write_ros2
from formats.log_read import Progress, sha256_of
from formats.msgdefs import typestore
from formats.ros1_read import read_ros1
from formats.ros2_read import checkpointed, read_ros2
from formats.ros2_sqlite import ros2_wal_files

__all__ = [
    "Progress",
    "checkpointed",
    "read_ros1",
    "read_ros2",
    "ros2_wal_files",
    "sha256_of",
    "typestore",
    "write_ros1",
    "write_ros2",
]

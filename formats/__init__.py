"""Importers, writers and gain files (bytes <-> canonical run model)."""

# Every public name loads on first use (PEP 562 ``__getattr__``): ``import formats`` costs
# nothing, and a command imports only the modules it uses. A new public name is three lines:
# its import under TYPE_CHECKING (for mypy and IDEs), its entry in ``__all__`` and its
# ``name: module`` line in ``_LAZY``; tests/calib/test_startup.py checks the three agree.

from __future__ import annotations

import sys
from importlib import import_module
from types import ModuleType
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from formats.absolute import KINDS, AbsoluteSeries
    from formats.atomic import atomic_write
    from formats.bags import (
        checkpointed,
        read_ros1,
        read_ros2,
        ros2_wal_files,
        sha256_of,
        write_ros1,
        write_ros2,
    )
    from formats.channels import ImuChannel, PoseChannel, ScanChannel
    from formats.csv_log import CSV_COLUMNS, read_csv_log, unwrap_counts, write_csv_log
    from formats.decode_gains import GainColumns
    from formats.decode_imu import ImuColumns
    from formats.decode_joints import JointColumns
    from formats.decode_range import RangeColumns
    from formats.decode_scan import ScanColumns
    from formats.decode_twist import PoseColumns, TwistColumns
    from formats.errors import (
        DamagedLogWarning,
        ExportError,
        FormatError,
        GainFileError,
        LogFormatError,
        NoWheelSourceError,
        OutputError,
        RobotFileError,
        RunModelError,
        UnknownColumnWarning,
    )
    from formats.export import (
        MULTIPLIER_KEYS,
        ROS1_RANGE,
        Multipliers,
        export_text,
        multipliers,
        update_controller_file,
    )
    from formats.gains import GAINS_SCHEMA_VERSION, GainFile, read_gains, write_gains
    from formats.inspect import MIN_RATE_SPAN_NS, LogInspection, TopicSummary, inspect_log
    from formats.limits import DEFAULT_LIMITS, ReadLimits
    from formats.log_read import read_run
    from formats.mcap_log import read_mcap, write_mcap
    from formats.msgdefs import Decoders, MessageDefinition, is_service_event, standard_decoder
    from formats.odom_wheels import (
        OdometryGeometry,
        corrected_multipliers,
        wheel_angles,
        wheel_source,
    )
    from formats.payloads import Payloads, payloads_of
    from formats.registry import READERS, WRITERS, detect_format, read_log, write_log
    from formats.robot import (
        ROS_KEYS,
        AdaptationParams,
        CrossCouplingParams,
        DriveParams,
        HeadingParams,
        ImuParams,
        LaserParams,
        PoseParams,
        RecordedGains,
        Robot,
        RobotFile,
        SonarParams,
        TopicsParams,
        WheelsParams,
        load_robot,
        load_robot_file,
        parse_robot,
        parse_robot_keys,
        robot_yaml,
    )
    from formats.ros2_bag import open_ros2_bag
    from formats.ros_geometry import ControllerGeometry, load_controller_geometry
    from formats.ros_write import HEADING_DEFAULTS
    from formats.run import RunLog, RunMetadata, SonarChannel
    from formats.topic_decode import decode_topic
    from formats.topic_map import HEADING_TYPES
    from formats.trajectory_files import (
        TRAJECTORY_CSV_HEADER,
        tum_rows,
        write_trajectory_csv,
        write_tum,
    )
    from formats.urdf import UrdfGeometry, load_urdf_geometry

__all__ = [
    "CSV_COLUMNS",
    "DEFAULT_LIMITS",
    "GAINS_SCHEMA_VERSION",
    "HEADING_DEFAULTS",
    "HEADING_TYPES",
    "KINDS",
    "MIN_RATE_SPAN_NS",
    "MULTIPLIER_KEYS",
    "READERS",
    "ROS1_RANGE",
    "ROS_KEYS",
    "TRAJECTORY_CSV_HEADER",
    "WRITERS",
    "AbsoluteSeries",
    "AdaptationParams",
    "ControllerGeometry",
    "CrossCouplingParams",
    "DamagedLogWarning",
    "Decoders",
    "DriveParams",
    "ExportError",
    "FormatError",
    "GainColumns",
    "GainFile",
    "GainFileError",
    "HeadingParams",
    "ImuChannel",
    "ImuColumns",
    "ImuParams",
    "JointColumns",
    "LaserParams",
    "LogFormatError",
    "LogInspection",
    "MessageDefinition",
    "Multipliers",
    "NoWheelSourceError",
    "OdometryGeometry",
    "OutputError",
    "Payloads",
    "PoseChannel",
    "PoseColumns",
    "PoseParams",
    "RangeColumns",
    "ReadLimits",
    "RecordedGains",
    "Robot",
    "RobotFile",
    "RobotFileError",
    "RunLog",
    "RunMetadata",
    "RunModelError",
    "ScanChannel",
    "ScanColumns",
    "SonarChannel",
    "SonarParams",
    "TopicSummary",
    "TopicsParams",
    "TwistColumns",
    "UnknownColumnWarning",
    "UrdfGeometry",
    "WheelsParams",
    "atomic_write",
    "checkpointed",
    "corrected_multipliers",
    "decode_topic",
    "detect_format",
    "export_text",
    "inspect_log",
    "is_service_event",
    "load_controller_geometry",
    "load_robot",
    "load_robot_file",
    "load_urdf_geometry",
    "multipliers",
    "open_ros2_bag",
    "parse_robot",
    "parse_robot_keys",
    "payloads_of",
    "read_csv_log",
    "read_gains",
    "read_log",
    "read_mcap",
    "read_ros1",
    "read_ros2",
    "read_run",
    "robot_yaml",
    "ros2_wal_files",
    "sha256_of",
    "standard_decoder",
    "tum_rows",
    "unwrap_counts",
    "update_controller_file",
    "wheel_angles",
    "wheel_source",
    "write_csv_log",
    "write_gains",
    "write_log",
    "write_mcap",
    "write_ros1",
    "write_ros2",
    "write_trajectory_csv",
    "write_tum",
]

_LAZY: dict[str, str] = {
    "KINDS": "formats.absolute",
    "AbsoluteSeries": "formats.absolute",
    "atomic_write": "formats.atomic",
    "checkpointed": "formats.bags",
    "read_ros1": "formats.bags",
    "read_ros2": "formats.bags",
    "ros2_wal_files": "formats.bags",
    "sha256_of": "formats.bags",
    "write_ros1": "formats.bags",
    "write_ros2": "formats.bags",
    "ImuChannel": "formats.channels",
    "PoseChannel": "formats.channels",
    "ScanChannel": "formats.channels",
    "CSV_COLUMNS": "formats.csv_log",
    "read_csv_log": "formats.csv_log",
    "unwrap_counts": "formats.csv_log",
    "write_csv_log": "formats.csv_log",
    "DamagedLogWarning": "formats.errors",
    "ExportError": "formats.errors",
    "FormatError": "formats.errors",
    "GainFileError": "formats.errors",
    "LogFormatError": "formats.errors",
    "NoWheelSourceError": "formats.errors",
    "OutputError": "formats.errors",
    "RobotFileError": "formats.errors",
    "RunModelError": "formats.errors",
    "UnknownColumnWarning": "formats.errors",
    "MULTIPLIER_KEYS": "formats.export",
    "ROS1_RANGE": "formats.export",
    "Multipliers": "formats.export",
    "export_text": "formats.export",
    "multipliers": "formats.export",
    "update_controller_file": "formats.export",
    "GAINS_SCHEMA_VERSION": "formats.gains",
    "GainFile": "formats.gains",
    "read_gains": "formats.gains",
    "write_gains": "formats.gains",
    "LogInspection": "formats.inspect",
    "TopicSummary": "formats.inspect",
    "inspect_log": "formats.inspect",
    "MIN_RATE_SPAN_NS": "formats.inspect",
    "DEFAULT_LIMITS": "formats.limits",
    "ReadLimits": "formats.limits",
    "read_mcap": "formats.mcap_log",
    "write_mcap": "formats.mcap_log",
    "OdometryGeometry": "formats.odom_wheels",
    "corrected_multipliers": "formats.odom_wheels",
    "wheel_angles": "formats.odom_wheels",
    "wheel_source": "formats.odom_wheels",
    "READERS": "formats.registry",
    "WRITERS": "formats.registry",
    "detect_format": "formats.registry",
    "read_log": "formats.registry",
    "write_log": "formats.registry",
    "ROS_KEYS": "formats.robot",
    "AdaptationParams": "formats.robot",
    "CrossCouplingParams": "formats.robot",
    "DriveParams": "formats.robot",
    "HeadingParams": "formats.robot",
    "ImuParams": "formats.robot",
    "LaserParams": "formats.robot",
    "PoseParams": "formats.robot",
    "RecordedGains": "formats.robot",
    "Robot": "formats.robot",
    "RobotFile": "formats.robot",
    "SonarParams": "formats.robot",
    "TopicsParams": "formats.robot",
    "WheelsParams": "formats.robot",
    "load_robot": "formats.robot",
    "load_robot_file": "formats.robot",
    "parse_robot": "formats.robot",
    "parse_robot_keys": "formats.robot",
    "robot_yaml": "formats.robot",
    "ControllerGeometry": "formats.ros_geometry",
    "load_controller_geometry": "formats.ros_geometry",
    "HEADING_DEFAULTS": "formats.ros_write",
    "RunLog": "formats.run",
    "RunMetadata": "formats.run",
    "SonarChannel": "formats.run",
    "HEADING_TYPES": "formats.topic_map",
    "TRAJECTORY_CSV_HEADER": "formats.trajectory_files",
    "tum_rows": "formats.trajectory_files",
    "write_trajectory_csv": "formats.trajectory_files",
    "write_tum": "formats.trajectory_files",
    "UrdfGeometry": "formats.urdf",
    "load_urdf_geometry": "formats.urdf",
    "Decoders": "formats.msgdefs",
    "MessageDefinition": "formats.msgdefs",
    "is_service_event": "formats.msgdefs",
    "standard_decoder": "formats.msgdefs",
    "open_ros2_bag": "formats.ros2_bag",
    "Payloads": "formats.payloads",
    "payloads_of": "formats.payloads",
    "decode_topic": "formats.topic_decode",
    "read_run": "formats.log_read",
    "JointColumns": "formats.decode_joints",
    "GainColumns": "formats.decode_gains",
    "TwistColumns": "formats.decode_twist",
    "PoseColumns": "formats.decode_twist",
    "RangeColumns": "formats.decode_range",
    "ImuColumns": "formats.decode_imu",
    "ScanColumns": "formats.decode_scan",
}
"""The module of each public name (a name that is its own module: that submodule)."""


def __getattr__(name: str) -> object:
    """Import the module of a public name on its first use and keep the name (PEP 562).

    Any other name of a submodule imports that submodule, as ``from PACKAGE import NAME``.
    """
    module = _LAZY.get(name)
    if module is None:
        if not name.startswith("__"):
            try:
                return import_module(f"{__name__}.{name}")
            except ModuleNotFoundError as err:
                if err.name != f"{__name__}.{name}":
                    raise
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    found = import_module(module)
    value = found if module == f"{__name__}.{name}" else getattr(found, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The public names, loaded or not, and the module's own."""
    return sorted({*globals(), *__all__})


class _Package(ModuleType):
    """The package's module type: importing a submodule never shadows a public name.

    The import system binds each submodule it loads on its package; ``multipliers`` is both
    a public function (of :mod:`formats.export`) and the submodule :mod:`formats.multipliers`.
    """

    def __setattr__(self, name: str, value: object) -> None:
        if isinstance(value, ModuleType) and _LAZY.get(name, value.__name__) != value.__name__:
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package

"""Importers, writers and gain files (bytes <-> canonical run model)."""

from formats.absolute import (
    KINDS,
    AbsoluteSeries,
)
from formats.atomic import (
    atomic_write,
)
from formats.bags import (
    checkpointed,
    read_ros1,
    read_ros2,
    ros2_wal_files,
    sha256_of,
    write_ros1,
    write_ros2,
)
from formats.channels import (
    ImuChannel,
    PoseChannel,
    ScanChannel,
)
from formats.csv_log import (
    CSV_COLUMNS,
    read_csv_log,
    unwrap_counts,
    write_csv_log,
)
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
from formats.gains import (
    GAINS_SCHEMA_VERSION,
    GainFile,
    read_gains,
    write_gains,
)
from formats.inspect import (
    LogInspection,
    TopicSummary,
    inspect_log,
)
from formats.limits import (
    DEFAULT_LIMITS,
    ReadLimits,
)
from formats.mcap_log import (
    read_mcap,
    write_mcap,
)
from formats.odom_wheels import (
    OdometryGeometry,
    corrected_multipliers,
    wheel_angles,
    wheel_source,
)
from formats.registry import (
    READERS,
    WRITERS,
    detect_format,
    read_log,
    write_log,
)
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
from formats.ros_geometry import (
    ControllerGeometry,
    load_controller_geometry,
)
from formats.ros_write import (
    HEADING_DEFAULTS,
)
from formats.run import (
    RunLog,
    RunMetadata,
    SonarChannel,
)
from formats.topic_map import (
    HEADING_TYPES,
)
from formats.trajectory_files import (
    TRAJECTORY_CSV_HEADER,
    tum_rows,
    write_trajectory_csv,
    write_tum,
)
from formats.urdf import (
    UrdfGeometry,
    load_urdf_geometry,
)

__all__ = [
    "CSV_COLUMNS",
    "DEFAULT_LIMITS",
    "GAINS_SCHEMA_VERSION",
    "HEADING_DEFAULTS",
    "HEADING_TYPES",
    "KINDS",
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
    "DriveParams",
    "ExportError",
    "FormatError",
    "GainFile",
    "GainFileError",
    "HeadingParams",
    "ImuChannel",
    "ImuParams",
    "LaserParams",
    "LogFormatError",
    "LogInspection",
    "Multipliers",
    "NoWheelSourceError",
    "OdometryGeometry",
    "OutputError",
    "PoseChannel",
    "PoseParams",
    "ReadLimits",
    "RecordedGains",
    "Robot",
    "RobotFile",
    "RobotFileError",
    "RunLog",
    "RunMetadata",
    "RunModelError",
    "ScanChannel",
    "SonarChannel",
    "SonarParams",
    "TopicSummary",
    "TopicsParams",
    "UnknownColumnWarning",
    "UrdfGeometry",
    "WheelsParams",
    "atomic_write",
    "checkpointed",
    "corrected_multipliers",
    "detect_format",
    "export_text",
    "inspect_log",
    "load_controller_geometry",
    "load_robot",
    "load_robot_file",
    "load_urdf_geometry",
    "multipliers",
    "parse_robot",
    "parse_robot_keys",
    "read_csv_log",
    "read_gains",
    "read_log",
    "read_mcap",
    "read_ros1",
    "read_ros2",
    "robot_yaml",
    "ros2_wal_files",
    "sha256_of",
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

# Readers that follow the bag (issue 10): message definitions, opening any ROS 2 bag.
from formats.inspect import MIN_RATE_SPAN_NS
from formats.msgdefs import (
    Decoders,
    MessageDefinition,
    is_service_event,
    standard_decoder,
)
from formats.ros2_bag import open_ros2_bag

__all__ += [
    "MIN_RATE_SPAN_NS",
    "Decoders",
    "MessageDefinition",
    "is_service_event",
    "open_ros2_bag",
    "standard_decoder",
]

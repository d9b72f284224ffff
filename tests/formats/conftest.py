"""Fixtures writing small logs directly with rosbags and mcap (not with our writers)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from tests.realbags import realbag

N = 120  # wheel samples, 10 ms apart
T0 = 1_700_000_000_000_000_000  # a realistic epoch start (ns)
RANGES_F = np.float32(1.2) + np.float32(0.001) * np.arange(N // 7, dtype=np.float32)
COUNTS_PER_REV = 2000


def expected_ticks() -> np.ndarray:
    return np.column_stack([np.arange(N) * 20, np.arange(N) * 21]).astype(np.int64)


def _header(ts, stamp, frame=""):
    t = ts.types["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9)
    header = ts.types["std_msgs/msg/Header"]
    if "seq" in header.__dataclass_fields__:
        return header(seq=0, stamp=t, frame_id=frame)
    return header(stamp=t, frame_id=frame)


def messages(ts, stamped=True):
    """(topic, type, log_ns, message) of a tiny calibration run."""
    empty = np.zeros(0)
    rev = 2 * math.pi / COUNTS_PER_REV
    out = []
    for i, ticks in enumerate(expected_ticks().tolist()):
        t = T0 + i * 10_000_000
        out.append(
            (
                "/wheels",
                "sensor_msgs/msg/JointState",
                t,
                ts.types["sensor_msgs/msg/JointState"](
                    header=_header(ts, t if stamped else 0),
                    name=["base_left_wheel", "base_right_wheel"],
                    position=np.array(ticks, dtype=np.float64) * rev,
                    velocity=empty,
                    effort=empty,
                ),
            )
        )
        if i % 7 == 0 and i // 7 < RANGES_F.size:
            for topic, frame in (("/us/a", "sonar_front_link"), ("/us/b", "sonar_rear_link")):
                out.append(
                    (
                        topic,
                        "sensor_msgs/msg/Range",
                        t,
                        ts.types["sensor_msgs/msg/Range"](
                            header=_header(ts, t, frame),
                            radiation_type=0,
                            field_of_view=0.3,
                            min_range=0.15,
                            max_range=3.0,
                            range=float(RANGES_F[i // 7]),
                        ),
                    )
                )
    return out


@pytest.fixture
def realbags() -> Path:
    """``../shared/realbags``; the test fails (not skips) when it is missing."""
    return realbag()


@pytest.fixture
def ros2_store():
    return get_typestore(Stores.ROS2_HUMBLE)


@pytest.fixture
def ros1_store():
    return get_typestore(Stores.ROS1_NOETIC)


def write_ros1(path: Path, ts, compression=None):
    from rosbags.rosbag1 import Writer

    writer = Writer(path)
    if compression:
        writer.set_compression(Writer.CompressionFormat[compression])
    with writer:
        cons = {}
        for topic, msgtype, t, msg in messages(ts):
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(cons[topic], t, ts.serialize_ros1(msg, msgtype))
    return path


def write_ros2(path: Path, ts, storage="sqlite3", stamped=True):
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        cons = {}
        for topic, msgtype, t, msg in messages(ts, stamped):
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(cons[topic], t, ts.serialize_cdr(msg, msgtype))
    return path


def write_mcap_cdr(path: Path, ts, compression="ZSTD"):
    from mcap.writer import CompressionType, Writer

    with path.open("wb") as stream:
        writer = Writer(stream, compression=CompressionType[compression])
        writer.start(profile="ros2", library="test")
        channels = {}
        for topic, msgtype, t, msg in messages(ts):
            if topic not in channels:
                text, _ = ts.generate_msgdef(msgtype, ros_version=2)
                schema = writer.register_schema(msgtype, "ros2msg", text.encode())
                channels[topic] = writer.register_channel(topic, "cdr", schema)
            writer.add_message(channels[topic], t, bytes(ts.serialize_cdr(msg, msgtype)), t)
        writer.finish()
    return path


def _jsonable(msg):
    if hasattr(msg, "__dataclass_fields__"):
        return {
            k: _jsonable(getattr(msg, k)) for k in msg.__dataclass_fields__ if k != "__msgtype__"
        }
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, list):
        return [_jsonable(v) for v in msg]
    return msg


def write_mcap_json(path: Path, ts):
    """JSON messages with jsonschema schemas, as Foxglove tools write them."""
    from mcap.writer import Writer

    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="test")
        channels = {}
        for topic, msgtype, t, msg in messages(ts):
            if topic not in channels:
                schema = writer.register_schema(
                    msgtype.replace("/msg/", "/"), "jsonschema", b'{"type": "object"}'
                )
                channels[topic] = writer.register_channel(topic, "json", schema)
            writer.add_message(channels[topic], t, json.dumps(_jsonable(msg)).encode(), t)
        writer.finish()
    return path


def write_one_message_mcap(path: Path, topic: str, schema_name: str, definition: bytes):
    """An MCAP file with a single CDR message of a custom (unknown) type."""
    from mcap.writer import Writer

    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema(schema_name, "ros2msg", definition)
        channel = writer.register_channel(topic, "cdr", schema)
        writer.add_message(channel, 1, bytes(20), 1)
        writer.finish()
    return path


def set_storage_files(meta: Path, names: list[str], source: Path | None = None) -> None:
    """Write ``meta`` as ``source``'s metadata (default: itself) naming storage ``names``."""
    from ruamel.yaml import YAML

    yaml = YAML(typ="safe")
    document = yaml.load((source or meta).read_text())
    document["rosbag2_bagfile_information"]["relative_file_paths"] = names
    with meta.open("w") as stream:
        yaml.dump(document, stream)

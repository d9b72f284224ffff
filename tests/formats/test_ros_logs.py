"""ROS 1, ROS 2 and MCAP importers on files written directly with rosbags and mcap."""

from __future__ import annotations

import hashlib
import json
import shutil
import sqlite3
import warnings
from dataclasses import replace

import numpy as np
import pytest

from formats.errors import LogFormatError, UnknownColumnWarning
from formats.registry import detect_format, read_log
from formats.robot import Robot, SonarParams
from tests.formats.conftest import (
    RANGES_F,
    T0,
    expected_ticks,
    messages,
    write_mcap_cdr,
    write_mcap_json,
    write_one_message_mcap,
    write_ros1,
    write_ros2,
)


def _check(run, fmt):
    assert run.metadata.fmt == fmt
    np.testing.assert_array_equal(run.ticks, expected_ticks())
    np.testing.assert_array_equal(run.time_ns, T0 + np.arange(run.time_ns.size) * 10_000_000)
    np.testing.assert_array_equal(run.sonar_front.range_m, RANGES_F.astype(np.float64))
    np.testing.assert_array_equal(run.sonar_rear.range_m, RANGES_F.astype(np.float64))
    counts = dict(run.metadata.messages)
    assert counts["/wheels"] == expected_ticks().shape[0]
    assert counts["/us/a"] == RANGES_F.size
    assert (
        "sonar_front",
        "/us/a",
        "Range topic whose name or frame_id says front",
    ) in run.metadata.mapping


@pytest.mark.parametrize("compression", [None, "BZ2", "LZ4"])
def test_ros1_bag_under_any_name_and_compression(tmp_path, ros1_store, compression):
    path = write_ros1(tmp_path / "recording.dat", ros1_store, compression)
    assert detect_format(path) == "ros1"
    _check(read_log(path), "ros1")


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_bag_folder_and_bare_storage_file(tmp_path, ros2_store, storage):
    bag = write_ros2(tmp_path / "bag", ros2_store, storage)
    bare = next(p for p in bag.iterdir() if p.suffix in {".db3", ".mcap"})
    alone = tmp_path / ("LOG.MCAP" if storage == "mcap" else "log.db3")
    shutil.copy(bare, alone)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _check(read_log(bag), "ros2")
        run = read_log(alone)
    # rosbags' MCAP writer stores no chunk CRCs: read unchecked, and said so once per read.
    notes = [str(w.message) for w in caught]
    if storage == "mcap":
        assert len(notes) == 2
        assert all("could not be checked for damage" in n for n in notes)
    else:
        assert notes == []
    np.testing.assert_array_equal(run.ticks, expected_ticks())


@pytest.mark.parametrize("compression", ["ZSTD", "LZ4", "NONE"])
def test_bare_mcap_with_cdr(tmp_path, ros2_store, compression):
    _check(read_log(write_mcap_cdr(tmp_path / "run.mcap", ros2_store, compression)), "mcap")


def test_json_mcap(tmp_path, ros2_store):
    _check(read_log(write_mcap_json(tmp_path / "run.mcap", ros2_store)), "mcap")


def _wal_bag(tmp_path, ts):
    """A sqlite bag whose last 30 JointState rows live only in its -wal file."""
    bag = write_ros2(tmp_path / "src", ts)
    db = next(bag.glob("*.db3"))
    con = sqlite3.connect(db)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("PRAGMA wal_autocheckpoint=0")
    topic_id = con.execute("SELECT id FROM topics WHERE name='/wheels'").fetchone()[0]
    last = con.execute("SELECT MAX(timestamp) FROM messages").fetchone()[0]
    template = [m for m in messages(ts) if m[0] == "/wheels"][-1][3]
    rows = []
    for k in range(1, 31):
        t = last + k * 10_000_000
        msg = replace(
            template,
            header=replace(
                template.header,
                stamp=replace(template.header.stamp, sec=t // 10**9, nanosec=t % 10**9),
            ),
            position=template.position + k * 0.01,
        )
        rows.append((topic_id, t, bytes(ts.serialize_cdr(msg, "sensor_msgs/msg/JointState"))))
    con.executemany("INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)", rows)
    con.commit()
    copy = tmp_path / "bag"
    shutil.copytree(bag, copy)  # a snapshot while the WAL is still un-checkpointed
    con.close()
    return copy


def _digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}


def test_sqlite_wal_rows_are_read_and_the_bag_is_untouched(tmp_path, ros2_store):
    from rosbags.rosbag2 import Reader

    bag = _wal_bag(tmp_path, ros2_store)
    wal = next(bag.glob("*-wal"))
    assert wal.stat().st_size > 0
    before = _digest(bag)
    with Reader(bag) as reader:  # rosbags alone drops the WAL rows
        plain = sum(1 for c, _, _ in reader.messages() if c.topic == "/wheels")
    with pytest.warns(UnknownColumnWarning, match="-wal"):
        run = read_log(bag)
    assert plain == expected_ticks().shape[0]
    assert run.ticks.shape[0] == plain + 30
    assert dict(run.metadata.messages)["/wheels"] == plain + 30
    assert _digest(bag) == before


def test_zero_header_stamps_fall_back_to_log_time(tmp_path, ros2_store):
    run = read_log(write_ros2(tmp_path / "bag", ros2_store, stamped=False))
    np.testing.assert_array_equal(run.time_ns, T0 + np.arange(run.time_ns.size) * 10_000_000)


def _robot(**sonar):
    return Robot(sonar=SonarParams(**sonar))


def test_errors_name_file_topic_and_key(tmp_path, ros2_store):
    bag = write_ros2(tmp_path / "bag", ros2_store)
    with pytest.raises(LogFormatError) as info:
        read_log(bag, _robot(front_topic="/nope"))
    message = str(info.value)
    assert str(bag) in message
    assert "/nope" in message
    assert "sonar.front_topic" in message
    with pytest.raises(
        LogFormatError, match=r"/wheels .*sonar.rear_topic.* expected sensor_msgs/msg/Range"
    ):
        read_log(bag, _robot(rear_topic="/wheels"))


def test_ambiguous_sonars_ask_for_the_key(tmp_path, ros2_store):
    from rosbags.rosbag2 import Writer

    path = tmp_path / "bag"
    with Writer(path, version=9) as writer:
        cons = {}
        for topic, msgtype, t, msg in messages(ros2_store):
            name = {"/us/a": "/us/left", "/us/b": "/us/right"}.get(topic, topic)
            if msgtype.endswith("Range"):
                msg = replace(msg, header=replace(msg.header, frame_id="sonar"))
            if name not in cons:
                cons[name] = writer.add_connection(name, msgtype, typestore=ros2_store)
            writer.write(cons[name], t, ros2_store.serialize_cdr(msg, msgtype))
    with pytest.raises(LogFormatError, match=r"cannot tell the front sonar.*sonar\.front_topic"):
        read_log(path)
    run = read_log(path, _robot(front_topic="/us/left", rear_topic="/us/right"))
    np.testing.assert_array_equal(run.sonar_front.range_m, RANGES_F.astype(np.float64))


def test_empty_bag_is_an_error(tmp_path, ros2_store):
    from rosbags.rosbag2 import Writer

    path = tmp_path / "empty"
    with Writer(path, version=9) as writer:
        writer.add_connection("/wheels", "sensor_msgs/msg/JointState", typestore=ros2_store)
    with pytest.raises(LogFormatError, match=r"no messages"):
        read_log(path)


def test_unknown_message_type_on_a_mapped_topic(tmp_path, ros2_store):
    path = write_one_message_mcap(
        tmp_path / "odd.mcap", "/wheels", "acme/msg/Wheels", b"float64 left\nfloat64 right\n"
    )
    robot = Robot(wheels=replace(Robot().wheels, joint_states_topic="/wheels"))
    with pytest.raises(
        LogFormatError, match=r"/wheels .*wheels.joint_states_topic.*acme/msg/Wheels"
    ):
        read_log(path, robot)


def test_out_of_range_readings_become_no_echo_and_velocities_integrate(tmp_path, ros2_store):
    from rosbags.rosbag2 import Writer

    path = tmp_path / "bag"
    with Writer(path, version=9) as writer:
        cons = {}
        for topic, msgtype, t, msg in messages(ros2_store):
            if msgtype.endswith("JointState"):
                msg = replace(msg, position=np.zeros(0), velocity=np.array([2.0, 3.0]))
            elif topic == "/us/a":
                msg = replace(msg, range=5.0)
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ros2_store)
            writer.write(cons[topic], t, ros2_store.serialize_cdr(msg, msgtype))
    with pytest.warns(UnknownColumnWarning, match="integrating velocities"):
        run = read_log(path)
    assert np.all(np.isinf(run.sonar_front.range_m))
    seconds = (run.time_ns - run.time_ns[0]) * 1e-9
    expected = np.round(np.column_stack([2.0 * seconds, 3.0 * seconds]) * 2000 / (2 * np.pi))
    np.testing.assert_array_equal(run.ticks, expected.astype(np.int64))


def test_out_of_order_wheel_stamps_are_sorted_with_a_warning(tmp_path, ros2_store):
    from rosbags.rosbag2 import Writer

    path = tmp_path / "bag"
    events = messages(ros2_store)
    wheels = [i for i, e in enumerate(events) if e[0] == "/wheels"]
    a, b = wheels[10], wheels[11]
    # Two JointStates arrive swapped: log times in order, header stamps not.
    events[a], events[b] = (*events[a][:3], events[b][3]), (*events[b][:3], events[a][3])
    with Writer(path, version=9) as writer:
        cons = {}
        for topic, msgtype, t, msg in events:
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ros2_store)
            writer.write(cons[topic], t, ros2_store.serialize_cdr(msg, msgtype))
    with pytest.warns(UnknownColumnWarning, match="not strictly increasing"):
        run = read_log(path)
    np.testing.assert_array_equal(run.ticks, expected_ticks())


def _write_bag(path, ts, events):
    from rosbags.rosbag2 import Writer

    with Writer(path, version=9) as writer:
        cons = {}
        for topic, msgtype, t, msg in events:
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(cons[topic], t, ts.serialize_cdr(msg, msgtype))
    return path


def test_joints_in_changing_order_with_extra_joints(tmp_path, ros2_store):
    events = []
    for k, (topic, msgtype, t, msg) in enumerate(messages(ros2_store)):
        if msgtype.endswith("JointState"):
            left, right = msg.position
            names = ["base_left_wheel", "caster", "base_right_wheel"]
            pos = [left, 9.0, right]
            if k % 3 == 1:  # reorder: right wheel first, caster last
                names, pos = [names[2], names[0], names[1]], [right, left, 9.0]
            msg = replace(msg, name=names, position=np.array(pos))
        events.append((topic, msgtype, t, msg))
    run = read_log(_write_bag(tmp_path / "bag", ros2_store, events))
    np.testing.assert_array_equal(run.ticks, expected_ticks())


def test_other_publishers_and_nan_positions_are_skipped_with_a_warning(tmp_path, ros2_store):
    events = []
    for topic, msgtype, t, msg in messages(ros2_store):
        events.append((topic, msgtype, t, msg))
        if msgtype.endswith("JointState") and t % 3 == 0:  # an arm on the same topic
            arm = replace(msg, name=["shoulder", "elbow"], position=np.array([0.1, 0.2]))
            events.append((topic, msgtype, t + 1, arm))
    wheels = [i for i, e in enumerate(events) if e[0] == "/wheels" and "shoulder" not in e[3].name]
    bad = events[wheels[5]]
    events[wheels[5]] = (*bad[:3], replace(bad[3], position=np.array([np.nan, 1.0])))
    with pytest.warns(UnknownColumnWarning, match="skipped"):
        run = read_log(_write_bag(tmp_path / "bag", ros2_store, events))
    expected = np.delete(expected_ticks(), 5, axis=0)
    np.testing.assert_array_equal(run.ticks, expected)


def test_json_mcap_with_ros1_style_stamps(tmp_path, ros2_store):
    from mcap.writer import Writer

    from tests.formats.conftest import _jsonable

    path = tmp_path / "ros1.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        channels = {}
        for topic, msgtype, t, msg in messages(ros2_store):
            doc = _jsonable(msg)
            stamp = doc["header"]["stamp"]
            doc["header"]["stamp"] = {"secs": stamp["sec"], "nsecs": stamp["nanosec"]}
            if topic not in channels:
                schema = writer.register_schema(msgtype.replace("/msg/", "/"), "jsonschema", b"{}")
                channels[topic] = writer.register_channel(topic, "json", schema)
            writer.add_message(channels[topic], t, json.dumps(doc).encode(), t)
        writer.finish()
    run = read_log(path)
    np.testing.assert_array_equal(run.time_ns, T0 + np.arange(run.time_ns.size) * 10_000_000)


def test_a_lone_float64_multiarray_is_not_taken_for_gains(tmp_path, ros2_store):
    cls = ros2_store.types["std_msgs/msg/Float64MultiArray"]
    layout = ros2_store.types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    events = [
        *messages(ros2_store),
        (
            "/pan_tilt/commands",
            "std_msgs/msg/Float64MultiArray",
            T0,
            cls(layout=layout, data=np.array([0.9, 1.1])),
        ),
    ]
    run = read_log(_write_bag(tmp_path / "bag", ros2_store, events))
    assert run.gains is None


def test_damaged_mcap_is_a_format_error(tmp_path, ros2_store):
    path = write_mcap_cdr(tmp_path / "run.mcap", ros2_store, "LZ4")
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 64] = bytes(64)
    path.write_bytes(bytes(data))
    with pytest.raises(LogFormatError, match=str(path)):
        read_log(path)


def test_unknown_types_without_a_robot_file_list_every_topic(tmp_path):
    path = write_one_message_mcap(
        tmp_path / "odd.mcap", "/wheel_ticks", "acme_msgs/msg/WheelTicks", b"int64 left\n"
    )
    with pytest.raises(
        LogFormatError,
        match=r"/wheel_ticks \(acme_msgs/msg/WheelTicks\).*wheels\.joint_states_topic",
    ):
        read_log(path)


@pytest.mark.parametrize("content", [b"", b"\x00\x01\x02binary"])
def test_empty_or_binary_files_are_refused(tmp_path, content):
    path = tmp_path / "x.bag"
    path.write_bytes(content)
    with pytest.raises(LogFormatError, match=str(path)):
        read_log(path)


def test_inspect_counts_wal_rows(tmp_path, ros2_store):
    from formats.inspect import inspect_log

    bag = _wal_bag(tmp_path, ros2_store)
    report = inspect_log(bag)
    counts = {t.name: t.count for t in report.topics}
    assert counts["/wheels"] == expected_ticks().shape[0] + 30
    assert dict(report.messages)["/wheels"] == expected_ticks().shape[0] + 30
    assert any("-wal" in w for w in report.warnings)


def test_undecodable_ros1_messages_are_dropped_with_a_warning_unless_strict(tmp_path, ros1_store):
    from rosbags.rosbag1 import Writer

    from formats.errors import DamagedLogWarning

    path = tmp_path / "garbled.bag"
    garbled = {5, 6}  # wheel samples whose bytes are nonsense (a string length of 4 GiB)
    with Writer(path) as writer:
        cons: dict = {}
        wheel = 0
        for topic, msgtype, t, msg in messages(ros1_store):
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ros1_store)
            raw = ros1_store.serialize_ros1(msg, msgtype)
            if topic == "/wheels":
                raw = b"\xff" * len(raw) if wheel in garbled else raw
                wheel += 1
            writer.write(cons[topic], t, raw)
    with pytest.warns(DamagedLogWarning, match="topic /wheels: 2 damaged messages"):
        run = read_log(path)
    keep = np.setdiff1d(np.arange(expected_ticks().shape[0]), sorted(garbled))
    np.testing.assert_array_equal(run.ticks, expected_ticks()[keep])
    with pytest.raises(LogFormatError, match="topic /wheels: cannot decode"):
        read_log(path, strict=True)


def test_undecodable_bare_mcap_messages_are_dropped_with_a_warning_unless_strict(
    tmp_path, ros2_store
):
    """The bare MCAP reader follows the same rule as the bag readers (CRCs intact, the
    message bytes themselves nonsense: what a buggy publisher or recorder leaves)."""
    from mcap.writer import CompressionType, Writer

    from formats.errors import DamagedLogWarning

    path = tmp_path / "garbled.mcap"
    garbled = {5, 6}
    with path.open("wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="test")
        channels: dict = {}
        wheel = 0
        for topic, msgtype, t, msg in messages(ros2_store):
            if topic not in channels:
                text, _ = ros2_store.generate_msgdef(msgtype, ros_version=2)
                schema = writer.register_schema(msgtype, "ros2msg", text.encode())
                channels[topic] = writer.register_channel(topic, "cdr", schema)
            raw = bytes(ros2_store.serialize_cdr(msg, msgtype))
            if topic == "/wheels":
                raw = raw[:4] + b"\xff" * (len(raw) - 4) if wheel in garbled else raw
                wheel += 1
            writer.add_message(channels[topic], t, raw, t)
        writer.finish()
    with pytest.warns(DamagedLogWarning, match="topic /wheels: 2 damaged messages"):
        run = read_log(path)
    keep = np.setdiff1d(np.arange(expected_ticks().shape[0]), sorted(garbled))
    np.testing.assert_array_equal(run.ticks, expected_ticks()[keep])
    with pytest.raises(LogFormatError, match="topic /wheels: cannot decode"):
        read_log(path, strict=True)

"""Messages decoded with the bag's own definitions (formats.msgdefs), built by hand.

A ``sensor_msgs/JointState`` whose definition in the bag is not the standard one (its
fields reordered and one added) is written with rosbags' writers (ROS 1 and ROS 2, giving
them the custom definition) and with the mcap library (any schema text); the readers must
decode it with the bag's definition. Expected ticks are those the conftest run was built
from; the standard store decoding the same bytes is checked to go wrong (the test can fail).
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from formats import msgdefs
from formats.errors import LogFormatError, UnknownColumnWarning
from formats.msgdefs import Decoders, MessageDefinition, typestore
from formats.registry import read_log
from tests.formats.conftest import expected_ticks, messages, write_ros2
from tests.unchecked import read_log_unchecked

JOINT_STATE = "sensor_msgs/msg/JointState"
_SEP = "=" * 80 + "\n"
CUSTOM_HEAD = """std_msgs/Header header
float64[] position
string[] name
uint32 seq_no
float64[] velocity
float64[] effort
"""
IDL = f"""{_SEP}IDL: sensor_msgs/msg/JointState
module sensor_msgs {{ module msg {{ struct JointState {{
  std_msgs::msg::Header header; sequence<double> position; sequence<string> name;
  uint32 seq_no; sequence<double> velocity; sequence<double> effort;
}}; }}; }};
{_SEP}IDL: std_msgs/msg/Header
module std_msgs {{ module msg {{ struct Header {{
  builtin_interfaces::msg::Time stamp; string frame_id;
}}; }}; }};
{_SEP}IDL: builtin_interfaces/msg/Time
module builtin_interfaces {{ module msg {{ struct Time {{ int32 sec; uint32 nanosec; }}; }}; }};
"""


def _custom(ros: int):
    """(store, definition text, digest) of the custom JointState for ROS ``ros``."""
    std = get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.ROS2_HUMBLE)
    text, _ = std.generate_msgdef(JOINT_STATE, ros_version=ros)
    _, _, rest = text.partition(_SEP)
    custom = CUSTOM_HEAD + _SEP + rest
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(custom, JOINT_STATE))
    if ros == 1:
        return store, custom, store.generate_msgdef(JOINT_STATE, ros_version=1)[1]
    return store, custom, store.hash_rihs01(JOINT_STATE)


def _events(ros: int, store):
    """The conftest run with its JointState messages in the custom definition."""
    std = get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.ROS2_HUMBLE)
    out = []
    for topic, msgtype, t, msg in messages(std):
        if msgtype == JOINT_STATE:
            h = msg.header
            stamp = store.types["builtin_interfaces/msg/Time"](
                **{
                    k: getattr(h.stamp, k)
                    for k in h.stamp.__dataclass_fields__
                    if k != "__msgtype__"
                }
            )
            fields = {k: getattr(h, k) for k in h.__dataclass_fields__ if k != "__msgtype__"}
            header = store.types["std_msgs/msg/Header"](**{**fields, "stamp": stamp})
            msg = store.types[JOINT_STATE](
                header=header,
                position=msg.position,
                name=msg.name,
                seq_no=7,
                velocity=msg.velocity,
                effort=msg.effort,
            )
            out.append((topic, msgtype, t, msg, store))
        else:
            out.append((topic, msgtype, t, msg, std))
    return out


def _write_ros2(path: Path, plugin_name: str) -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer

    store, text, digest = _custom(2)
    std = get_typestore(Stores.ROS2_HUMBLE)
    with Writer(path, version=9, storage_plugin=StoragePlugin[plugin_name]) as writer:
        cons = {}
        for topic, msgtype, t, msg, ts in _events(2, store):
            if topic not in cons:
                cons[topic] = (
                    writer.add_connection(topic, msgtype, msgdef=text, rihs01=digest)
                    if ts is store
                    else writer.add_connection(topic, msgtype, typestore=std)
                )
            writer.write(cons[topic], t, ts.serialize_cdr(msg, msgtype))
    return path


def _write_mcap(path: Path, encoding: str) -> Path:
    from mcap.writer import Writer

    store, text, _ = _custom(2)
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="test")
        channels = {}
        for topic, msgtype, t, msg, ts in _events(2, store):
            if topic not in channels:
                schema_text = (
                    (IDL if encoding == "ros2idl" else text)
                    if ts is store
                    else ts.generate_msgdef(msgtype, ros_version=2)[0]
                )
                schema = writer.register_schema(
                    msgtype, encoding if ts is store else "ros2msg", schema_text.encode()
                )
                channels[topic] = writer.register_channel(topic, "cdr", schema)
            writer.add_message(channels[topic], t, bytes(ts.serialize_cdr(msg, msgtype)), t)
        writer.finish()
    return path


def _write_ros1(path: Path) -> Path:
    from rosbags.rosbag1 import Writer

    store, text, md5 = _custom(1)
    std = get_typestore(Stores.ROS1_NOETIC)
    with Writer(path) as writer:
        cons = {}
        for topic, msgtype, t, msg, ts in _events(1, store):
            if topic not in cons:
                cons[topic] = (
                    writer.add_connection(topic, msgtype, msgdef=text, md5sum=md5)
                    if ts is store
                    else writer.add_connection(topic, msgtype, typestore=std)
                )
            writer.write(cons[topic], t, ts.serialize_ros1(msg, msgtype))
    return path


BUILDERS = {
    "ros2-sqlite3": lambda tmp: _write_ros2(tmp / "bag", "SQLITE3"),
    "ros2-mcap": lambda tmp: _write_ros2(tmp / "bag", "MCAP"),
    "mcap-ros2msg": lambda tmp: _write_mcap(tmp / "log.mcap", "ros2msg"),
    "mcap-ros2idl": lambda tmp: _write_mcap(tmp / "log.mcap", "ros2idl"),
    "ros1": lambda tmp: _write_ros1(tmp / "log.bag"),
}


@pytest.mark.parametrize("kind", sorted(BUILDERS))
def test_a_custom_joint_state_definition_is_decoded_with_the_bags_own(tmp_path, kind):
    path = BUILDERS[kind](tmp_path)
    run = read_log_unchecked(path)  # rosbags' MCAP writer stores no chunk CRCs
    np.testing.assert_array_equal(run.ticks, expected_ticks())
    assert dict(run.metadata.messages)["/wheels"] == expected_ticks().shape[0]


@pytest.mark.parametrize("ros", [1, 2])
def test_the_standard_store_misreads_the_custom_bytes(ros):
    """The guard: without the bag's definition these messages do not give the ticks."""
    store, _, _ = _custom(ros)
    _, msgtype, _, msg, ts = next(e for e in _events(ros, store) if e[1] == JOINT_STATE)
    raw = ts.serialize_ros1(msg, msgtype) if ros == 1 else ts.serialize_cdr(msg, msgtype)
    std = typestore(ros)
    try:
        wrong = (
            std.deserialize_ros1(raw, msgtype) if ros == 1 else std.deserialize_cdr(raw, msgtype)
        )
    except Exception:  # noqa: BLE001 - rosbags raises several types on misread bytes
        return
    assert list(wrong.name) != list(msg.name) or not np.array_equal(wrong.position, msg.position)


def test_definitions_are_parsed_once_and_standard_ones_go_through_the_seam(tmp_path, monkeypatch):
    calls: list[str] = []
    seam = msgdefs.standard_decoder

    def counting(msgtype: str, ros: int):
        calls.append(msgtype)
        return seam(msgtype, ros)

    monkeypatch.setattr(msgdefs, "standard_decoder", counting)
    standard = write_ros2(tmp_path / "std", get_typestore(Stores.ROS2_HUMBLE))
    np.testing.assert_array_equal(read_log(standard).ticks, expected_ticks())
    # two Range topics share one definition: one decoder each for JointState and Range
    assert sorted(calls) == [JOINT_STATE, "sensor_msgs/msg/Range"]
    calls.clear()
    custom = _write_ros2(tmp_path / "custom", "SQLITE3")
    np.testing.assert_array_equal(read_log(custom).ticks, expected_ticks())
    assert calls == ["sensor_msgs/msg/Range"]  # JointState: the bag's own store


def test_one_decoder_per_definition():
    store, text, digest = _custom(2)
    decoders = Decoders(Path("x"), 2)
    custom = MessageDefinition(JOINT_STATE, "ros2msg", text, digest)
    first = decoders.decoder("/a", custom)
    assert decoders.decoder("/b", MessageDefinition(JOINT_STATE, "ros2msg", text, digest)) is first
    assert decoders.own == {JOINT_STATE}
    message = store.types[JOINT_STATE](
        header=store.types["std_msgs/msg/Header"](
            stamp=store.types["builtin_interfaces/msg/Time"](sec=1, nanosec=2), frame_id="f"
        ),
        position=np.array([1.5]),
        name=["w"],
        seq_no=9,
        velocity=np.zeros(0),
        effort=np.zeros(0),
    )
    decoded = first(store.serialize_cdr(message, JOINT_STATE))
    assert (decoded.seq_no, list(decoded.name), decoded.position.tolist()) == (9, ["w"], [1.5])


def test_a_bag_without_definitions_falls_back_to_the_standard_store(tmp_path):
    bag = write_ros2(tmp_path / "bag", get_typestore(Stores.ROS2_HUMBLE))
    [db] = bag.glob("*.db3")
    with sqlite3.connect(db) as con:
        con.execute("DROP TABLE message_definitions")  # as sqlite bags before Iron
    con.close()
    np.testing.assert_array_equal(read_log(bag).ticks, expected_ticks())


def test_a_foreign_type_hash_without_a_definition_warns_and_uses_the_standard(tmp_path):
    bag = write_ros2(tmp_path / "bag", get_typestore(Stores.ROS2_HUMBLE))
    [db] = bag.glob("*.db3")
    foreign = "RIHS01_" + "0" * 64
    with sqlite3.connect(db) as con:
        con.execute("DROP TABLE message_definitions")
        con.execute("UPDATE topics SET type_description_hash=? WHERE name='/wheels'", (foreign,))
    con.close()
    with pytest.warns(UnknownColumnWarning, match=rf"/wheels: the bag's hash of {JOINT_STATE}"):
        run = read_log(bag)
    np.testing.assert_array_equal(run.ticks, expected_ticks())


def test_an_unparsable_definition_of_a_standard_type_warns_and_uses_the_standard(tmp_path):
    from mcap.writer import Writer

    std = get_typestore(Stores.ROS2_HUMBLE)
    path = tmp_path / "log.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="test")
        channels = {}
        for topic, msgtype, t, msg in messages(std):
            if topic not in channels:
                text = "this is } not a definition" if msgtype == JOINT_STATE else None
                text = text or std.generate_msgdef(msgtype, ros_version=2)[0]
                schema = writer.register_schema(msgtype, "ros2msg", text.encode())
                channels[topic] = writer.register_channel(topic, "cdr", schema)
            writer.add_message(channels[topic], t, bytes(std.serialize_cdr(msg, msgtype)), t)
        writer.finish()
    with pytest.warns(
        UnknownColumnWarning,
        match=rf"/wheels: the ros2msg definition of {JOINT_STATE} (does not parse|is unusable)",
    ):
        run = read_log(path)
    np.testing.assert_array_equal(run.ticks, expected_ticks())


def test_an_unknown_type_without_a_usable_definition_is_refused(tmp_path):
    decoders = Decoders(tmp_path, 2)
    with pytest.raises(LogFormatError, match=r"topic /js: unknown message type acme_msgs/msg/X"):
        decoders.decoder("/js", MessageDefinition("acme_msgs/msg/X"))
    with pytest.raises(
        LogFormatError, match=r"topic /js: the ros2msg definition of acme_msgs/msg/X"
    ):
        decoders.decoder("/js", MessageDefinition("acme_msgs/msg/X", "ros2msg", "}"))


def test_service_event_topics_are_never_decoded(tmp_path):
    """A service-event topic with an unparsable definition: no error, no warning."""
    from mcap.writer import Writer

    std = get_typestore(Stores.ROS2_HUMBLE)
    path = tmp_path / "log.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="test")
        channels = {}
        bad = writer.register_schema("acme_srvs/srv/Do_Event", "ros2msg", b"} not parsed")
        event = writer.register_channel("/do/_service_event", "cdr", bad)
        for topic, msgtype, t, msg in messages(std):
            if topic not in channels:
                text, _ = std.generate_msgdef(msgtype, ros_version=2)
                schema = writer.register_schema(msgtype, "ros2msg", text.encode())
                channels[topic] = writer.register_channel(topic, "cdr", schema)
            writer.add_message(channels[topic], t, bytes(std.serialize_cdr(msg, msgtype)), t)
            writer.add_message(event, t, b"\x00\x01garbage", t)
        writer.finish()
    run = read_log(path)  # warnings are errors in this suite
    np.testing.assert_array_equal(run.ticks, expected_ticks())
    assert "/do/_service_event" not in dict(run.metadata.messages)


def _custom_message(store, seq_no: int):
    time = store.types["builtin_interfaces/msg/Time"](sec=1, nanosec=2)
    return store.types[JOINT_STATE](
        header=store.types["std_msgs/msg/Header"](stamp=time, frame_id="f"),
        position=np.array([1.5, 2.5]),
        name=["l", "r"],
        seq_no=seq_no,
        velocity=np.zeros(0),
        effort=np.zeros(0),
    )


def test_a_stub_definition_gives_way_to_the_standard_one_with_one_warning(tmp_path):
    std = get_typestore(Stores.ROS2_HUMBLE)
    raw = std.serialize_cdr(
        next(m for _, t, _, m in messages(std) if t == JOINT_STATE), JOINT_STATE
    )
    decoder = Decoders(tmp_path, 2).decoder(
        "/w", MessageDefinition(JOINT_STATE, "ros2msg", "uint8 level")
    )
    with pytest.warns(
        UnknownColumnWarning, match=r"topic /w: the bag's definition of .* does not fit"
    ):
        first = decoder(raw)
    assert list(first.name) == ["base_left_wheel", "base_right_wheel"]
    assert list(decoder(raw).name) == ["base_left_wheel", "base_right_wheel"]  # no second warning


def test_a_damaged_message_after_good_ones_does_not_switch_definitions(tmp_path):
    """Bytes the standard definition happens to read, once the bag's has decoded one."""
    store, text, digest = _custom(2)
    definition = MessageDefinition(JOINT_STATE, "ros2msg", text, digest)
    decoder = Decoders(tmp_path, 2).decoder("/w", definition)
    assert decoder(bytes(store.serialize_cdr(_custom_message(store, 5), JOINT_STATE))).seq_no == 5
    std = get_typestore(Stores.ROS2_HUMBLE)
    odd = std.serialize_cdr(
        next(m for _, t, _, m in messages(std) if t == JOINT_STATE), JOINT_STATE
    )
    std.deserialize_cdr(odd, JOINT_STATE)  # the standard definition reads these bytes
    with pytest.raises(Exception):  # noqa: B017, PT011 - rosbags' own error types
        decoder(odd)
    assert decoder(bytes(store.serialize_cdr(_custom_message(store, 6), JOINT_STATE))).seq_no == 6

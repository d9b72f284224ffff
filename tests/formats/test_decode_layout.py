"""Columnar decoding on hostile layouts: hand-built CDR in both byte orders, layouts that
change mid-log, and a bag's own (non-standard) definition, which must not take the bulk
path."""

from __future__ import annotations

import math
import struct
import warnings
from dataclasses import replace

import numpy as np
import pytest

from formats import layout
from formats.decode_imu import imus_fast, imus_slow
from formats.decode_joints import joints_fast, joints_slow
from formats.decode_range import ranges_fast, ranges_slow
from formats.decode_scan import scans_fast, scans_slow
from formats.decode_twist import poses_fast, poses_slow, twists_fast, twists_slow
from formats.msgdefs import Decoders, MessageDefinition, typestore
from formats.payloads import payloads_of
from formats.registry import read_log
from formats.topic_map import IMU, JOINT_STATE, LASER_SCAN, ODOMETRY, RANGE
from tests.formats.conftest import messages
from tests.formats.decode_helpers import assert_same, deserialized
from tests.unchecked import read_log_unchecked


class _Cdr:
    """A CDR writer by hand (the spec: numbers aligned to their size from after the 4-byte
    encapsulation header, strings as uint32 length with the NUL)."""

    def __init__(self, big: bool) -> None:
        self.order = ">" if big else "<"
        self.body = bytearray()
        self.head = b"\x00\x00\x00\x00" if big else b"\x00\x01\x00\x00"

    def _align(self, n: int) -> None:
        self.body += b"\x00" * (-len(self.body) % n)

    def num(self, code: str, *values) -> _Cdr:
        size = struct.calcsize(code)
        if values:
            self._align(size)
        self.body += struct.pack(self.order + code * len(values), *values)
        return self

    def string(self, text: str) -> _Cdr:
        data = text.encode() + b"\x00"
        self.num("I", len(data))
        self.body += data
        return self

    def seq(self, code: str, values) -> _Cdr:
        self.num("I", len(values))
        return self.num(code, *values)

    def strings(self, texts) -> _Cdr:
        self.num("I", len(texts))
        for t in texts:
            self.string(t)
        return self

    def header(self, sec: int, nsec: int, frame: str) -> _Cdr:
        return self.num("i", sec).num("I", nsec).string(frame)

    def bytes(self) -> bytes:
        return self.head + bytes(self.body)


RNG = np.random.default_rng(7)
N = 12


def _stamp(i: int) -> tuple[int, int]:
    return (0, 0) if i % 5 == 0 else (1_700_000_000 + i, int(RNG.integers(0, 10**9)))


def _joint_state(big: bool, i: int, names=("base_left", "base_right"), frame="base"):
    pos = RNG.normal(size=len(names)).tolist()
    if i == 3:
        pos[0] = math.nan  # no usable positions: velocities kept
    vel = RNG.normal(size=len(names)).tolist()
    cdr = _Cdr(big).header(*_stamp(i), frame).strings(list(names))
    cdr.seq("d", pos).seq("d", vel).seq("d", [])
    return cdr.bytes(), {"position": pos, "velocity": vel, "name": list(names)}


def _range(big: bool, i: int, frame="sonar_front"):
    value = [1.5, math.nan, 4.0, 0.1][i % 4]
    cdr = _Cdr(big).header(*_stamp(i), frame).num("B", 1).num("f", 0.3, 0.15, 3.0, value)
    return cdr.bytes(), {"range": np.float32(value), "max_range": np.float32(3.0)}


def _odometry(big: bool, i: int):
    xyz = RNG.normal(size=3).tolist()
    q = RNG.normal(size=4).tolist()
    twist = RNG.normal(size=6).tolist()
    cdr = _Cdr(big).header(*_stamp(i), "odom").string("base_link")
    cdr.num("d", *xyz).num("d", *q).num("d", *RNG.normal(size=36).tolist())
    cdr.num("d", *twist).num("d", *RNG.normal(size=36).tolist())
    return cdr.bytes(), {"x": xyz[0], "qw": q[3], "vx": twist[0], "wz": twist[5]}


def _imu(big: bool, i: int):
    q = RNG.normal(size=4).tolist()
    cov = [-1.0 if i % 3 == 0 else 0.01, *([0.0] * 8)]
    rates = RNG.normal(size=3).tolist()
    cdr = _Cdr(big).header(*_stamp(i), "imu_link").num("d", *q).num("d", *cov)
    cdr.num("d", *rates).num("d", *([0.0] * 9)).num("d", 0.0, 0.0, 9.81).num("d", *([0.0] * 9))
    return cdr.bytes(), {"qx": q[0], "cov0": cov[0], "wz": rates[2]}


def _scan(big: bool, i: int, beams=5, frame="laser"):
    ranges = RNG.uniform(0.1, 5.0, size=beams).astype(np.float32).tolist()
    cdr = _Cdr(big).header(*_stamp(i), frame)
    cdr.num("f", -1.0, 1.0, 0.5, 0.0, 0.1, 0.05, 10.0).seq("f", ranges).seq("f", [])
    return cdr.bytes(), {"ranges": np.float32(ranges)}


FAMILIES = {
    JOINT_STATE: (
        _joint_state,
        lambda p: joints_fast(p, "base_left", "base_right"),
        lambda d: joints_slow(d, "base_left", "base_right", "w"),
    ),
    RANGE: (_range, ranges_fast, lambda d: ranges_slow(d, "w")),
    ODOMETRY: (
        _odometry,
        lambda p: (twists_fast(p), poses_fast(p)),
        lambda d: (twists_slow(d, "w", odometry=True), poses_slow(d, "w", odometry=True)),
    ),
    IMU: (_imu, imus_fast, lambda d: imus_slow(d, "w")),
    LASER_SCAN: (_scan, scans_fast, lambda d: scans_slow(d, "w")),
}


def _payloads(msgtype, raws, *, standard=True, ros=2, logs=None):
    logs = [1_000 + 10 * i for i in range(len(raws))] if logs is None else logs
    return payloads_of("/t", msgtype, raws, logs, ros, standard=standard)


@pytest.mark.parametrize("big", [False, True], ids=["little", "big"])
@pytest.mark.parametrize("msgtype", list(FAMILIES))
def test_hand_built_cdr_bulk_equals_per_message_and_rosbags(msgtype, big):
    build, fast, slow = FAMILIES[msgtype]
    built = [build(big, i) for i in range(N)]
    payloads = _payloads(msgtype, [raw for raw, _ in built])
    decoded = deserialized(payloads)  # rosbags reads both byte orders
    for (_, truth), (_, message) in zip(built, decoded, strict=True):
        if msgtype == JOINT_STATE:
            assert list(message.name) == truth["name"]
            np.testing.assert_array_equal(message.position, truth["position"])
        elif msgtype == RANGE:
            np.testing.assert_array_equal(np.float32(message.range), truth["range"])
        elif msgtype == ODOMETRY:
            assert message.pose.pose.position.x == truth["x"]
            assert message.twist.twist.angular.z == truth["wz"]
        elif msgtype == IMU:
            assert message.orientation_covariance[0] == truth["cov0"]
        else:
            np.testing.assert_array_equal(message.ranges, truth["ranges"])
    bulk = fast(payloads)
    items = bulk if isinstance(bulk, tuple) else (bulk,)
    assert all(b is not None for b in items)
    assert_same(bulk, slow(decoded), f"{msgtype} big={big}")


def test_hand_built_columns_follow_the_time_rule_and_the_values():
    built = [_range(True, i) for i in range(N)]
    payloads = _payloads(RANGE, [raw for raw, _ in built])
    columns = ranges_fast(payloads)
    assert columns is not None
    expected_t = []
    for i in range(N):
        raw = payloads.raw(i)
        sec, nsec = struct.unpack_from(">iI", raw, 4)
        expected_t.append(sec * 10**9 + nsec if sec or nsec else 1_000 + 10 * i)
    np.testing.assert_array_equal(columns.time_ns, expected_t)
    np.testing.assert_array_equal(columns.range, [np.float32(b["range"]) for _, b in built])
    np.testing.assert_array_equal(columns.max_range, np.full(N, np.float32(3.0), np.float64))


def test_an_unsupported_encapsulation_is_left_to_rosbags():
    raw, _ = _range(False, 1)
    bad = b"\x00\x02" + raw[2:]  # PL_CDR: not read in bulk
    assert layout.measure(bad, RANGE, 2) is None
    assert ranges_fast(_payloads(RANGE, [bad, bad])) is None


def _changed(kind: str):
    """JointState payloads whose layout changes half way (one kind of change)."""
    raws = []
    for i in range(N):
        late = i >= N // 2
        names = ("base_left", "base_right")
        frame = "base"
        if late and kind == "reordered":
            names = ("base_right", "base_left")
        if late and kind == "extra joint":
            names = ("arm", "base_left", "base_right")
        if late and kind == "frame":
            frame = "base_link"
        raws.append(_joint_state(False, i, names, frame)[0])
    return raws


@pytest.mark.parametrize("kind", ["reordered", "extra joint", "frame"])
def test_a_joint_layout_changing_mid_log_goes_message_by_message(kind):
    payloads = _payloads(JOINT_STATE, _changed(kind))
    assert joints_fast(payloads, "base_left", "base_right") is None
    halves = [
        _payloads(JOINT_STATE, [payloads.raw(i) for i in r], logs=payloads.log_ns[list(r)])
        for r in (range(N // 2), range(N // 2, N))
    ]
    first = joints_fast(halves[0], "base_left", "base_right")
    second = joints_fast(halves[1], "base_left", "base_right", first.index)
    whole = joints_slow(deserialized(payloads), "base_left", "base_right", "w")
    for name in ("time_ns", "position", "velocity"):
        stacked = np.concatenate([getattr(first, name), getattr(second, name)])
        assert_same(stacked, getattr(whole, name), name)
    assert first.skipped + second.skipped == whole.skipped
    assert second.index == whole.index


def test_a_longer_scan_or_another_frame_mid_log_goes_message_by_message():
    raws = [_scan(False, i, beams=5 if i < 6 else 7)[0] for i in range(N)]
    payloads = _payloads(LASER_SCAN, raws)
    assert scans_fast(payloads) is None
    slow = scans_slow(deserialized(payloads), "w")
    np.testing.assert_array_equal(slow.beams, [5] * 6 + [7] * 6)
    raws = [_range(False, i, "front" if i < 6 else "front_2")[0] for i in range(N)]
    assert ranges_fast(_payloads(RANGE, raws)) is None


def test_a_non_standard_definition_never_takes_the_bulk_path():
    raws = [_range(False, i)[0] for i in range(N)]
    assert ranges_fast(_payloads(RANGE, raws, standard=False)) is None
    assert ranges_fast(_payloads(RANGE, raws, standard=True)) is not None


def _custom_definition(ros: int) -> MessageDefinition:
    from tests.formats.test_bag_definitions import _custom

    _, text, digest = _custom(ros)
    return MessageDefinition(JOINT_STATE, "ros1msg" if ros == 1 else "ros2msg", text, digest)


@pytest.mark.parametrize("ros", [1, 2])
def test_decoders_tell_a_standard_definition_from_a_bags_own(ros):
    from pathlib import Path

    decoders = Decoders(Path("x"), ros)
    store = typestore(ros)
    text, digest = store.generate_msgdef(JOINT_STATE, ros_version=ros)
    standard = MessageDefinition(
        JOINT_STATE,
        "ros1msg" if ros == 1 else "ros2msg",
        text,
        digest if ros == 1 else store.hash_rihs01(JOINT_STATE),
    )
    assert decoders.is_standard("/a", standard)
    assert decoders.is_standard("/a", MessageDefinition(JOINT_STATE))  # none: the standard
    assert not decoders.is_standard("/b", _custom_definition(ros))


@pytest.mark.parametrize("kind", ["ros1", "ros2-sqlite", "ros2-mcap", "mcap-ros2msg"])
def test_a_bag_with_its_own_definition_is_read_message_by_message(tmp_path, monkeypatch, kind):
    from tests.formats import test_bag_definitions as defs
    from tests.formats.conftest import expected_ticks

    if kind == "ros1":
        path = defs._write_ros1(tmp_path / "custom.bag")
    elif kind == "mcap-ros2msg":
        path = defs._write_mcap(tmp_path / "custom.mcap", "ros2msg")
    else:
        plugin = "SQLITE3" if kind == "ros2-sqlite" else "MCAP"
        path = defs._write_ros2(tmp_path / "custom", plugin)
    seen: list[tuple[str, bool]] = []
    original = layout.records

    def spying(payloads, paths):
        seen.append((payloads.msgtype, payloads.standard))
        return original(payloads, paths)

    monkeypatch.setattr(layout, "records", spying)
    for module in ("decode_joints", "decode_range"):
        monkeypatch.setattr(f"formats.{module}.records", spying)
    np.testing.assert_array_equal(read_log_unchecked(path).ticks, expected_ticks())
    assert (JOINT_STATE, False) in seen
    assert (JOINT_STATE, True) not in seen
    assert (RANGE, True) in seen


def _write_changing(path, ts):
    """The conftest run as a ROS 2 bag whose JointState names swap order half way."""
    from rosbags.rosbag2 import Writer

    events = messages(ts)
    joints = [e for e in events if e[0] == "/wheels"]
    half = joints[len(joints) // 2][2]
    with Writer(path, version=9) as writer:
        cons = {}
        for topic, msgtype, t, msg in events:
            if topic == "/wheels" and t >= half:
                msg = replace(msg, name=msg.name[::-1], position=msg.position[::-1].copy())
            if topic not in cons:
                cons[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(cons[topic], t, ts.serialize_cdr(msg, msgtype))
    return path


def test_a_full_import_of_a_changing_layout_equals_the_per_message_reference(
    tmp_path, monkeypatch
):
    from tests.formats.conftest import expected_ticks

    path = _write_changing(tmp_path / "changing", typestore(2))
    run = read_log(path)
    np.testing.assert_array_equal(run.ticks, expected_ticks())
    with monkeypatch.context() as patch, warnings.catch_warnings():
        patch.setattr(layout, "measure", lambda *_: None)
        reference = read_log(path)
    assert_same(run, reference)


def test_a_damaged_payload_sends_its_topic_message_by_message():
    raws = [_joint_state(False, i)[0] for i in range(N)]
    raws[4] = raws[4][:-9]  # cut short: rosbags refuses it, the bulk path must not read it
    payloads = _payloads(JOINT_STATE, raws)
    assert joints_fast(payloads, "base_left", "base_right") is None
    store = typestore(2)
    from rosbags.serde import SerdeError

    with pytest.raises(SerdeError):
        store.deserialize_cdr(raws[4], JOINT_STATE)

"""Helpers of the columnar-decoding tests: a log's payloads per topic, the fast and the
per-message decoders of each family, and exact comparisons of columns and runs."""

from __future__ import annotations

import dataclasses
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from formats.decode_imu import imus_fast, imus_slow
from formats.decode_joints import joints_fast, joints_slow
from formats.decode_range import ranges_fast, ranges_slow
from formats.decode_scan import scans_fast, scans_slow
from formats.decode_twist import poses_fast, poses_slow, twists_fast, twists_slow
from formats.limits import DEFAULT_LIMITS, Damage
from formats.msgdefs import Decoders, is_service_event, typestore
from formats.payloads import Payloads, payloads_of
from formats.ros_values import Frames
from formats.topic_map import (
    IMU,
    JOINT_STATE,
    LASER_SCAN,
    ODOMETRY,
    POSE_STAMPED,
    RANGE,
    TWIST,
    TWIST_STAMPED,
    normalize_type,
)

HOT = (JOINT_STATE, RANGE, TWIST, TWIST_STAMPED, ODOMETRY, POSE_STAMPED, IMU, LASER_SCAN)


def _raw_topics(path: Path):
    """``{topic: (msgtype, ros, [definitions], [(log_ns, raw)])}`` read by our own readers."""
    out: dict = {}
    with ExitStack() as stack:
        if path.suffix == ".bag":
            from formats.ros1_scan import Ros1Bag

            stream = stack.enter_context(path.open("rb"))
            reader = Ros1Bag(path, stream, DEFAULT_LIMITS, Damage(path, False))
            ros = 1
        elif path.suffix == ".mcap" and path.is_file() and _bare_mcap(path):
            from formats.mcap_scan import McapFile

            stream = stack.enter_context(path.open("rb"))
            log = McapFile(path, stream, DEFAULT_LIMITS, Damage(path, False))
            for cid, channel in log.channels.items():
                if channel.encoding != "cdr":
                    continue
                entry = out.setdefault(channel.topic, (normalize_type(channel.schema), 2, [], []))
                entry[2].append(channel.definition)
                entry[3].extend((t, bytes(d)) for _, t, d in log.messages({cid}))
            return out
        else:
            from formats.ros2_bag import open_ros2_bag

            reader = stack.enter_context(open_ros2_bag(path, strict=False, limits=None))
            ros = 2
        for con in reader.connections:
            if is_service_event(con.topic, con.msgtype):
                continue
            entry = out.setdefault(con.topic, (normalize_type(con.msgtype), ros, [], []))
            entry[2].append(con.definition)
            entry[3].extend((t, bytes(d)) for _, t, d in reader.messages(connections=[con]))
    for entry in out.values():
        if len(entry[2]) > 1:
            entry[3].sort(key=lambda e: e[0])  # several connections of one topic, in log order
    return out


def _bare_mcap(path: Path) -> bool:
    return not (path.parent / "metadata.yaml").exists()


def topic_payloads(path: Path, types=HOT):
    """``[(payloads, decoded)]`` of every topic of a hot type: ``decoded`` the messages as
    rosbags' deserializer gives them, ``(log_ns, message)``."""
    decoders: dict[int, Decoders] = {1: Decoders(path, 1), 2: Decoders(path, 2)}
    found = []
    for topic, (msgtype, ros, definitions, items) in sorted(_raw_topics(path).items()):
        if msgtype not in types or not items:
            continue
        standard = all(decoders[ros].is_standard(topic, d) for d in definitions)
        payloads = payloads_of(
            topic, msgtype, [r for _, r in items], [t for t, _ in items], ros, standard=standard
        )
        found.append((payloads, deserialized(payloads)))
    return found


def deserialized(payloads: Payloads):
    """Every payload decoded by rosbags with the standard definition: ``(log_ns, message)``."""
    store = typestore(payloads.ros)
    decode = store.deserialize_ros1 if payloads.ros == 1 else store.deserialize_cdr
    return [
        (int(payloads.log_ns[i]), decode(payloads.raw(i), payloads.msgtype))
        for i in range(len(payloads))
    ]


def wheel_joints(decoded) -> tuple[str, str]:
    names = list(decoded[0][1].name)
    lefts = [n for n in names if "left" in n.lower()]
    rights = [n for n in names if "right" in n.lower()]
    if lefts and rights:
        return lefts[0], rights[0]
    return names[0], names[-1]


def both_paths(payloads: Payloads, decoded):
    """``[(name, fast columns or None, per-message columns)]`` for the payloads' type."""
    t = payloads.msgtype
    if t == JOINT_STATE:
        left, right = wheel_joints(decoded)
        return [
            (
                "joints",
                joints_fast(payloads, left, right),
                joints_slow(decoded, left, right, "w"),
            )
        ]
    if t == RANGE:
        return [("range", ranges_fast(payloads), ranges_slow(decoded, "w"))]
    if t in (TWIST, TWIST_STAMPED):
        return [("twist", twists_fast(payloads), twists_slow(decoded, "w", odometry=False))]
    if t == ODOMETRY:
        return [
            ("twist", twists_fast(payloads), twists_slow(decoded, "w", odometry=True)),
            ("pose", poses_fast(payloads), poses_slow(decoded, "w", odometry=True)),
        ]
    if t == POSE_STAMPED:
        return [("pose", poses_fast(payloads), poses_slow(decoded, "w", odometry=False))]
    if t == IMU:
        return [("imu", imus_fast(payloads), imus_slow(decoded, "w"))]
    if t == LASER_SCAN:
        return [("scan", scans_fast(payloads), scans_slow(decoded, "w"))]
    raise AssertionError(t)


def assert_same(a, b, where: str = "") -> None:
    """Exactly equal columns or runs: arrays element by element (NaN where NaN), same dtype."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype, f"{where}: {a.dtype} != {b.dtype}"
        assert a.shape == b.shape, f"{where}: {a.shape} != {b.shape}"
        np.testing.assert_array_equal(a, b, err_msg=where)
        return
    if isinstance(a, Frames) and isinstance(b, Frames):
        assert a.names == b.names, where
        np.testing.assert_array_equal(a.index, b.index, err_msg=where)
        return
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), f"{where}: {type(a)} != {type(b)}"
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
        return
    if isinstance(a, tuple | list) and isinstance(b, tuple | list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
        return
    assert a == b, f"{where}: {a!r} != {b!r}"

"""The readers on the bags real recorders wrote (``../shared/realbags``; fail when missing).

Expected counts come from the realbags README (read there with the mcap library or sqlite)
and, for the split sqlite bag, from sqlite itself here; the talker's texts from rosbag2's
talker ("Hello, world! <n>").
"""

from __future__ import annotations

import math
import sqlite3
import warnings
from collections import Counter
from pathlib import Path

import pytest
from typer.testing import CliRunner

from calib.cli.main import app
from formats.errors import NoWheelSourceError
from formats.inspect import inspect_log
from formats.msgdefs import Decoders
from formats.registry import read_log
from formats.ros2_bag import open_ros2_bag
from tests.realbags import realbag

TALKER = {"/topic": 10, "/rosout": 10, "/parameter_events": 0}
HUSKY = {
    "/husky_velocity_controller/odom": 3952,
    "/imu/data": 11865,
    "/fix": 989,
}
JACKAL = {"/jackal_velocity_controller/odom": 3060, "/imu/data": 3061}
SERVICE_BAG = "rosbag2-mcap-bag_with_topics_and_service_events"
SERVICE_TOPICS = {"/test_service1/_service_event", "/test_service2/_service_event"}
ALL = [
    "rosbag2-sqlite3-talker",
    "rosbag2-mcap-talker",
    "rosbag2-sqlite3-wbag",
    "rosbag2-mcap-reindex_test_bags-multiple_files",
    SERVICE_BAG,
    "robot_localization-husky-test1.bag",
    "robot_localization-jackal-test2.bag",
]


def _counts(bag: Path) -> dict[str, int]:
    with open_ros2_bag(bag) as opened:
        listed = {c.topic: c.msgcount for c in opened.connections}
        read = Counter(c.topic for c, _, _ in opened.messages())
    assert {t: n for t, n in listed.items() if n} == dict(read)
    return listed


@pytest.mark.parametrize("name", ["rosbag2-sqlite3-talker", "rosbag2-mcap-talker"])
def test_talker_bags_hold_10_plus_10_messages_decoded_with_their_definitions(name):
    bag = realbag(name)
    assert _counts(bag) == TALKER
    decoders = Decoders(bag, 2)
    texts, logs = [], []
    with warnings.catch_warnings(record=True) as caught, open_ros2_bag(bag) as opened:
        warnings.simplefilter("always")
        for con, _, raw in opened.messages():
            message = decoders.decoder(con.topic, con.definition)(raw)
            (texts if con.topic == "/topic" else logs).append(message)
    assert [m.data for m in texts] == [f"Hello, world! {i}" for i in range(10)]
    assert [m.msg for m in logs] == [f"Publishing: 'Hello, world! {i}'" for i in range(10)]
    # The sqlite bag's message_definitions are rosbag2's test placeholders ("uint8 level" for
    # rcl_interfaces/Log): they do not fit the bytes, the standard definition does.
    expected = (
        [f"{bag}: topic /rosout: the bag's definition of rcl_interfaces/msg/Log does not fit"]
        if "sqlite3" in name
        else []
    )
    assert [str(w.message)[: len(e)] for w, e in zip(caught, expected, strict=True)] == expected
    inspection = inspect_log(bag)
    assert {t.name: t.count for t in inspection.topics} == TALKER
    assert inspection.error == ""


def test_split_sqlite_bag_holds_6074_messages_counted_by_sqlite_itself():
    bag = realbag("rosbag2-sqlite3-wbag")
    independent: Counter[str] = Counter()
    for db in sorted(bag.glob("*.db3")):
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as con:
            for topic, n in con.execute(
                "SELECT topics.name, COUNT(*) FROM messages JOIN topics "
                "ON messages.topic_id = topics.id GROUP BY topics.name"
            ):
                independent[topic] += n
        con.close()
    assert sum(independent.values()) == 6074
    assert len(independent) == 8
    assert _counts(bag) == dict(independent)
    inspection = inspect_log(bag)
    assert {t.name: t.count for t in inspection.topics} == dict(independent)
    # its messages span less than a millisecond: no rate rather than 4e8 Hz
    assert all(math.isnan(t.rate_hz) for t in inspection.topics)


def test_reindex_folder_without_metadata_holds_3177_messages():
    bag = realbag("rosbag2-mcap-reindex_test_bags-multiple_files")
    assert not (bag / "metadata.yaml").exists()
    assert _counts(bag) == {"/chatter": 3177}


def test_service_event_topics_are_listed_as_ignored_and_never_decoded():
    bag = realbag(SERVICE_BAG)
    listed = _counts(bag)
    assert {t: listed[t] for t in ("/test_topic1", "/test_topic2")} == {
        "/test_topic1": 1,
        "/test_topic2": 1,
    }
    inspection = inspect_log(bag)
    ignored = {t.name for t in inspection.topics if t.ignored}
    assert ignored == SERVICE_TOPICS
    assert inspection.error == ""
    assert all(any(t in n and "ignored" in n for n in inspection.notes) for t in SERVICE_TOPICS)
    with pytest.raises(NoWheelSourceError) as caught:
        read_log(bag)
    assert not any(t in str(caught.value) for t in SERVICE_TOPICS)  # never offered to mapping


@pytest.mark.parametrize(
    ("name", "counts"),
    [
        ("robot_localization-husky-test1.bag", HUSKY),
        ("robot_localization-jackal-test2.bag", JACKAL),
    ],
)
def test_ros1_bags_hold_their_readme_counts(name, counts):
    inspection = inspect_log(realbag(name))
    assert {t.name: t.count for t in inspection.topics} == counts


WHEEL_ODOMETRY = {
    "robot_localization-husky-test1.bag": "/husky_velocity_controller/odom",
    "robot_localization-jackal-test2.bag": "/jackal_velocity_controller/odom",
}
"""The bags whose wheels are rebuilt from their diff_drive_controller's odometry."""


@pytest.mark.parametrize("name", ALL)
def test_every_real_bag_inspects_without_error_and_names_its_wheel_source(name):
    bag = realbag(name)
    inspection = inspect_log(bag)
    assert inspection.error == ""
    assert not any("CRC" in w for w in inspection.warnings)
    result = CliRunner().invoke(app, ["inspect", str(bag)])
    assert result.exit_code == 0, result.output
    assert "4e+08" not in result.stdout
    if name in WHEEL_ODOMETRY:
        # No JointState, but the controller's odometry: the wheels are rebuilt from it.
        assert inspection.wheel_source == WHEEL_ODOMETRY[name]
        assert not any(n.startswith("no wheel source") for n in inspection.notes)
        assert f"wheels: {WHEEL_ODOMETRY[name]}" in result.stdout
        return
    assert inspection.wheel_source is None
    assert any(n.startswith("no wheel source: ") for n in inspection.notes)
    assert "no wheel source: " in result.stdout


def test_every_bag_in_the_folder_is_covered():
    listed = sorted(p.name for p in realbag().iterdir() if p.is_dir() or p.suffix == ".bag")
    assert listed == sorted(ALL)


def test_a_missing_realbags_folder_fails_the_test_rather_than_skipping(monkeypatch, tmp_path):
    import tests.realbags as where

    monkeypatch.setattr(where, "REALBAGS", tmp_path / "absent")
    with pytest.raises(
        pytest.fail.Exception, match=r"absent/x\.bag is missing: .*rather than skip"
    ):
        where.realbag("x.bag")

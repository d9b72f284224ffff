"""Columnar decoding: the bulk path gives exactly the per-message path's columns.

On the sample logs, on logs written by our writers in all four binary containers and on
real recorders' bags; and full imports equal the per-message reference import (the bulk
path switched off) column by column.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import pytest

from formats import layout
from formats.registry import read_log, write_log
from formats.robot import Robot, load_robot
from tests.formats.decode_helpers import assert_same, both_paths, topic_payloads
from tests.realbags import realbag

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
SAMPLE_LOGS = [
    "wall_taped.bag",
    "wall_taped.mcap",
    "wall_taped_ros2",
    "legs_pose.bag",
    "legs_imu.mcap",
    "wall_laser.mcap",
]


def _check_topics(path: Path, *, all_fast: bool) -> set[str]:
    """Compare both paths on every hot topic of ``path``; the families seen."""
    seen = set()
    found = topic_payloads(path)
    assert found, path
    for payloads, decoded in found:
        for name, fast, slow in both_paths(payloads, decoded):
            if all_fast:
                assert fast is not None, f"{path.name} {payloads.topic}: no bulk path"
            if fast is not None:
                assert_same(fast, slow, f"{path.name} {payloads.topic} {name}")
                seen.add(name)
    return seen


@pytest.mark.parametrize("name", SAMPLE_LOGS)
def test_bulk_equals_per_message_on_the_sample_logs(name):
    _check_topics(SAMPLES / name, all_fast=True)


def test_the_sample_logs_cover_every_family():
    seen = set()
    for name in SAMPLE_LOGS:
        seen |= _check_topics(SAMPLES / name, all_fast=True)
    assert seen == {"joints", "range", "twist", "pose", "imu", "scan"}


@pytest.mark.parametrize("fmt", ["ros1", "ros2-sqlite", "ros2-mcap", "mcap"])
@pytest.mark.parametrize("name", ["wall_laser.mcap", "legs_imu.mcap"])
def test_bulk_equals_per_message_on_our_writers_logs(tmp_path, fmt, name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = read_log(SAMPLES / name, load_robot(SAMPLES / "robot.yaml"))
    out = tmp_path / ("log.bag" if fmt == "ros1" else "log.mcap" if fmt == "mcap" else "log")
    write_log(out, run, load_robot(SAMPLES / "robot.yaml"), fmt)
    _check_topics(out, all_fast=True)


@pytest.mark.parametrize(
    "name", ["robot_localization-husky-test1.bag", "robot_localization-jackal-test2.bag"]
)
def test_bulk_equals_per_message_on_real_bags(name):
    seen = _check_topics(realbag(name), all_fast=True)
    assert {"twist", "pose", "imu"} <= seen


def _reference(monkeypatch, path: Path, robot: Robot | None):
    """The import with the bulk path switched off (every topic decoded message by message)."""
    with monkeypatch.context() as patch:
        patch.setattr(layout, "measure", lambda *_: None)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            run = read_log(path, robot)
    return run, [str(w.message) for w in caught]


@pytest.mark.parametrize(
    ("name", "heading"),
    [
        *((n, None) for n in SAMPLE_LOGS),
        ("wall_laser.mcap", "/scan"),
        ("legs_pose.bag", "/mocap/pose"),
        ("wall_taped.bag", "/ground_truth/pose"),
    ],
)
def test_full_imports_equal_the_per_message_reference(monkeypatch, name, heading):
    robot = load_robot(SAMPLES / "robot.yaml")
    if heading is not None:
        robot = replace(robot, heading=replace(robot.heading, topic=heading))
    reference, reference_warnings = _reference(monkeypatch, SAMPLES / name, robot)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = read_log(SAMPLES / name, robot)
    assert_same(run, reference, name)
    assert [str(w.message) for w in caught] == reference_warnings


@pytest.mark.parametrize(
    "name", ["robot_localization-husky-test1.bag", "robot_localization-jackal-test2.bag"]
)
def test_real_bag_imports_equal_the_per_message_reference(monkeypatch, name):
    path = realbag(name)
    robot = Robot()
    reference, reference_warnings = _reference(monkeypatch, path, robot)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = read_log(path, robot)
    assert_same(run, reference, name)
    assert [str(w.message) for w in caught] == reference_warnings

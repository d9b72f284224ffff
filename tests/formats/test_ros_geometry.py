"""Geometry from diff_drive_controller parameter files (ROS 2 and ROS 1 layouts)."""

from __future__ import annotations

from pathlib import Path

import pytest

from formats.errors import RobotFileError
from formats.ros_geometry import load_controller_geometry

DATA = Path(__file__).parent / "data"

# TurtleBot 3 Burger: wheel_separation 0.160 m, wheel_radius 0.033 m (ROBOTIS).
TB3_ROS2 = """
controller_manager:
  ros__parameters:
    update_rate: 100
    diff_drive_controller:
      type: diff_drive_controller/DiffDriveController
diff_drive_controller:
  ros__parameters:
    left_wheel_names: ["wheel_left_joint"]
    right_wheel_names: ["wheel_right_joint"]
    wheel_separation: 0.160
    wheel_radius: 0.033
    wheel_separation_multiplier: 1.0
    left_wheel_radius_multiplier: 1.0
    right_wheel_radius_multiplier: 1.0
    linear.x.max_velocity: 0.22
"""

# Husky (ROS 1, Clearpath's control.yaml): separation and radius come from the URDF.
HUSKY_ROS1 = """
husky_joint_publisher:
  type: "joint_state_controller/JointStateController"
  publish_rate: 50
husky_velocity_controller:
  type: "diff_drive_controller/DiffDriveController"
  left_wheel: ['front_left_wheel', 'rear_left_wheel']
  right_wheel: ['front_right_wheel', 'rear_right_wheel']
  publish_rate: 50
  wheel_separation_multiplier: 1.875
  wheel_radius_multiplier: 1.0
  linear:
    x:
      has_velocity_limits: true
      max_velocity: 1.0
"""


def _write(tmp_path: Path, text: str, name: str = "controllers.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_ros2_layout_gives_every_key(tmp_path):
    g = load_controller_geometry(_write(tmp_path, TB3_ROS2))
    assert (g.controller, g.ros) == ("diff_drive_controller", 2)
    assert (g.wheel_separation, g.wheel_radius) == (0.160, 0.033)
    assert (g.separation_multiplier, g.left_multiplier, g.right_multiplier) == (1.0, 1.0, 1.0)
    assert (g.left_wheels, g.right_wheels) == (("wheel_left_joint",), ("wheel_right_joint",))


def test_the_export_fixture_is_read_too():
    g = load_controller_geometry(DATA / "diffbot_controllers.yaml")
    assert (g.controller, g.wheel_separation, g.wheel_radius) == (
        "diffbot_base_controller",
        0.10,
        0.015,
    )


@pytest.mark.parametrize(
    ("text", "name"),
    [
        ("/**:\n  ros__parameters:\n    wheel_separation: 0.16\n    wheel_radius: 0.033\n", "/**"),
        (
            (
                "/robot1/diff_cont:\n  ros__parameters:\n    wheel_separation: 0.16\n"
                "    wheel_radius: 0.033\n"
            ),
            "/robot1/diff_cont",
        ),
        (
            (
                "robot1:\n  diff_cont:\n    ros__parameters:\n      wheel_separation: 0.16\n"
                "      wheel_radius: 0.033\n"
            ),
            "robot1/diff_cont",
        ),
    ],
    ids=["wildcard", "namespaced-key", "nested-namespace"],
)
def test_ros2_wildcard_and_namespaced_nodes(tmp_path, text, name):
    g = load_controller_geometry(_write(tmp_path, text))
    assert (g.controller, g.ros, g.wheel_separation, g.wheel_radius) == (name, 2, 0.16, 0.033)


def test_ros1_layout_without_radius_is_found_by_its_type(tmp_path):
    g = load_controller_geometry(_write(tmp_path, HUSKY_ROS1))
    assert (g.controller, g.ros) == ("husky_velocity_controller", 1)
    assert g.wheel_separation is None  # from the URDF
    assert g.wheel_radius is None
    assert g.separation_multiplier == 1.875
    assert (g.left_multiplier, g.right_multiplier) == (1.0, 1.0)  # wheel_radius_multiplier
    assert g.left_wheels == ("front_left_wheel", "rear_left_wheel")


def test_ros1_flat_layout_and_single_wheel_names(tmp_path):
    text = "left_wheel: wheel_l\nright_wheel: wheel_r\nwheel_separation: 0.5\nwheel_radius: 0.1\n"
    g = load_controller_geometry(_write(tmp_path, text))
    assert (g.controller, g.ros, g.left_wheels, g.right_wheels) == (
        "",
        1,
        ("wheel_l",),
        ("wheel_r",),
    )
    assert (g.wheel_separation, g.wheel_radius) == (0.5, 0.1)


def test_two_candidate_nodes_must_be_named(tmp_path):
    text = TB3_ROS2 + "other_controller:\n  ros__parameters:\n    wheel_radius: 0.05\n"
    path = _write(tmp_path, text)
    with pytest.raises(
        RobotFileError, match=r"2 controller nodes with wheel_radius.*--controller"
    ):
        load_controller_geometry(path)
    assert load_controller_geometry(path, "other_controller").wheel_radius == 0.05
    with pytest.raises(RobotFileError, match="no controller nodes named 'missing'"):
        load_controller_geometry(path, "missing")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("a: 1\n", "no diff_drive_controller parameters"),
        ("- 1\n", "expected a mapping"),
        ("c:\n  ros__parameters:\n    wheel_radius: abc\n", "wheel_radius is 'abc', not a finite"),
        ("c:\n  ros__parameters:\n    wheel_radius: -0.1\n", "not a finite positive"),
        ("c:\n  ros__parameters:\n    wheel_radius: .nan\n", "not a finite positive"),
        ("c:\n  ros__parameters:\n    wheel_radius: true\n", "not a finite positive"),
        (
            "c:\n  ros__parameters:\n    wheel_radius: 0.1\n    left_wheel_names: [1]\n",
            "not a joint name",
        ),
        (
            (
                "c:\n  ros__parameters:\n    wheel_radius: 0.1\n    left_wheel_names: [a, b]\n"
                "    right_wheel_names: [c]\n"
            ),
            "2 left but 1 right",
        ),
        ("c: [unclosed\n", "invalid YAML"),
    ],
)
def test_hostile_files_are_refused_naming_the_file(tmp_path, text, match):
    path = _write(tmp_path, text)
    with pytest.raises(RobotFileError, match=match) as err:
        load_controller_geometry(path)
    assert str(path) in str(err.value)


def test_unreadable_file(tmp_path):
    with pytest.raises(RobotFileError, match="cannot read controller file"):
        load_controller_geometry(tmp_path / "missing.yaml")

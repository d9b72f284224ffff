"""``calib.robot_config.resolve``: robot file > controller YAML > URDF > defaults, per key.

A TurtleBot 3 Burger (ROBOTIS: wheel_separation 0.160 m, wheel_radius 0.033 m) and a
Husky-like robot (Clearpath: wheel_separation 0.555 m, multiplier 1.875, wheel radius
0.1651 m) are described three ways each; all give the same geometry.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from calib.robot_config import (
    DEFAULTS_WARNING,
    GEOMETRY_KEYS,
    ROS_COUNTS_PER_REV,
    RobotOptions,
    resolve,
)
from formats.errors import RobotFileError
from formats.robot import Robot
from tests.formats.test_ros_geometry import HUSKY_ROS1, TB3_ROS2
from tests.formats.test_urdf import TB3, husky_urdf

GEOMETRY = (
    "wheelbase",
    "wheel_diameter",
    "wheel_separation_multiplier",
    "encoder_counts_per_rev",
)


def _geometry(robot: Robot) -> tuple:
    g = robot.recorded_gains
    return (
        *(getattr(robot, k) for k in GEOMETRY),
        g.c_left,
        g.c_right,
        robot.wheels.left_joint,
        robot.wheels.right_joint,
    )


def _files(tmp_path: Path, **texts: str) -> dict[str, Path]:
    out = {}
    for name, text in texts.items():
        out[name] = tmp_path / name.replace("_", ".")
        out[name].write_text(text)
    return out


LOG = Path("nowhere") / "run.bag"  # no robot file beside it


@pytest.mark.parametrize("use", ["yaml", "urdf"])
def test_turtlebot3_yaml_or_urdf_equals_the_robot_file(tmp_path, use):
    f = _files(
        tmp_path,
        tb3_yaml=TB3_ROS2,
        tb3_urdf=TB3,
        robot_yaml=(
            "wheel_separation: 0.160\nwheel_radius: 0.033\nencoder_counts_per_rev: 1048576\n"
            "wheels: {left_joint: wheel_left_joint, right_joint: wheel_right_joint}\n"
        ),
    )
    by_file = resolve(LOG, RobotOptions(robot_file=f["robot_yaml"]))
    options = (
        RobotOptions(controller_yaml=f["tb3_yaml"])
        if use == "yaml"
        else RobotOptions(urdf=f["tb3_urdf"])
    )
    by_ros = resolve(LOG, options)
    assert _geometry(by_ros.robot) == pytest.approx(_geometry(by_file.robot))
    assert by_ros.robot.wheelbase == pytest.approx(0.160)
    assert by_ros.robot.wheel_diameter == pytest.approx(0.066)
    assert by_ros.robot.encoder_counts_per_rev == ROS_COUNTS_PER_REV
    assert by_file.geometry_source == "robot-file"
    assert by_ros.geometry_source == ("controller-yaml" if use == "yaml" else "urdf")
    assert by_ros.warnings == by_file.warnings == ()


def test_husky_ros1_yaml_plus_urdf_equals_the_robot_file(tmp_path):
    f = _files(
        tmp_path,
        husky_yaml=HUSKY_ROS1,
        husky_urdf=husky_urdf(),
        robot_yaml=(
            "wheel_separation: 0.555\nwheel_separation_multiplier: 1.875\nwheel_radius: 0.1651\n"
            "encoder_counts_per_rev: 1048576\n"
            "left_wheel_names: [front_left_wheel, rear_left_wheel]\n"
            "right_wheel_names: [front_right_wheel, rear_right_wheel]\n"
        ),
    )
    by_file = resolve(LOG, RobotOptions(robot_file=f["robot_yaml"]))
    by_ros = resolve(LOG, RobotOptions(controller_yaml=f["husky_yaml"], urdf=f["husky_urdf"]))
    assert _geometry(by_ros.robot) == pytest.approx(_geometry(by_file.robot))
    assert by_ros.robot.wheelbase == pytest.approx(0.555 * 1.875)  # effective track
    assert by_ros.robot.wheel_separation == pytest.approx(0.555)
    # The separation and radius came from the URDF, the multiplier and joints from the YAML.
    keys = by_ros.key_sources
    assert keys["wheelbase"] == keys["wheel_diameter"] == "urdf"
    assert keys["wheel_separation_multiplier"] == keys["left_joint"] == "controller-yaml"
    assert by_ros.geometry_source == "urdf"  # the best source of wheelbase / diameter
    assert [k for k, _ in by_ros.geometry_keys] == list(GEOMETRY_KEYS)


def test_the_robot_file_wins_only_for_the_keys_it_sets(tmp_path):
    f = _files(
        tmp_path,
        tb3_yaml=TB3_ROS2,
        robot_yaml="wheel_radius: 0.035\nheading: {topic: /imu}\n",
    )
    resolved = resolve(
        LOG, RobotOptions(robot_file=f["robot_yaml"], controller_yaml=f["tb3_yaml"])
    )
    assert resolved.robot.wheel_diameter == pytest.approx(0.070)  # robot file
    assert resolved.robot.wheelbase == pytest.approx(0.160)  # controller YAML
    assert resolved.robot.heading.topic == "/imu"
    assert resolved.key_sources["wheel_diameter"] == "robot-file"
    assert resolved.key_sources["wheelbase"] == "controller-yaml"
    assert resolved.geometry_source == "robot-file"
    # the robot file's counts per revolution are the default here (it does not set them),
    # so the controller YAML's virtual resolution applies
    assert resolved.robot.encoder_counts_per_rev == ROS_COUNTS_PER_REV


def test_a_robot_file_separation_takes_the_controller_multiplier(tmp_path):
    f = _files(tmp_path, husky_yaml=HUSKY_ROS1, robot_yaml="wheel_separation: 0.555\n")
    both = RobotOptions(robot_file=f["robot_yaml"], controller_yaml=f["husky_yaml"])
    assert resolve(LOG, both).robot.wheelbase == pytest.approx(0.555 * 1.875)
    # a robot file's `wheelbase` is already the effective one: not multiplied again
    f["robot_yaml"].write_text("wheelbase: 1.04\n")
    resolved = resolve(LOG, both)
    assert resolved.robot.wheelbase == 1.04
    assert resolved.robot.wheel_separation_multiplier == 1.875


def test_command_line_topics_win_over_every_file(tmp_path):
    f = _files(tmp_path, robot_yaml="heading: {topic: /imu}\nwheelbase: 0.4\n")
    resolved = resolve(
        LOG, RobotOptions(robot_file=f["robot_yaml"], topics=(("heading", "/scan"),))
    )
    assert resolved.robot.heading.topic == "/scan"


def test_defaults_warning_exactly_when_no_geometry_was_given(tmp_path):
    f = _files(
        tmp_path,
        topics_yaml="heading: {topic: /imu}\n",
        half_yaml="wheelbase: 0.4\n",
        tb3_yaml=TB3_ROS2,
    )
    nothing = resolve(LOG, RobotOptions())
    assert (nothing.geometry_source, nothing.warnings) == ("defaults", (DEFAULTS_WARNING,))
    assert nothing.robot == Robot()
    assert set(nothing.key_sources.values()) == {"defaults"}
    no_geometry = resolve(LOG, RobotOptions(robot_file=f["topics_yaml"]))
    assert no_geometry.warnings == (DEFAULTS_WARNING,)  # a robot file, but no geometry in it
    assert no_geometry.path == f["topics_yaml"]
    half = resolve(LOG, RobotOptions(robot_file=f["half_yaml"]))
    assert half.geometry_source == "robot-file"
    assert DEFAULTS_WARNING not in half.warnings
    assert len(half.warnings) == 1
    assert "no wheel_diameter given" in half.warnings[0]
    for options in (
        RobotOptions(controller_yaml=f["tb3_yaml"]),
        RobotOptions(robot_file=f["half_yaml"], controller_yaml=f["tb3_yaml"]),
    ):
        assert resolve(LOG, options).warnings == ()


def test_a_robot_file_beside_the_log_is_found(tmp_path):
    log = tmp_path / "run.bag"
    (tmp_path / "run.robot.yaml").write_text("wheel_radius: 0.05\nwheel_separation: 0.3\n")
    resolved = resolve(log, RobotOptions())
    assert resolved.path == tmp_path / "run.robot.yaml"
    assert (resolved.robot.wheelbase, resolved.robot.wheel_diameter) == (0.3, 0.1)


def test_the_controller_node_may_be_named(tmp_path):
    text = TB3_ROS2 + "other:\n  ros__parameters:\n    wheel_radius: 0.05\n"
    f = _files(tmp_path, two_yaml=text)
    with pytest.raises(RobotFileError, match="2 controller nodes"):
        resolve(LOG, RobotOptions(controller_yaml=f["two_yaml"]))
    named = resolve(LOG, RobotOptions(controller_yaml=f["two_yaml"], controller="other"))
    assert named.robot.wheel_diameter == pytest.approx(0.1)


def test_the_controller_joint_names_pick_the_urdf_wheels(tmp_path):
    yaml = HUSKY_ROS1.replace("['front_left_wheel', 'rear_left_wheel']", "['front_left_wheel']")
    yaml = yaml.replace("['front_right_wheel', 'rear_right_wheel']", "['rear_right_wheel']")
    f = _files(tmp_path, h_yaml=yaml, h_urdf=husky_urdf(radius_rear=0.1651))
    resolved = resolve(LOG, RobotOptions(controller_yaml=f["h_yaml"], urdf=f["h_urdf"]))
    assert (resolved.robot.wheels.left_joint, resolved.robot.wheels.right_joint) == (
        "front_left_wheel",
        "rear_right_wheel",
    )
    assert resolved.robot.wheelbase == pytest.approx(0.555 * 1.875)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("wheel_radius: 0.1\nwheel_diameter: 0.2\n", "both wheel_radius and wheel_diameter"),
        ("wheel_separation: 0.5\nwheelbase: 0.5\n", "both wheel_separation and wheelbase"),
        (
            "left_wheel_radius_multiplier: 1.0\nrecorded_gains: {c_left: 1.0}\n",
            "both left_wheel_radius_multiplier and recorded_gains.c_left",
        ),
        ("left_wheel_names: [a]\nwheels: {left_joint: b}\n", "both left_wheel_names"),
        ("wheel_radius: abc\n", "wheel_radius: expected a number"),
        ("wheel_separation: -1\n", "wheel_separation: must be positive"),
        ("wheel_separation: 1\nwheel_separation_multiplier: x\n", "expected a number"),
        ("left_wheel_names: []\n", "expected a joint name"),
    ],
)
def test_hostile_robot_files(tmp_path, text, match):
    f = _files(tmp_path, robot_yaml=text)
    with pytest.raises(RobotFileError, match=match) as err:
        resolve(LOG, RobotOptions(robot_file=f["robot_yaml"]))
    assert str(f["robot_yaml"]) in str(err.value)


def test_hostile_ros_files_name_the_file(tmp_path):
    f = _files(tmp_path, bad_urdf=TB3.replace("continuous", "fixed"), bad_yaml="a: 1\n")
    with pytest.raises(RobotFileError, match="no left wheel joint") as err:
        resolve(LOG, RobotOptions(urdf=f["bad_urdf"]))
    assert str(f["bad_urdf"]) in str(err.value)
    with pytest.raises(RobotFileError, match="no diff_drive_controller parameters"):
        resolve(LOG, RobotOptions(controller_yaml=f["bad_yaml"]))


def test_a_csv_log_keeps_real_encoder_counts_under_a_controller_yaml(tmp_path):
    # A CSV log's ticks are the encoders' own counts: the virtual resolution a controller
    # YAML gives ROS wheel angles must not be used for them (it would scale the travel).
    import shutil

    from calib.robot_config import ROS_COUNTS_PER_REV, RobotOptions, resolve
    from formats.robot import Robot

    log = Path(shutil.copy(Path("sample_logs/wall_taped.csv"), tmp_path / "run.csv"))
    controllers = tmp_path / "c.yaml"
    controllers.write_text(
        "diff_drive_controller:\n  ros__parameters:\n    wheel_separation: 0.52\n"
        "    wheel_radius: 0.076\n"
    )
    done = resolve(log, RobotOptions(controller_yaml=controllers))
    assert done.robot.encoder_counts_per_rev == Robot().encoder_counts_per_rev
    assert done.key_sources["encoder_counts_per_rev"] == "defaults"
    assert any("CSV log of encoder counts" in w for w in done.warnings)
    # A ROS log keeps the virtual resolution (its wheels are radians).
    bag = tmp_path / "run.mcap"
    bag.write_bytes(Path("sample_logs/wall_laser.mcap").read_bytes())
    ros = resolve(bag, RobotOptions(controller_yaml=controllers))
    assert ros.robot.encoder_counts_per_rev == ROS_COUNTS_PER_REV
    # String paths are accepted, as in the README's example.
    assert resolve(str(log), RobotOptions(controller_yaml=str(controllers))).robot == done.robot


def test_controller_without_its_yaml_is_refused_by_resolve(tmp_path):
    from calib.robot_config import HeadingTopicError, RobotOptions, resolve

    with pytest.raises(HeadingTopicError, match="--controller-yaml"):
        resolve(tmp_path / "run.csv", RobotOptions(controller="diff_drive_controller"))

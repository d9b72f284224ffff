"""Wheel separation and radius from URDF files written by hand."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from formats.errors import RobotFileError
from formats.urdf import load_urdf_geometry, parse_urdf_geometry

# TurtleBot 3 Burger (ROBOTIS turtlebot3_burger.urdf): wheels at y = +-0.08 m on base_link,
# which hangs 0.010 m above base_footprint; wheel cylinders of radius 0.033 m.
TB3 = """<?xml version="1.0" ?>
<robot name="turtlebot3_burger">
  <link name="base_footprint"/>
  <joint name="base_joint" type="fixed">
    <parent link="base_footprint"/>
    <child link="base_link"/>
    <origin xyz="0.0 0.0 0.010" rpy="0 0 0"/>
  </joint>
  <link name="base_link">
    <collision><geometry><box size="0.140 0.140 0.143"/></geometry></collision>
  </link>
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left_link"/>
    <origin xyz="0.0 0.08 0.023" rpy="-1.57 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="wheel_left_link">
    <visual><geometry><mesh filename="package://x/left_tire.stl"/></geometry></visual>
    <collision><geometry><cylinder length="0.018" radius="0.033"/></geometry></collision>
  </link>
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right_link"/>
    <origin xyz="0.0 -0.080 0.023" rpy="-1.57 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="wheel_right_link">
    <collision><geometry><cylinder length="0.018" radius="0.033"/></geometry></collision>
  </link>
  <joint name="caster_back_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_back_link"/>
    <origin xyz="-0.081 0 -0.004" rpy="-1.57 0 0"/>
  </joint>
  <link name="caster_back_link"/>
</robot>
"""


def husky_urdf(chassis_yaw: float = 0.0, radius_rear: float = 0.1651) -> str:
    """A Husky-like URDF: four wheels on a chassis link below base_link (fixed joints).

    Track 0.555 m (Clearpath's wheel_separation), wheel radius 0.1651 m (visual only).
    The chassis may be yawed on base_link by ``chassis_yaw`` (rad).
    """
    wheels = []
    for side, y in (("left", 0.2775), ("right", -0.2775)):
        for end, x, r in (("front", 0.256, 0.1651), ("rear", -0.256, radius_rear)):
            wheels.append(f"""
  <joint name="{end}_{side}_wheel" type="continuous">
    <parent link="chassis_link"/>
    <child link="{end}_{side}_wheel_link"/>
    <origin xyz="{x} {y} 0.03282" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="{end}_{side}_wheel_link">
    <visual><geometry><cylinder length="0.1143" radius="{r}"/></geometry></visual>
  </link>""")
    return f"""<robot name="husky">
  <link name="base_link"/>
  <joint name="chassis_joint" type="fixed">
    <parent link="base_link"/>
    <child link="chassis_link"/>
    <origin xyz="0.1 0 0.2" rpy="0 0 {chassis_yaw}"/>
  </joint>
  <link name="chassis_link"/>{"".join(wheels)}
</robot>
"""


def test_turtlebot3_separation_and_radius():
    g = parse_urdf_geometry(TB3, Path("tb3.urdf"))
    assert g.base_link == "base_footprint"  # followed base_joint up from base_link
    assert (g.left_joints, g.right_joints) == (("wheel_left_joint",), ("wheel_right_joint",))
    assert g.wheel_separation == pytest.approx(0.160, abs=1e-12)
    assert g.wheel_radius == 0.033


def test_husky_wheels_on_an_intermediate_link_and_visual_radius():
    g = parse_urdf_geometry(husky_urdf(), Path("husky.urdf"))
    assert g.base_link == "base_link"
    assert set(g.left_joints) == {"front_left_wheel", "rear_left_wheel"}
    assert g.wheel_separation == pytest.approx(0.555, abs=1e-12)
    assert g.wheel_radius == 0.1651


def test_a_yawed_chassis_is_rotated_into_the_base_frame():
    # Chassis yawed by 90 degrees: its x axis is base y. Wheels at chassis (+-0.256, +-0.2775)
    # land at base y = chassis x (front 0.256, rear -0.256): lateral separation zero for
    # front/rear pairs, so name the front wheels left and the rear ones right: 0.512 m.
    text = husky_urdf(chassis_yaw=math.pi / 2)
    g = parse_urdf_geometry(
        text, Path("h.urdf"), ("front_left_wheel", "front_right_wheel"), ("rear_left_wheel",)
    )
    assert g.wheel_separation == pytest.approx(0.512, abs=1e-9)


def test_given_joint_names_win_over_detection():
    g = parse_urdf_geometry(
        husky_urdf(), Path("h.urdf"), ("front_left_wheel",), ("front_right_wheel",)
    )
    assert (g.left_joints, g.right_joints) == (("front_left_wheel",), ("front_right_wheel",))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (TB3.replace('type="continuous"', 'type="fixed"'), "no left wheel joint"),
        (TB3.replace('radius="0.033"', 'radius="abc"', 1), "is not a number"),
        (TB3.replace('radius="0.033"', 'radius="-1"', 1), "not positive"),
        (TB3.replace('<cylinder length="0.018" radius="0.033"/>', '<box size="1 1 1"/>', 1), "no cylinder or sphere"),
        (husky_urdf(radius_rear=0.15), "different radii"),
        (TB3.replace('xyz="0.0 0.08 0.023"', 'xyz="0.0 -0.3 0.023"'), "not left of the right"),
        (TB3.replace('xyz="0.0 0.08 0.023"', 'xyz="0.0 zero 0.023"'), "not three numbers"),
        (TB3.replace('name="base_joint" type="fixed"', 'name="base_joint" type="revolute"'), "depends on that joint"),
        ("<robot><link name='a'/>", "not valid XML"),
        ("<sdf version='1.6'/>", "not a URDF"),
        (
            ('<robot xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:property name="r" '
            'value="1"/></robot>'),
            "xacro",
        ),
        (
            ('<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 '
            '"&lol;&lol;&lol;&lol;">]><robot name="&lol2;"/>'),
            "DOCTYPE or entities",
        ),
        ('<robot><!ENTITY x SYSTEM "file:///etc/passwd"></robot>', "DOCTYPE or entities"),
    ],
    ids=[
        "no-wheel-joints", "radius-text", "radius-negative", "no-cylinder", "different-radii",
        "left-right-swapped", "origin-text", "movable-base-chain", "broken-xml", "not-urdf",
        "xacro", "entity-bomb", "external-entity",
    ],
)  # fmt: skip
def test_hostile_urdfs_are_refused(text, match):
    with pytest.raises(RobotFileError, match=match) as err:
        parse_urdf_geometry(text, Path("robot.urdf"))
    assert "robot.urdf" in str(err.value)


def test_missing_given_joint_names_the_joints(tmp_path):
    path = tmp_path / "tb3.urdf"
    path.write_text(TB3)
    with pytest.raises(RobotFileError, match=r"no joint 'left_wheel'.*wheel_left_joint"):
        load_urdf_geometry(path, ("left_wheel",), ("wheel_right_joint",))
    with pytest.raises(RobotFileError, match="cannot read URDF"):
        load_urdf_geometry(tmp_path / "missing.urdf")

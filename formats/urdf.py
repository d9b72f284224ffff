"""Wheel separation and radius from a URDF (an XML parser, never regular expressions).

- Wheel joints: the names given (from the controller YAML or the robot file's
  ``wheels.left_joint`` / ``right_joint``), else every ``continuous`` joint whose name
  contains ``wheel`` and ``left`` (or ``right``).
- Separation: the lateral (y, REP-103) distance between the mean origin of the left wheel
  joints and that of the right ones, in the base frame: a wheel joint on an intermediate link
  is moved to the base through the chain of ``fixed`` joints above it (``origin`` xyz and
  rpy composed); the chain stops at the root link or at a ``floating`` / ``planar`` joint.
  A ``revolute``, ``continuous`` or ``prismatic`` joint in that chain is an error (the wheel
  position would depend on a joint angle).
- Radius: each wheel link's ``cylinder`` (or ``sphere``) radius, collision geometry first,
  else visual; every wheel must have the same radius (within 0.1 %).

A file with a DOCTYPE or entity declarations is refused (entity expansion is an XML bomb
vector, and a URDF has no use for it); a xacro file must be expanded first (``xacro``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from formats.errors import RobotFileError

__all__ = ["UrdfGeometry", "load_urdf_geometry", "parse_urdf_geometry"]

_RADIUS_TOLERANCE = 1e-3
_XACRO = "{http://www.ros.org/wiki/xacro}"
_POSED = ("floating", "planar")
_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")


@dataclass(frozen=True)
class UrdfGeometry:
    """Wheel geometry of a URDF.

    Attributes:
        path: The URDF file.
        base_link: The link the wheel positions are expressed in.
        left_joints: The left wheel joints used.
        right_joints: The right wheel joints used.
        wheel_separation: Lateral distance between the left and right wheel joints (m).
        wheel_radius: The wheels' radius (m).
    """

    path: Path
    base_link: str
    left_joints: tuple[str, ...]
    right_joints: tuple[str, ...]
    wheel_separation: float
    wheel_radius: float


@dataclass(frozen=True)
class _Joint:
    name: str
    kind: str
    parent: str
    child: str
    rotation: npt.NDArray[np.float64]
    offset: npt.NDArray[np.float64]


def _floats(text: str | None, where: str, path: Path) -> npt.NDArray[np.float64]:
    if text is None:
        return np.zeros(3)
    try:
        values = [float(v) for v in text.split()]
    except ValueError as err:
        raise RobotFileError(f"{path}: {where}: not three numbers: {text!r}") from err
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise RobotFileError(f"{path}: {where}: not three finite numbers: {text!r}")
    return np.array(values)


def _rotation(rpy: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """URDF fixed-axis roll, pitch, yaw (rad): ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _joints(root: ET.Element, path: Path) -> dict[str, _Joint]:
    joints: dict[str, _Joint] = {}
    for element in root.findall("joint"):
        name, kind = element.get("name"), element.get("type")
        parent, child = element.find("parent"), element.find("child")
        if not name or kind not in _JOINT_TYPES or parent is None or child is None:
            raise RobotFileError(
                f"{path}: joint {name or '(unnamed)'}: needs a name, a type "
                f"({', '.join(_JOINT_TYPES)}), a parent and a child link"
            )
        origin = element.find("origin")
        xyz = _floats(origin.get("xyz") if origin is not None else None, f"joint {name}", path)
        rpy = _floats(origin.get("rpy") if origin is not None else None, f"joint {name}", path)
        joints[name] = _Joint(
            name, kind, parent.get("link") or "", child.get("link") or "", _rotation(rpy), xyz
        )
    return joints


def _in_base(joint: _Joint, by_child: dict[str, _Joint], path: Path) -> tuple[str, float]:
    """The link the fixed chain above ``joint`` ends at, and the joint's y there (m)."""
    position, link, seen = joint.offset, joint.parent, {joint.name}
    while link in by_child:
        above = by_child[link]
        if above.kind in _POSED:
            break
        if above.kind != "fixed":
            raise RobotFileError(
                f"{path}: wheel joint {joint.name} hangs off link {link}, attached by "
                f"{above.kind} joint {above.name}: its position depends on that joint"
            )
        if above.name in seen:
            raise RobotFileError(f"{path}: the joints above {joint.name} form a loop")
        seen.add(above.name)
        position = above.rotation @ position + above.offset
        link = above.parent
    return link, float(position[1])


def _radius(root: ET.Element, link_name: str, joint: str, path: Path) -> float:
    links = [e for e in root.findall("link") if e.get("name") == link_name]
    if len(links) != 1:
        raise RobotFileError(f"{path}: wheel joint {joint}: no link {link_name!r}")
    for part in ("collision", "visual"):
        for element in links[0].findall(part):
            shape = element.find("geometry/cylinder")
            if shape is None:
                shape = element.find("geometry/sphere")
            if shape is None:
                continue
            try:
                radius = float(shape.get("radius", "nan"))
            except ValueError as err:
                raise RobotFileError(
                    f"{path}: link {link_name}: radius {shape.get('radius')!r} is not a number"
                ) from err
            if not (math.isfinite(radius) and radius > 0):
                raise RobotFileError(f"{path}: link {link_name}: radius {radius!r} not positive")
            return radius
    raise RobotFileError(
        f"{path}: wheel link {link_name} has no cylinder or sphere geometry (collision or "
        "visual): give the wheel radius in the controller YAML or the robot file"
    )


def _wheels(
    joints: dict[str, _Joint], given: tuple[str, ...], side: str, path: Path
) -> tuple[str, ...]:
    if given:
        missing = [n for n in given if n not in joints]
        if missing:
            raise RobotFileError(
                f"{path}: no joint {', '.join(map(repr, missing))} (the {side} wheel joints "
                f"given); joints: {', '.join(joints) or 'none'}"
            )
        return given
    found = tuple(
        name
        for name, j in joints.items()
        if j.kind == "continuous" and side in name.lower() and "wheel" in name.lower()
    )
    if not found:
        raise RobotFileError(
            f"{path}: no {side} wheel joint (a continuous joint whose name contains 'wheel' "
            f"and '{side}'); joints: {', '.join(joints) or 'none'}; give the joint names "
            "(robot file wheels.left_joint/right_joint or the controller YAML)"
        )
    return found


def parse_urdf_geometry(
    text: str,
    path: Path,
    left: tuple[str, ...] = (),
    right: tuple[str, ...] = (),
) -> UrdfGeometry:
    """The wheel geometry of URDF text (see the module docstring).

    Args:
        text: The URDF.
        path: The file, as named in messages.
        left: Left wheel joint names; empty: detected.
        right: Right wheel joint names; empty: detected.

    Raises:
        RobotFileError: Not a URDF (or a xacro, or with a DOCTYPE or entities), missing or
            ambiguous wheel joints, wheels without a radius or of different radii, or the
            left wheels not left of the right ones; the message names the file.
    """
    if "<!DOCTYPE" in text.upper() or "<!ENTITY" in text.upper():
        raise RobotFileError(f"{path}: a URDF with a DOCTYPE or entities is refused")
    try:
        # DOCTYPE and entity declarations are refused above, so no expansion can happen.
        root = ET.fromstring(text)  # noqa: S314
    except ET.ParseError as err:
        raise RobotFileError(f"{path}: not valid XML ({err})") from err
    if root.tag != "robot":
        raise RobotFileError(f"{path}: not a URDF (root element <{root.tag}>, not <robot>)")
    if any(e.tag.startswith(_XACRO) for e in root.iter()):
        raise RobotFileError(f"{path}: a xacro file; expand it first (xacro FILE > robot.urdf)")
    joints = _joints(root, path)
    by_child = {j.child: j for j in joints.values()}
    sides = {
        side: _wheels(joints, names, side, path)
        for side, names in (("left", left), ("right", right))
    }
    if set(sides["left"]) & set(sides["right"]):
        raise RobotFileError(f"{path}: a joint is both a left and a right wheel")
    bases, lateral, radii = set(), {}, {}
    for side, names in sides.items():
        ys = []
        for name in names:
            base, y = _in_base(joints[name], by_child, path)
            bases.add(base)
            ys.append(y)
            radii[name] = _radius(root, joints[name].child, name, path)
        lateral[side] = float(np.mean(ys))
    if len(bases) != 1:
        raise RobotFileError(
            f"{path}: the wheel joints hang off different base links ({', '.join(sorted(bases))})"
        )
    separation = lateral["left"] - lateral["right"]
    if not separation > 0:
        raise RobotFileError(
            f"{path}: the left wheel joints ({', '.join(sides['left'])}, y = "
            f"{lateral['left']:.4g} m) are not left of the right ones (y = "
            f"{lateral['right']:.4g} m) in {bases.pop()}"
        )
    radius = float(np.mean(list(radii.values())))
    if any(abs(r / radius - 1.0) > _RADIUS_TOLERANCE for r in radii.values()):
        listing = ", ".join(f"{n} {r:g} m" for n, r in radii.items())
        raise RobotFileError(f"{path}: the wheels have different radii ({listing})")
    return UrdfGeometry(path, bases.pop(), sides["left"], sides["right"], separation, radius)


def load_urdf_geometry(
    path: Path, left: tuple[str, ...] = (), right: tuple[str, ...] = ()
) -> UrdfGeometry:
    """Read the wheel geometry of a URDF file (see :func:`parse_urdf_geometry`).

    Raises:
        RobotFileError: Unreadable file, or as :func:`parse_urdf_geometry`.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise RobotFileError(f"{path}: cannot read URDF ({err})") from err
    return parse_urdf_geometry(text, path, left, right)

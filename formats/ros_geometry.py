"""Robot geometry from a ``diff_drive_controller`` parameters YAML (ROS 2 or ROS 1).

Layouts read:

- ROS 2: ``NAME: {ros__parameters: {...}}``, also under a ``/**:`` wildcard or a namespaced
  key (``/robot1/NAME:`` or ``robot1: {NAME: {ros__parameters: ...}}``).
- ROS 1: ``NAME: {...}`` (at any depth: ``robot1: {NAME: {...}}``) or flat (the parameters
  at the top level).

The controller node is found as ``calib export`` finds it (:mod:`formats.controller_file`):
the one node whose parameters hold ``wheel_radius``; when none does (a ROS 1 controller takes
its separation and radius from the URDF), the one whose ``type`` names
``diff_drive_controller`` or that lists wheel joints. Several candidates, or none, is an error
that names them; a node may be named instead (``controller``, the CLI's ``--controller``).

Keys read (every one optional; a missing one is None and a lower-precedence source or the
defaults fill it): ``wheel_separation`` (m), ``wheel_radius`` (m),
``wheel_separation_multiplier``, ``left_wheel_radius_multiplier``,
``right_wheel_radius_multiplier`` (ROS 1 also ``wheel_radius_multiplier`` for both),
``left_wheel_names`` / ``right_wheel_names`` (ROS 2 lists) and ``left_wheel`` /
``right_wheel`` (ROS 1, a name or a list).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from formats.errors import RobotFileError

__all__ = ["ControllerGeometry", "load_controller_geometry", "parse_controller_geometry"]

_MAX_DEPTH = 6
_WHEEL_KEYS = ("left_wheel_names", "right_wheel_names", "left_wheel", "right_wheel")


@dataclass(frozen=True)
class ControllerGeometry:
    """What a ``diff_drive_controller``'s parameters say about the robot.

    Attributes:
        path: The parameters file.
        controller: The controller node's key in the file (``/``-joined when nested).
        ros: 2 for the ``ros__parameters`` layout, else 1.
        wheel_separation: ``wheel_separation`` (m), or None.
        wheel_radius: ``wheel_radius`` (m), or None.
        separation_multiplier: ``wheel_separation_multiplier``, or None.
        left_multiplier: ``left_wheel_radius_multiplier``, or None.
        right_multiplier: ``right_wheel_radius_multiplier``, or None.
        left_wheels: Left wheel joint names (empty when not given).
        right_wheels: Right wheel joint names (empty when not given).
    """

    path: Path
    controller: str
    ros: int
    wheel_separation: float | None = None
    wheel_radius: float | None = None
    separation_multiplier: float | None = None
    left_multiplier: float | None = None
    right_multiplier: float | None = None
    left_wheels: tuple[str, ...] = ()
    right_wheels: tuple[str, ...] = ()


def _has_ros2(node: Any, depth: int = 0) -> bool:
    if not isinstance(node, dict) or depth > _MAX_DEPTH:
        return False
    return "ros__parameters" in node or any(_has_ros2(v, depth + 1) for v in node.values())


def _nodes(doc: Any, ros2: bool, prefix: str = "", depth: int = 0) -> Iterator[tuple[str, Any]]:
    """``(name, parameters)`` of every node of the file."""
    if not isinstance(doc, dict) or depth > _MAX_DEPTH:
        return
    if not ros2 and depth == 0 and any(k in doc for k in ("wheel_radius", *_WHEEL_KEYS)):
        yield "", doc  # flat ROS 1 layout
    for key, node in doc.items():
        name = f"{prefix}/{key}".lstrip("/") if prefix else str(key)
        if not isinstance(node, dict):
            continue
        if ros2:
            params = node.get("ros__parameters")
            if isinstance(params, dict):
                yield name, params
                continue
        elif any(k in node for k in ("wheel_radius", "type", *_WHEEL_KEYS)):
            yield name, node
        yield from _nodes(node, ros2, name, depth + 1)


def _is_candidate(params: dict[Any, Any], key: str) -> bool:
    if key == "wheel_radius":
        return "wheel_radius" in params
    kind = params.get("type")
    named = isinstance(kind, str) and "diff_drive_controller" in kind
    return named or any(k in params for k in _WHEEL_KEYS)


def _find(doc: Any, controller: str | None, ros2: bool, path: Path) -> tuple[str, Any]:
    nodes = list(_nodes(doc, ros2))
    if controller is not None:
        wanted = controller.strip("/")
        found = [
            (n, p) for n, p in nodes if n.strip("/") == wanted or n.rsplit("/", 1)[-1] == wanted
        ]
        if len(found) != 1:
            listing = ", ".join(n or "(top level)" for n, _ in nodes) or "none"
            raise RobotFileError(
                f"{path}: {'no' if not found else len(found)} controller nodes named "
                f"{controller!r} (nodes: {listing})"
            )
        return found[0]
    for key in ("wheel_radius", "wheels"):
        found = [(n, p) for n, p in nodes if _is_candidate(p, key)]
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            names = ", ".join(n or "(top level)" for n, _ in found)
            raise RobotFileError(
                f"{path}: {len(found)} controller nodes with "
                f"{'wheel_radius' if key == 'wheel_radius' else 'wheel joints'} ({names}); "
                "name one (--controller NAME)"
            )
    raise RobotFileError(
        f"{path}: no diff_drive_controller parameters (no node with wheel_radius, a "
        "diff_drive_controller type or wheel joint names)"
    )


def _positive(params: dict[Any, Any], key: str, path: Path, name: str) -> float | None:
    if key not in params:
        return None
    value = params[key]
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if not (number and math.isfinite(value) and value > 0):
        raise RobotFileError(
            f"{path}: controller {name or '(top level)'}: {key} is {value!r}, not a finite "
            "positive number"
        )
    return float(value)


def _names(
    params: dict[Any, Any], keys: tuple[str, ...], path: Path, name: str
) -> tuple[str, ...]:
    for key in keys:
        if key not in params:
            continue
        value = params[key]
        names = value if isinstance(value, list) else [value]
        if not names or not all(isinstance(n, str) and n.strip() for n in names):
            raise RobotFileError(
                f"{path}: controller {name or '(top level)'}: {key} is {value!r}, not a joint "
                "name or a list of names"
            )
        return tuple(str(n).strip() for n in names)
    return ()


def parse_controller_geometry(
    doc: Any, path: Path, controller: str | None = None
) -> ControllerGeometry:
    """The geometry in parsed controller parameters (see the module docstring).

    Args:
        doc: The parsed YAML document.
        path: The file, as named in messages.
        controller: The controller node's name; None: found as the module docstring says.

    Raises:
        RobotFileError: Not a mapping, no or several controller nodes, or a value that is
            not a finite positive number (or not joint names); the message names the file.
    """
    if not isinstance(doc, dict):
        raise RobotFileError(f"{path}: not a controller parameter file (expected a mapping)")
    ros2 = _has_ros2(doc)
    name, params = _find(doc, controller, ros2, path)
    left = _positive(params, "left_wheel_radius_multiplier", path, name)
    right = _positive(params, "right_wheel_radius_multiplier", path, name)
    both = None if ros2 else _positive(params, "wheel_radius_multiplier", path, name)
    geometry = ControllerGeometry(
        path=path,
        controller=name,
        ros=2 if ros2 else 1,
        wheel_separation=_positive(params, "wheel_separation", path, name),
        wheel_radius=_positive(params, "wheel_radius", path, name),
        separation_multiplier=_positive(params, "wheel_separation_multiplier", path, name),
        left_multiplier=left if left is not None else both,
        right_multiplier=right if right is not None else both,
        left_wheels=_names(params, ("left_wheel_names", "left_wheel"), path, name),
        right_wheels=_names(params, ("right_wheel_names", "right_wheel"), path, name),
    )
    if len(geometry.left_wheels) != len(geometry.right_wheels) and (
        geometry.left_wheels and geometry.right_wheels
    ):
        raise RobotFileError(
            f"{path}: controller {name}: {len(geometry.left_wheels)} left but "
            f"{len(geometry.right_wheels)} right wheel joints"
        )
    return geometry


def load_controller_geometry(path: Path, controller: str | None = None) -> ControllerGeometry:
    """Read a ``diff_drive_controller`` parameters YAML file.

    Args:
        path: The file.
        controller: The controller node's name (None: the one node with ``wheel_radius``).

    Raises:
        RobotFileError: Unreadable file, invalid YAML, or as
            :func:`parse_controller_geometry`.
    """
    from ruamel.yaml import YAML  # noqa: PLC0415 - keep imports light
    from ruamel.yaml.error import YAMLError  # noqa: PLC0415

    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise RobotFileError(f"{path}: cannot read controller file ({err})") from err
    try:
        doc = YAML(typ="safe", pure=True).load(text)
    except YAMLError as err:
        raise RobotFileError(f"{path}: invalid YAML: {str(err).splitlines()[0]}") from err
    return parse_controller_geometry(doc, path, controller)

"""Read a serial kinematic chain from a URDF file (no third-party parser needed).

Only kinematics is read: for each joint on the path from ``base_link`` to
``tip_link``, its type, origin (``xyz``, ``rpy``), axis and limits. Fixed joints are
folded into the origin of the next moving joint (or into the tip offset). Visual,
collision and inertial elements, meshes and ``package://`` paths are ignored, so a
URDF whose meshes are missing still loads.

Conventions (the URDF specification): a joint's origin is the pose of the joint
frame in the parent link's frame, ``T = Trans(xyz) Rz(yaw) Ry(pitch) Rx(roll)``; the
axis is given in the joint frame (default ``1 0 0``); angles in rad, lengths in m.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rtla.errors import ConfigurationError

#: Joint types that move; ``fixed`` joints are folded into their neighbours.
MOVING_TYPES = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class ChainJoint:
    """One moving joint of a serial chain.

    Attributes
    ----------
    name : str
        The URDF joint name.
    kind : str
        ``"revolute"``, ``"continuous"`` or ``"prismatic"``.
    origin : numpy.ndarray
        ``(4, 4)`` pose of the joint frame in the frame of the previous moving joint
        (after its motion), fixed joints in between included.
    axis : numpy.ndarray
        ``(3,)`` unit axis in the joint frame.
    lower, upper : float
        Joint limits (rad or m); ``-inf``/``inf`` for a continuous joint.
    child_link : str
        The link this joint moves (its child in the URDF).
    velocity, effort : float
        The ``<limit>``'s ``velocity`` (rad/s or m/s) and ``effort`` (N m or N)
        bounds; ``inf`` where the URDF gives none (or 0, URDF's "not set").
    """

    name: str
    kind: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    child_link: str = ""
    velocity: float = math.inf
    effort: float = math.inf


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)``, the URDF fixed-axis roll-pitch-yaw, ``(3, 3)``."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _floats(text: str | None, default: tuple[float, ...], what: str) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    try:
        values = np.array([float(part) for part in text.split()], dtype=float)
    except ValueError:
        raise ConfigurationError(f"URDF {what}: expected numbers, got {text!r}") from None
    if values.size != len(default) or not np.all(np.isfinite(values)):
        raise ConfigurationError(f"URDF {what}: expected {len(default)} numbers, got {text!r}")
    return values


def _limit_value(
    limit: ElementTree.Element, attribute: str, path: Path, joint: str, *, signed: bool = False
) -> float:
    """A finite number from a ``<limit>`` attribute (0 when absent, URDF's default)."""
    text = limit.get(attribute, "0")
    try:
        value = float(text)
    except ValueError:
        raise ConfigurationError(
            f"URDF {path.name}: joint {joint!r} limit {attribute}={text!r} is not a number"
        ) from None
    if not math.isfinite(value) or (not signed and value < 0):
        raise ConfigurationError(
            f"URDF {path.name}: joint {joint!r} limit {attribute}={text!r} must be a finite"
            + (" number" if signed else " number >= 0")
        )
    return value


def _origin(joint: ElementTree.Element, name: str) -> np.ndarray:
    element = joint.find("origin")
    xyz = _floats(None if element is None else element.get("xyz"), (0, 0, 0), f"{name} xyz")
    rpy = _floats(None if element is None else element.get("rpy"), (0, 0, 0), f"{name} rpy")
    transform = np.eye(4)
    transform[:3, :3] = rpy_matrix(*rpy)
    transform[:3, 3] = xyz
    return transform


#: Deepest element nesting accepted in a URDF (real ones nest about 5 deep; the
#: readers that serialise it for MuJoCo recurse once per level).
MAX_DEPTH = 64


def _parse(path: Path) -> ElementTree.Element:
    """The root of the URDF XML, refusing invalid XML and absurd nesting."""
    depth = 0
    try:
        events = ElementTree.iterparse(path, events=("start", "end"))
        for event, _ in events:
            depth += 1 if event == "start" else -1
            if depth > MAX_DEPTH:
                raise ConfigurationError(
                    f"URDF file {str(path)!r} nests elements more than {MAX_DEPTH} deep"
                )
        return events.root  # type: ignore[attr-defined]
    except ElementTree.ParseError as error:
        raise ConfigurationError(f"URDF file {str(path)!r} is not valid XML: {error}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigurationError(f"URDF file {str(path)!r} cannot be read: {error}") from None


def read_chain(
    path: str | Path, base_link: str, tip_link: str
) -> tuple[list[ChainJoint], np.ndarray, str]:
    """The moving joints from ``base_link`` to ``tip_link`` and the tip offset.

    Parameters
    ----------
    path
        The URDF file.
    base_link, tip_link
        Link names; the world frame W is ``base_link``'s frame, the end-effector is
        the origin of ``tip_link``.

    Returns
    -------
    joints : list of ChainJoint
        Base first.
    tip : numpy.ndarray
        ``(4, 4)`` pose of ``tip_link`` in the frame of the last moving joint.
    robot_name : str
        The ``name`` attribute of ``<robot>``.

    Raises
    ------
    ConfigurationError
        If the file is missing or not URDF, a link is unknown, no chain joins the two
        links, or a joint on it is of an unsupported type (floating, planar).
    """
    path = Path(path)
    if path.is_dir():
        raise ConfigurationError(f"URDF file {str(path)!r} is a directory")
    if not path.is_file():
        raise ConfigurationError(f"URDF file {str(path)!r} not found")
    root = _parse(path)
    if root.tag != "robot":
        raise ConfigurationError(f"{str(path)!r} is not a URDF file (root <{root.tag}>)")
    links = {link.get("name") for link in root.findall("link")}
    for role, link in (("base", base_link), ("tip", tip_link)):
        if link not in links:
            known = ", ".join(sorted(str(name) for name in links))
            raise ConfigurationError(f"URDF {path.name}: no {role} link {link!r}; links: {known}")
    parent_joint: dict[str, ElementTree.Element] = {}
    for joint in root.findall("joint"):  # direct children only (not <transmission> ones)
        child = joint.find("child")
        if child is not None and child.get("link") is not None:
            link = str(child.get("link"))
            if link in parent_joint:  # a tree: one parent joint per link
                raise ConfigurationError(
                    f"URDF {path.name}: link {link!r} is the child of two joints "
                    f"({parent_joint[link].get('name')!r} and {joint.get('name')!r})"
                )
            parent_joint[link] = joint
    path_joints: list[ElementTree.Element] = []
    visited: set[str] = set()
    link = tip_link
    while link != base_link:
        above = parent_joint.get(link)
        if above is None:
            raise ConfigurationError(
                f"URDF {path.name}: {tip_link!r} is not below {base_link!r} in the kinematic tree"
            )
        if link in visited:
            raise ConfigurationError(
                f"URDF {path.name}: the joints above {tip_link!r} form a cycle through {link!r}"
            )
        visited.add(link)
        path_joints.append(above)
        parent = above.find("parent")
        link = str(parent.get("link")) if parent is not None else ""
    path_joints.reverse()

    joints: list[ChainJoint] = []
    pending = np.eye(4)
    for joint in path_joints:
        name = str(joint.get("name"))
        kind = str(joint.get("type"))
        origin = pending @ _origin(joint, name)
        if kind == "fixed":
            pending = origin
            continue
        if kind not in MOVING_TYPES:
            raise ConfigurationError(
                f"URDF {path.name}: joint {name!r} of type {kind!r} is not supported "
                f"(a serial chain has {', '.join(MOVING_TYPES)} or fixed joints)"
            )
        axis_element = joint.find("axis")
        axis = _floats(
            None if axis_element is None else axis_element.get("xyz"), (1, 0, 0), f"{name} axis"
        )
        norm = float(np.linalg.norm(axis))
        if norm == 0:
            raise ConfigurationError(f"URDF {path.name}: joint {name!r} has a zero axis")
        lower, upper = -math.inf, math.inf
        velocity, effort = math.inf, math.inf
        limit = joint.find("limit")
        if limit is not None:
            velocity = _limit_value(limit, "velocity", path, name) or math.inf
            effort = _limit_value(limit, "effort", path, name) or math.inf
        if kind != "continuous" and limit is not None:
            lower = _limit_value(limit, "lower", path, name, signed=True)
            upper = _limit_value(limit, "upper", path, name, signed=True)
            if lower > upper:
                raise ConfigurationError(
                    f"URDF {path.name}: joint {name!r} has lower limit {lower} > upper {upper}"
                )
            if lower == upper == 0.0:  # no limits given: URDF's default, treat as free
                lower, upper = -math.inf, math.inf
        child = joint.find("child")
        child_link = str(child.get("link")) if child is not None else ""
        joints.append(
            ChainJoint(name, kind, origin, axis / norm, lower, upper, child_link, velocity, effort)
        )
        pending = np.eye(4)
    if not joints:
        raise ConfigurationError(
            f"URDF {path.name}: no moving joint between {base_link!r} and {tip_link!r}"
        )
    return joints, pending, str(root.get("name", path.stem))


__all__ = ["MOVING_TYPES", "ChainJoint", "read_chain", "rpy_matrix"]

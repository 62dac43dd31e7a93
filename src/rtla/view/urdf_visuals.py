"""The visual geometry of a URDF robot, read offline: meshes and primitives per link.

:func:`read_visual_tree` reads every joint of the URDF (origin, axis, parent and child
link) and every link's ``<visual>`` elements (origin, mesh file and scale, or a box,
cylinder or sphere, and a colour). :func:`resolve_mesh_path` turns a ``package://``
(or ``file://``, or relative) mesh path into a file on this machine without any ROS
package index: ``package://PKG/rest`` is looked for below the URDF's folder and each
of its ancestors, as ``PKG/rest`` and as ``rest`` (example-robot-data ships
``package://example-robot-data/robots/...`` below its ``share`` folder). Meshes load
with trimesh (STL, OBJ; COLLADA with pycollada); a visual whose mesh cannot be read
falls back to the link's collision geometry, and a link with neither is skipped.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rtla.arms.urdf import rpy_matrix

#: Grey of a visual without a colour (RGB, 0-255).
DEFAULT_RGB = (200, 200, 205)


@dataclass(frozen=True)
class TreeJoint:
    """One URDF joint: ``kind`` (revolute, continuous, prismatic, fixed, ...), the
    ``(4, 4)`` ``origin`` in the parent link, the unit ``axis``, ``parent`` and
    ``child`` link names."""

    name: str
    kind: str
    origin: np.ndarray
    axis: np.ndarray
    parent: str
    child: str


@dataclass(frozen=True)
class LinkVisual:
    """One ``<visual>`` (or, as a fallback, ``<collision>``) element of a link.

    ``shape`` is ``mesh`` (``path``, ``scale``), ``box`` (``size``), ``cylinder``
    (``radius``, ``length``) or ``sphere`` (``radius``); ``origin`` is its ``(4, 4)``
    pose in the link frame; ``rgb`` its material colour or ``None``.
    """

    link: str
    shape: str
    origin: np.ndarray
    path: Path | None = None
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    size: np.ndarray = field(default_factory=lambda: np.ones(3))
    radius: float = 0.0
    length: float = 0.0
    rgb: tuple[int, int, int] | None = None


def _numbers(text: str | None, default: tuple[float, ...]) -> np.ndarray:
    if not text:
        return np.array(default, dtype=float)
    try:
        values = np.array([float(part) for part in text.split()], dtype=float)
    except ValueError:
        return np.array(default, dtype=float)
    return values if values.size == len(default) else np.array(default, dtype=float)


def _pose(element: ElementTree.Element | None) -> np.ndarray:
    pose = np.eye(4)
    if element is not None:
        pose[:3, :3] = rpy_matrix(*_numbers(element.get("rpy"), (0.0, 0.0, 0.0)))
        pose[:3, 3] = _numbers(element.get("xyz"), (0.0, 0.0, 0.0))
    return pose


def resolve_mesh_path(filename: str, urdf: Path) -> Path | None:
    """The file a URDF mesh ``filename`` names, found offline, or ``None``."""
    if filename.startswith("file://"):
        candidate = Path(filename[len("file://") :])
        return candidate if candidate.is_file() else None
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        package, _, inner = rest.partition("/")
        for folder in [urdf.parent, *urdf.parents]:
            for candidate in (folder / package / inner, folder / inner, folder / rest):
                if candidate.is_file():
                    return candidate
        return None
    candidate = Path(filename)
    if not candidate.is_absolute():
        candidate = urdf.parent / candidate
    return candidate if candidate.is_file() else None


def _materials(root: ElementTree.Element) -> dict[str, tuple[int, int, int]]:
    colours = {}
    for material in root.iter("material"):
        colour = material.find("color")
        name = material.get("name")
        if name and colour is not None:
            rgba = _numbers(colour.get("rgba"), (0.8, 0.8, 0.8, 1.0))
            colours[name] = tuple(round(255 * float(c)) for c in rgba[:3])
    return colours  # type: ignore[return-value]


def _visual(
    link: str,
    element: ElementTree.Element,
    urdf: Path,
    colours: dict[str, tuple[int, int, int]],
) -> LinkVisual | None:
    geometry = element.find("geometry")
    if geometry is None:
        return None
    origin = _pose(element.find("origin"))
    rgb = None
    material = element.find("material")
    if material is not None:
        colour = material.find("color")
        if colour is not None:
            rgba = _numbers(colour.get("rgba"), (0.8, 0.8, 0.8, 1.0))
            rgb = tuple(round(255 * float(c)) for c in rgba[:3])
        else:
            rgb = colours.get(material.get("name", ""))
    mesh = geometry.find("mesh")
    if mesh is not None:
        path = resolve_mesh_path(mesh.get("filename", ""), urdf)
        if path is None:
            return None
        scale = _numbers(mesh.get("scale"), (1.0, 1.0, 1.0))
        return LinkVisual(link, "mesh", origin, path=path, scale=scale, rgb=rgb)  # type: ignore[arg-type]
    box = geometry.find("box")
    if box is not None:
        size = _numbers(box.get("size"), (0.1, 0.1, 0.1))
        return LinkVisual(link, "box", origin, size=size, rgb=rgb)  # type: ignore[arg-type]
    cylinder = geometry.find("cylinder")
    if cylinder is not None:
        radius = float(cylinder.get("radius", "0.05"))
        length = float(cylinder.get("length", "0.1"))
        return LinkVisual(link, "cylinder", origin, radius=radius, length=length, rgb=rgb)  # type: ignore[arg-type]
    sphere = geometry.find("sphere")
    if sphere is not None:
        radius = float(sphere.get("radius", "0.05"))
        return LinkVisual(link, "sphere", origin, radius=radius, rgb=rgb)  # type: ignore[arg-type]
    return None


def read_visual_tree(
    urdf: str | Path,
) -> tuple[list[TreeJoint], dict[str, list[LinkVisual]], dict[str, list[LinkVisual]]]:
    """Every joint of a URDF and, per link, its visuals and its collision geometry
    (the fallback where a link's visual meshes cannot be found or read)."""
    urdf = Path(urdf)
    root = ElementTree.parse(urdf).getroot()
    joints = []
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        axis = _numbers(
            None if joint.find("axis") is None else joint.find("axis").get("xyz"),  # type: ignore[union-attr]
            (1.0, 0.0, 0.0),
        )
        norm = float(np.linalg.norm(axis))
        joints.append(
            TreeJoint(
                str(joint.get("name")),
                str(joint.get("type")),
                _pose(joint.find("origin")),
                axis / norm if norm > 0 else np.array([1.0, 0.0, 0.0]),
                str(parent.get("link")),
                str(child.get("link")),
            )
        )
    colours = _materials(root)
    visuals: dict[str, list[LinkVisual]] = {}
    collisions: dict[str, list[LinkVisual]] = {}
    for link in root.findall("link"):
        name = str(link.get("name"))
        visuals[name] = [
            v for e in link.findall("visual") if (v := _visual(name, e, urdf, colours))
        ]
        collisions[name] = [
            v for e in link.findall("collision") if (v := _visual(name, e, urdf, {}))
        ]
    return joints, visuals, collisions


def load_trimesh(visual: LinkVisual) -> Any | None:
    """The trimesh of a visual (its mesh file, or the primitive), scaled, in the
    visual's own frame; ``None`` when the file cannot be read."""
    import trimesh

    if visual.shape == "box":
        mesh = trimesh.creation.box(extents=visual.size)
    elif visual.shape == "cylinder":
        mesh = trimesh.creation.cylinder(radius=visual.radius, height=visual.length)
    elif visual.shape == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=visual.radius)
    else:
        try:
            mesh = trimesh.load(str(visual.path), force="mesh")
        except Exception:  # a mesh format trimesh cannot read here (e.g. no pycollada)
            return None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            return None
        mesh.apply_scale(visual.scale)
    if visual.rgb is not None or visual.shape != "mesh":
        rgb = visual.rgb or DEFAULT_RGB
        mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=[*rgb, 255])
    return mesh


__all__ = [
    "DEFAULT_RGB",
    "LinkVisual",
    "TreeJoint",
    "load_trimesh",
    "read_visual_tree",
    "resolve_mesh_path",
]

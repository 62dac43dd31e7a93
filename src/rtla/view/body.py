"""What the viewer draws of an arm: rigid parts on frames that move with q.

An :class:`ArmBody` has F frames, frame 0 the world frame W of the arm, and parts
(trimesh meshes) each fixed on one frame at a constant offset; :meth:`ArmBody.frames`
gives the poses of every frame for a batch of configurations ``(..., N) -> (..., F, 4,
4)``, so a whole trajectory is posed in one call and playback only sends F poses per
frame. Two kinds:

* :class:`UrdfBody` -- the URDF's own visual meshes (or primitives), frame ``n + 1``
  the child link of the arm's moving joint ``n``, every other link (fixed joints, the
  gripper's fingers at 0) carried by the nearest moving joint above it;
* :class:`CapsuleBody` -- one capsule per link between consecutive joint positions,
  for planar arms and URDFs without loadable meshes.

:func:`arm_body` picks one for any :class:`rtla.Arm` from its interface alone
(``urdf_source``, ``joint_names``, ``joint_positions``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rtla.arms.base import Arm
from rtla.view.poses import axis_motion, rotation_between
from rtla.view.urdf_visuals import LinkVisual, load_trimesh, read_visual_tree

#: Colours of the capsules, base to tip (RGB, 0-255).
CAPSULE_COLORS = ((38, 84, 166), (70, 130, 200), (110, 170, 225))


@dataclass(frozen=True, eq=False)
class BodyPart:
    """One mesh of the body: fixed on ``frame`` at the ``(4, 4)`` ``offset``."""

    name: str
    frame: int
    offset: np.ndarray
    mesh: Any


class ArmBody(ABC):
    """Rigid parts of an arm on ``n_frames`` frames (frame 0: the world frame W)."""

    kind: str
    n_frames: int
    parts: list[BodyPart]

    @abstractmethod
    def frames(self, q: np.ndarray) -> np.ndarray:
        """Poses of every frame in W, ``(..., N) -> (..., F, 4, 4)``."""

    @property
    def n_faces(self) -> int:
        """Triangles drawn in all (a measure of the scene's weight)."""
        return int(sum(len(part.mesh.faces) for part in self.parts))


@dataclass(frozen=True)
class _Step:
    parent: int
    fixed: np.ndarray
    axis: np.ndarray
    prismatic: bool


class UrdfBody(ArmBody):
    """The URDF's visual meshes, posed by the arm's moving joints.

    Parameters
    ----------
    arm
        An arm read from ``urdf`` (its ``joint_names`` are the URDF's moving joints).
    urdf, base_link
        The URDF file and the link that is the arm's world frame W.
    """

    kind = "meshes"

    def __init__(self, arm: Arm, urdf: str | Path, base_link: str) -> None:
        joints, visuals, collisions = read_visual_tree(urdf)
        names = {name: n for n, name in enumerate(arm.joint_names)}
        below: dict[str, list[Any]] = {}
        for joint in joints:
            below.setdefault(joint.parent, []).append(joint)
        steps: dict[int, _Step] = {}
        # Each link: (frame it rides on, its pose in that frame), breadth first from W.
        placed: dict[str, tuple[int, np.ndarray]] = {base_link: (0, np.eye(4))}
        queue = deque([base_link])
        while queue:
            link = queue.popleft()
            frame, offset = placed[link]
            for joint in below.get(link, []):
                if joint.child in placed:
                    continue
                fixed = offset @ joint.origin
                n = names.get(joint.name)
                if n is not None:
                    steps[n] = _Step(frame, fixed, joint.axis, joint.kind == "prismatic")
                    placed[joint.child] = (n + 1, np.eye(4))
                else:  # fixed, or a joint the arm does not move (held at 0)
                    placed[joint.child] = (frame, fixed)
                queue.append(joint.child)
        missing = sorted(set(range(arm.n_joints)) - set(steps))
        if missing:
            raise ValueError(f"joints {missing} of {arm.spec} are not below {base_link!r}")
        self._steps = [steps[n] for n in range(arm.n_joints)]
        self.n_frames = arm.n_joints + 1
        self.parts = []
        for link, (frame, offset) in placed.items():
            meshes = self._link_meshes(visuals.get(link, [])) or self._link_meshes(
                collisions.get(link, [])
            )
            for i, (visual, mesh) in enumerate(meshes):
                part = BodyPart(f"{link}_{i}", frame, offset @ visual.origin, mesh)
                self.parts.append(part)

    @staticmethod
    def _link_meshes(visuals: list[LinkVisual]) -> list[tuple[LinkVisual, Any]]:
        loaded = [(visual, load_trimesh(visual)) for visual in visuals]
        return [(visual, mesh) for visual, mesh in loaded if mesh is not None]

    def frames(self, q: np.ndarray) -> np.ndarray:
        """Poses of W and of the child link of every moving joint, ``(..., N + 1, 4, 4)``."""
        q = np.asarray(q, dtype=float)
        lead = q.shape[:-1]
        flat = q.reshape(-1, q.shape[-1])
        frames = np.empty((flat.shape[0], self.n_frames, 4, 4))
        frames[:, 0] = np.eye(4)
        for n, step in enumerate(self._steps):
            motion = axis_motion(step.axis, flat[:, n], step.prismatic)
            frames[:, n + 1] = frames[:, step.parent] @ step.fixed @ motion
        return frames.reshape(*lead, self.n_frames, 4, 4)


class CapsuleBody(ArmBody):
    """One capsule per link between consecutive joint positions (and a base block).

    Parameters
    ----------
    arm
        Any arm; planar arms are drawn in the plane z = 0.
    radius
        Capsule radius in m (default: 3 % of the arm's reach, at least 5 mm).
    """

    kind = "capsules"

    def __init__(self, arm: Arm, radius: float | None = None) -> None:
        import trimesh

        self._arm = arm
        self.radius = radius if radius is not None else max(0.005, 0.03 * float(arm.reach))
        points = self._points(arm.default_start()[None])[0]
        lengths = np.linalg.norm(np.diff(points, axis=0), axis=-1)
        self._segments = np.flatnonzero(lengths > 1e-9)
        self.n_frames = 1 + len(self._segments)
        base = trimesh.creation.box(extents=[4 * self.radius, 4 * self.radius, 2 * self.radius])
        base.visual = trimesh.visual.ColorVisuals(base, face_colors=[60, 60, 60, 255])
        self.parts = [BodyPart("base", 0, np.eye(4), base)]
        for rank, s in enumerate(self._segments):
            length = float(lengths[s])
            mesh = trimesh.creation.capsule(height=length, radius=self.radius, count=[12, 12])
            colour = CAPSULE_COLORS[min(rank, len(CAPSULE_COLORS) - 1)]
            mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=[*colour, 255])
            offset = np.eye(4)
            offset[2, 3] = 0.5 * length
            self.parts.append(BodyPart(f"link{rank + 1}", rank + 1, offset, mesh))

    def _points(self, q: np.ndarray) -> np.ndarray:
        """Joint positions in 3-D ``(S, K, 3)``, from the world origin."""
        points = np.asarray(self._arm.joint_positions(q), dtype=float)
        if points.shape[-1] == 2:
            points = np.concatenate([points, np.zeros((*points.shape[:-1], 1))], axis=-1)
        if np.any(points[:, 0] != 0.0):
            points = np.concatenate([np.zeros((points.shape[0], 1, 3)), points], axis=1)
        return points

    def frames(self, q: np.ndarray) -> np.ndarray:
        """W and, per link, a frame at its proximal joint whose z points along it."""
        q = np.asarray(q, dtype=float)
        lead = q.shape[:-1]
        points = self._points(q.reshape(-1, q.shape[-1]))
        start = points[:, self._segments]
        direction = points[:, self._segments + 1] - start
        direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-12)
        frames = np.broadcast_to(np.eye(4), (len(points), self.n_frames, 4, 4)).copy()
        frames[:, 1:, :3, :3] = rotation_between(direction)
        frames[:, 1:, :3, 3] = start
        return frames.reshape(*lead, self.n_frames, 4, 4)


def arm_body(arm: Arm, *, meshes: bool = True) -> ArmBody:
    """The URDF's meshes of ``arm`` where it was read from a URDF whose meshes load
    here (and ``meshes`` is true), else capsules."""
    source = arm.urdf_source
    if meshes and source is not None:
        try:
            body = UrdfBody(arm, source[0], source[1])
        except (OSError, ValueError):
            body = None
        if body is not None and body.parts:
            return body
    return CapsuleBody(arm)


__all__ = ["ArmBody", "BodyPart", "CapsuleBody", "UrdfBody", "arm_body"]

"""The 3-D scene of the viewer on a viser server: the arm, the goal, the workspace.

* :class:`ArmNodes` -- the arm's :class:`~rtla.view.body.ArmBody` as scene nodes: one
  frame node per body frame (``/arm/frame_k``), its meshes as children at their
  constant offsets, so showing a configuration sends F poses;
* :func:`add_goal` -- the goal as a draggable transform gizmo (translations only; in
  the plane for a planar arm) carrying a dot and the convergence sphere of radius R_c;
* :func:`add_workspace` -- the reachable set: the annulus of a planar arm (its outer
  and inner circles), or for a spatial arm the sphere about its first joint that
  bounds its reach;
* :func:`set_path` -- the end-effector path of the current plan as a polyline.

Only this module and :mod:`rtla.view.app` speak viser's API.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rtla.arms.base import Arm
from rtla.view.body import ArmBody
from rtla.view.poses import position_wxyz

GOAL_RGB = (214, 39, 40)
PATH_RGB = (255, 127, 14)
WORKSPACE_RGB = (150, 150, 150)


class ArmNodes:
    """The scene nodes of one drawn arm under ``root`` (e.g. ``/arm``).

    Parameters
    ----------
    server
        The ``viser.ViserServer``.
    body
        What to draw.
    root
        Name of the arm's root node; ``offset`` is its position in the world (a second
        arm can be drawn beside the first).
    """

    def __init__(
        self, server: Any, body: ArmBody, root: str = "/arm", offset: Any = (0.0, 0.0, 0.0)
    ) -> None:
        self.server = server
        self.body = body
        self.root = server.scene.add_frame(
            root, show_axes=False, position=np.asarray(offset, dtype=float)
        )
        self.frames = [
            server.scene.add_frame(f"{root}/frame_{k}", show_axes=False)
            for k in range(body.n_frames)
        ]
        for part in body.parts:
            position, wxyz = position_wxyz(part.offset)
            server.scene.add_mesh_trimesh(
                f"{root}/frame_{part.frame}/{part.name}", part.mesh, position=position, wxyz=wxyz
            )
        #: The configuration shown last, ``(N,)`` (``None`` before the first).
        self.shown_q: np.ndarray | None = None

    def poses(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions ``(..., F, 3)`` and quaternions ``(..., F, 4)`` of every frame for
        configurations ``q`` ``(..., N)`` (a whole trajectory in one call)."""
        return position_wxyz(self.body.frames(np.asarray(q, dtype=float)))

    def show(self, q: np.ndarray, poses: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """Pose every moving frame for the configuration ``q`` ``(N,)`` in one atomic
        update (``poses``: its :meth:`poses`, when computed already)."""
        q = np.asarray(q, dtype=float)
        positions, quaternions = self.poses(q) if poses is None else poses
        with self.server.atomic():
            for k in range(1, len(self.frames)):  # frame 0 is W: it never moves
                self.frames[k].position = positions[k]
                self.frames[k].wxyz = quaternions[k]
        self.shown_q = q.copy()

    def set_visible(self, visible: bool) -> None:
        """Show or hide the whole arm."""
        self.root.visible = visible


def embed(point: Any) -> np.ndarray:
    """A workspace point ``(..., p)`` as a 3-D point (a planar arm's plane is z = 0)."""
    point = np.asarray(point, dtype=float)
    if point.shape[-1] == 3:
        return point
    return np.concatenate([point, np.zeros((*point.shape[:-1], 3 - point.shape[-1]))], axis=-1)


def add_goal(server: Any, arm: Arm, goal: Any, radius: float) -> Any:
    """The goal gizmo at ``goal`` with its dot and R_c sphere; returns its handle."""
    planar = arm.dim == 2
    size = 0.25 * float(arm.reach)
    gizmo = server.scene.add_transform_controls(
        "/goal",
        scale=size,
        disable_rotations=True,
        active_axes=(True, True, not planar),
        depth_test=False,  # drawn over the arm: the goal can always be grabbed
        position=embed(goal),
    )
    dot = max(0.006, 0.015 * float(arm.reach))
    server.scene.add_icosphere("/goal/dot", radius=dot, color=GOAL_RGB)
    server.scene.add_icosphere(
        "/goal/convergence", radius=radius, color=GOAL_RGB, opacity=0.3, subdivisions=3
    )
    return gizmo


def _circle(centre: np.ndarray, radius: float, segments: int = 96) -> np.ndarray:
    angle = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    ring = np.stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)], axis=-1)
    points = centre + radius * ring
    return np.stack([points[:-1], points[1:]], axis=1)


def add_workspace(server: Any, arm: Arm) -> dict[str, float]:
    """Draw the reachable set; returns its centre (``x, y, z``) and radii (m)."""
    start = arm.default_start()
    first = embed(np.asarray(arm.joint_positions(start))[0])
    if arm.dim == 2:
        centre = np.zeros(3)
        outer, inner = float(arm.reach), float(arm.inner_radius)
        rings = [_circle(centre, outer)] + ([_circle(centre, inner)] if inner > 0 else [])
        server.scene.add_line_segments(
            "/workspace/annulus",
            np.concatenate(rings),
            colors=WORKSPACE_RGB,
            thickness=0.004 * outer,
        )
    else:
        centre = first
        outer = float(arm.reach) - float(np.linalg.norm(first))
        inner = 0.0
        server.scene.add_icosphere(
            "/workspace/shell",
            radius=outer,
            color=WORKSPACE_RGB,
            opacity=0.035,
            subdivisions=3,
            position=centre,
            side="double",
        )
        server.scene.add_line_segments(
            "/workspace/equator",
            _circle(centre, outer),
            colors=WORKSPACE_RGB,
            thickness=0.004 * outer,
        )
    server.scene.add_grid(
        "/ground",
        width=2.4 * float(arm.reach),
        height=2.4 * float(arm.reach),
        cell_size=0.1,
        section_size=0.5,
    )
    return {
        "x": float(centre[0]),
        "y": float(centre[1]),
        "z": float(centre[2]),
        "outer": outer,
        "inner": inner,
    }


def set_path(server: Any, name: str, points: Any, rgb: tuple[int, int, int] = PATH_RGB) -> Any:
    """Draw (or replace) the polyline through ``points`` ``(M + 1, p)``."""
    points = embed(points)
    segments = np.stack([points[:-1], points[1:]], axis=1)
    return server.scene.add_line_segments(name, segments, colors=rgb, thickness=0.004)


__all__ = ["ArmNodes", "add_goal", "add_workspace", "embed", "set_path"]

"""``rtla view --babble DIR``: a babbling store and a model's errors, in the viewer.

:class:`BabbleLayer` adds to a :class:`~rtla.view.app.ReachViewer` the solved goals of
the store in ``DIR`` as points coloured by their outcome (green: within R_c; orange to
dark red: the further the final position from the goal), and, when ``DIR`` holds a
model, the model's error map: one-shot predictions for goals spread over the
workspace, coloured from blue (on the goal) to yellow (10 R_c away or more). Clicking
near a point replays it: a stored goal plays its stored reach (from its own start), a
goal of the error map plays the model's prediction. :func:`error_colors` and
:func:`nearest_to_ray` are the plain-data parts (tested without a server).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rtla.sampling import sample_goals
from rtla.store import STORE_NAME, BabbleStore
from rtla.store.records import SolvedTasks
from rtla.view.scene import embed

SUCCESS_RGB = np.array([44, 160, 44])
NEAR_MISS_RGB = np.array([255, 160, 40])
FAR_MISS_RGB = np.array([140, 20, 20])
MAP_LOW_RGB = np.array([40, 60, 200])
MAP_HIGH_RGB = np.array([250, 220, 30])


def outcome_colors(distance: np.ndarray, radius: float) -> np.ndarray:
    """Colours ``(G, 3)`` (uint8) of stored goals: success green; a miss orange at R_c
    to dark red at 10 R_c (log scale)."""
    distance = np.asarray(distance, dtype=float)
    miss = np.clip(np.log10(np.maximum(distance, radius) / radius), 0.0, 1.0)[:, None]
    colors = (1.0 - miss) * NEAR_MISS_RGB + miss * FAR_MISS_RGB
    colors[distance < radius] = SUCCESS_RGB
    return colors.astype(np.uint8)


def error_colors(distance: np.ndarray, radius: float) -> np.ndarray:
    """Colours ``(G, 3)`` (uint8) of an error map: blue at 0.1 R_c or less, yellow at
    10 R_c or more (log scale)."""
    distance = np.asarray(distance, dtype=float)
    level = np.clip((np.log10(np.maximum(distance, 1e-12) / radius) + 1.0) / 2.0, 0.0, 1.0)
    return ((1.0 - level[:, None]) * MAP_LOW_RGB + level[:, None] * MAP_HIGH_RGB).astype(np.uint8)


def nearest_to_ray(points: np.ndarray, origin: Any, direction: Any) -> tuple[int, float]:
    """Index of the point ``(G, 3)`` closest to the ray, and its distance to it (m)."""
    origin = np.asarray(origin, dtype=float)
    direction = np.asarray(direction, dtype=float)
    direction = direction / np.linalg.norm(direction)
    relative = np.asarray(points, dtype=float) - origin
    along = np.maximum(relative @ direction, 0.0)
    gap = np.linalg.norm(relative - along[:, None] * direction, axis=-1)
    index = int(np.argmin(gap))
    return index, float(gap[index])


def read_store(directory: str | Path) -> SolvedTasks:
    """The solved tasks of the babbling store in ``directory``."""
    store = BabbleStore.open(Path(directory) / STORE_NAME)
    try:
        return store.solved_tasks()
    finally:
        store.close()


class BabbleLayer:
    """Stored goals and the model's error map on a viewer's scene.

    Parameters
    ----------
    viewer
        A :class:`~rtla.view.app.ReachViewer` of the store's arm.
    directory
        The ``--out`` directory of ``rtla babble`` (its store, and its model if any).
    n_map
        Goals of the error map.
    seed
        Seed of the error map's goals.
    """

    def __init__(self, viewer: Any, directory: str | Path, n_map: int = 400, seed: int = 0) -> None:
        self.viewer = viewer
        session = viewer.session
        radius = session.radius
        self.solved = read_store(directory)
        self.goals = embed(self.solved.goal)
        size = max(0.004, 0.012 * float(session.arm.reach))
        server = viewer.server
        colours = outcome_colors(self.solved.distance, radius)
        self.points = add_markers(server, "/babble/goals", self.goals, colours, size)
        self.points.on_click(self._on_click_goal)
        self.map_goals = np.zeros((0, 3))
        self.map_error = np.zeros(0)
        if session.model is not None:
            rng = np.random.default_rng(seed)
            goals = sample_goals(session.arm, n_map, rng)
            starts = np.broadcast_to(session.start, (len(goals), session.arm.n_joints))
            task = session.model.task(goals, starts, allow_unreachable=True)
            thetas = session.model.predict(goals, starts)
            self.map_error = np.asarray(task.evaluate(thetas)["distance"])
            self.map_goals = embed(goals)
            self.map = add_markers(
                server,
                "/babble/error_map",
                self.map_goals,
                error_colors(self.map_error, radius),
                0.6 * size,
            )
            self.map.on_click(self._on_click_map)
        success = float(np.mean(self.solved.success)) if len(self.solved) else 0.0
        text = (
            f"**Babbling store**: {len(self.solved)} goals, {100 * success:.1f} % within "
            f"R_c (green; orange to dark red: further off). Click a point to replay it."
        )
        if len(self.map_error):
            text += (
                f"\n\n**Error map** of the model: {len(self.map_error)} goals, median "
                f"{1000 * float(np.median(self.map_error)):.1f} mm, "
                f"{100 * float(np.mean(self.map_error < radius)):.1f} % within R_c "
                "(blue: on the goal; yellow: 10 R_c or more)."
            )
        self.summary = server.gui.add_markdown(text)

    def replay_stored(self, index: int) -> None:
        """Play stored goal ``index``: its stored theta from its stored start."""
        session = self.viewer.session
        task = session.task(self.solved.goal[index], start=self.solved.start[index])
        plan = session.plan(task, self.solved.theta[index], "store", 0.0)
        self.viewer.gizmo.position = embed(plan.goal)
        self.viewer.goal = plan.goal
        self.viewer.show_plan(plan)
        self.viewer.panels.show(plan, session.radius, session.execution(plan))
        self.viewer.panels.say(f"stored goal {index + 1} of {len(self.solved)}")

    def _on_click_goal(self, event: Any) -> None:
        self.replay_stored(clicked(event, self.goals))

    def _on_click_map(self, event: Any) -> None:
        index = clicked(event, self.map_goals)
        self.viewer.move_goal(self.map_goals[index][: self.viewer.session.arm.dim])


def clicked(event: Any, points: np.ndarray) -> int:
    """The marker a click hit: its instance, else the one nearest the click's ray."""
    if event.instance_index is not None:
        return int(event.instance_index)
    return nearest_to_ray(points, event.ray_origin, event.ray_direction)[0]


def add_markers(server: Any, name: str, points: np.ndarray, colors: np.ndarray, size: float) -> Any:
    """Clickable spheres of radius ``size`` at ``points`` ``(G, 3)``, one colour each."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=1, radius=size)
    return server.scene.add_batched_meshes_simple(
        name,
        np.asarray(sphere.vertices, dtype=np.float32),
        np.asarray(sphere.faces, dtype=np.uint32),
        batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (len(points), 1)),
        batched_positions=np.asarray(points, dtype=np.float32),
        batched_colors=np.asarray(colors, dtype=np.uint8),
    )


__all__ = [
    "BabbleLayer",
    "add_markers",
    "clicked",
    "error_colors",
    "nearest_to_ray",
    "outcome_colors",
    "read_store",
]

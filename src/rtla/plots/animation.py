"""The motion of one reach as an animated GIF (``reach.gif`` of ``--out``).

:func:`reach_animation_frames` draws the arm at evenly spaced samples of its motion
(a stick figure: links, joints and end-effector), the end-effector path so far, the goal
and, in the plane, its R_c disc and the reachable disc; a spatial arm is drawn in a
fixed 3-D view. :func:`save_reach_animation` writes those frames as a looping GIF with
Pillow. Every frame is rendered off-screen (Agg), so no display is needed, and the
default size keeps a file well under 2 MB (a README can show it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from rtla import Arm, ReachTask
from rtla.plots.draw import (
    GOAL_COLOR,
    PATH_COLOR,
    draw_goal,
    draw_workspace,
    planar_axes,
    posture_index,
    spatial_axes,
)

#: File name of the animation in an ``--out`` directory.
ANIMATION_FILE = "reach.gif"
#: How long the GIF rests on the final posture before it loops (ms).
HOLD_MS = 1200
#: Arm colour in the animation.
ARM_COLOR = "#1f4e9c"


def _points(arm: Arm, q: np.ndarray) -> np.ndarray:
    """Joint positions ``(M, N + 1 [+ 1], p)``, starting at the world origin."""
    points = np.asarray(arm.joint_positions(q))
    if np.any(points[:, 0] != 0.0):
        origin = np.zeros((points.shape[0], 1, points.shape[-1]))
        points = np.concatenate([origin, points], axis=1)
    return points


def reach_animation_frames(
    arm: Arm,
    q: Any,
    t: Any,
    goal: Any,
    radius: float,
    *,
    title: str = "",
    n_frames: int = 36,
    hold_frames: int = 0,
    size_px: tuple[int, int] = (480, 400),
) -> list[Image.Image]:
    """Frames of the motion ``q`` ``(M + 1, N)`` at times ``t`` ``(M + 1,)``.

    Parameters
    ----------
    arm
        The arm (2-D: drawn in the plane; 3-D: in a fixed perspective view).
    q, t
        The joint trajectory and its times (s).
    goal, radius
        The goal ``(p,)`` and R_c (m).
    title
        A line above the axes (the time of each frame is added).
    n_frames
        Samples of the motion drawn (evenly spaced, first and last included).
    hold_frames
        Copies of the last frame (the GIF rests on the final posture before looping).
    size_px
        Width and height of a frame in pixels.

    Returns
    -------
    list of PIL.Image.Image
        RGB frames, ``n_frames + hold_frames`` of them (fewer if the motion has fewer
        samples).
    """
    q = np.asarray(q, dtype=float)
    t = np.asarray(t, dtype=float)
    goal = np.asarray(goal, dtype=float).reshape(-1)
    points = _points(arm, q)
    tips = points[:, -1]
    dpi = 80
    fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    spatial = arm.dim == 3
    if spatial:
        ax = fig.add_subplot(1, 1, 1, projection="3d")
        spatial_axes(ax, np.vstack([points.reshape(-1, 3), goal[None]]))
        ax.view_init(elev=22.0, azim=-60.0)
        draw_goal(ax, goal, radius, label=False)
    else:
        ax = fig.add_subplot(1, 1, 1)
        draw_workspace(ax, arm)
        draw_goal(ax, goal, radius, label=False)
        extent = 1.08 * float(arm.reach)
        planar_axes(ax, (-extent, -extent), (extent, extent))
    coords = (
        (lambda p: [p[..., i] for i in range(3)]) if spatial else (lambda p: [p[..., 0], p[..., 1]])
    )
    (arm_line,) = ax.plot(
        *coords(points[0]),
        "-o",
        color=ARM_COLOR,
        linewidth=3.0,
        markersize=5,
        markerfacecolor="white",
        markeredgecolor=ARM_COLOR,
        solid_capstyle="round",
        zorder=5,
    )
    (trail,) = ax.plot(*coords(tips[:1]), "--", color=PATH_COLOR, linewidth=1.5, zorder=4)
    ax.plot(*coords(goal[None]), "*", color=GOAL_COLOR, markersize=12, zorder=7)
    heading = fig.suptitle(title, fontsize=9)
    frames: list[Image.Image] = []
    index = posture_index(len(q), n_frames)
    for k in index:
        if spatial:
            arm_line.set_data_3d(*coords(points[k]))
            trail.set_data_3d(*coords(tips[: k + 1]))
        else:
            arm_line.set_data(*coords(points[k]))
            trail.set_data(*coords(tips[: k + 1]))
        distance = float(np.linalg.norm(tips[k] - goal))
        heading.set_text(f"{title}\nt = {t[k]:.2f} s, {1000 * distance:.1f} mm from the goal")
        canvas.draw()
        frames.append(Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy()))
    frames.extend(frames[-1:] * hold_frames)
    return frames


def save_reach_animation(
    path: str | Path,
    task: ReachTask,
    theta: Any,
    *,
    title: str | None = None,
    n_frames: int = 36,
    duration_s: float = 2.4,
) -> Path:
    """Write the motion of ``theta`` on one (not batched) ``task`` as a looping GIF.

    Parameters
    ----------
    path
        The GIF file (its directory is created if missing).
    task
        A single :class:`rtla.ReachTask`.
    theta
        ``(B, N)`` policy parameters.
    title
        The line above the axes (default: the arm spec and the goal).
    n_frames
        Samples of the motion shown.
    duration_s
        Play time of the motion (the final posture is then held :data:`HOLD_MS`).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    if task.task_shape != ():
        raise ValueError(f"save_reach_animation takes one task, got shape {task.task_shape}")
    trajectory = task.trajectory(theta)
    goal = np.asarray(task.goal, dtype=float)
    if title is None:
        title = f"{task.arm.spec}: goal ({', '.join(f'{v:.3g}' for v in goal)}) m"
    frames = reach_animation_frames(
        task.arm, trajectory.q, trajectory.t, goal, task.radius, title=title, n_frames=n_frames
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    palette = [frame.quantize(colors=64, method=Image.Quantize.MEDIANCUT) for frame in frames]
    step_ms = max(20, round(1000 * duration_s / max(1, len(frames))))
    palette[0].save(
        path,
        save_all=True,
        append_images=palette[1:],
        duration=[step_ms] * (len(frames) - 1) + [step_ms + HOLD_MS],  # rest at the end
        loop=0,
        optimize=True,
    )
    return path


__all__ = ["ANIMATION_FILE", "HOLD_MS", "reach_animation_frames", "save_reach_animation"]

"""Rigid transforms for the viewer: batched axis-angle motions and quaternions.

Poses are ``(..., 4, 4)`` homogeneous matrices; viser takes a position and a unit
quaternion ``wxyz`` per scene node, which :func:`position_wxyz` extracts for a whole
batch at once.
"""

from __future__ import annotations

import numpy as np


def axis_motion(axis: np.ndarray, value: np.ndarray, prismatic: bool) -> np.ndarray:
    """The motion of one joint, ``(S,) -> (S, 4, 4)``: a turn by ``value`` rad about
    the unit ``axis`` (Rodrigues), or a slide of ``value`` m along it."""
    value = np.asarray(value, dtype=float).reshape(-1)
    motion = np.broadcast_to(np.eye(4), (value.size, 4, 4)).copy()
    if prismatic:
        motion[:, :3, 3] = value[:, None] * axis
        return motion
    x, y, z = axis
    skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    sine, cosine = np.sin(value)[:, None, None], np.cos(value)[:, None, None]
    motion[:, :3, :3] = np.eye(3) + sine * skew + (1.0 - cosine) * (skew @ skew)
    return motion


def rotation_between(direction: np.ndarray) -> np.ndarray:
    """Rotations ``(..., 3, 3)`` taking +z onto the unit ``direction`` ``(..., 3)``."""
    direction = np.asarray(direction, dtype=float)
    z = np.array([0.0, 0.0, 1.0])
    cross = np.cross(z, direction)
    sine = np.linalg.norm(cross, axis=-1)
    cosine = direction[..., 2]
    safe = np.where(sine > 1e-12, sine, 1.0)
    k = cross / safe[..., None]
    zero = np.zeros_like(sine)
    skew = np.stack(
        [
            np.stack([zero, -k[..., 2], k[..., 1]], axis=-1),
            np.stack([k[..., 2], zero, -k[..., 0]], axis=-1),
            np.stack([-k[..., 1], k[..., 0], zero], axis=-1),
        ],
        axis=-2,
    )
    eye = np.broadcast_to(np.eye(3), skew.shape)
    rotation = eye + sine[..., None, None] * skew + (1 - cosine)[..., None, None] * (skew @ skew)
    flipped = np.broadcast_to(np.diag([1.0, -1.0, -1.0]), skew.shape)
    aligned = np.where((cosine > 0)[..., None, None], eye, flipped)
    return np.where((sine > 1e-12)[..., None, None], rotation, aligned)


def quaternion_wxyz(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` (w, x, y, z) of rotation matrices ``(..., 3, 3)``.

    Uses the largest of the four diagonal combinations for each matrix (no loss of
    precision near 180 degrees), vectorised over the batch.
    """
    r = np.asarray(rotation, dtype=float)
    trace = r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2]
    candidates = np.stack(
        [
            1.0 + trace,
            1.0 + r[..., 0, 0] - r[..., 1, 1] - r[..., 2, 2],
            1.0 - r[..., 0, 0] + r[..., 1, 1] - r[..., 2, 2],
            1.0 - r[..., 0, 0] - r[..., 1, 1] + r[..., 2, 2],
        ],
        axis=-1,
    )
    best = np.argmax(candidates, axis=-1)
    s = np.sqrt(np.maximum(np.take_along_axis(candidates, best[..., None], -1)[..., 0], 1e-300))
    half = 0.5 / s
    options = np.stack(
        [
            np.stack(
                [
                    0.5 * s,
                    (r[..., 2, 1] - r[..., 1, 2]) * half,
                    (r[..., 0, 2] - r[..., 2, 0]) * half,
                    (r[..., 1, 0] - r[..., 0, 1]) * half,
                ],
                axis=-1,
            ),
            np.stack(
                [
                    (r[..., 2, 1] - r[..., 1, 2]) * half,
                    0.5 * s,
                    (r[..., 0, 1] + r[..., 1, 0]) * half,
                    (r[..., 0, 2] + r[..., 2, 0]) * half,
                ],
                axis=-1,
            ),
            np.stack(
                [
                    (r[..., 0, 2] - r[..., 2, 0]) * half,
                    (r[..., 0, 1] + r[..., 1, 0]) * half,
                    0.5 * s,
                    (r[..., 1, 2] + r[..., 2, 1]) * half,
                ],
                axis=-1,
            ),
            np.stack(
                [
                    (r[..., 1, 0] - r[..., 0, 1]) * half,
                    (r[..., 0, 2] + r[..., 2, 0]) * half,
                    (r[..., 1, 2] + r[..., 2, 1]) * half,
                    0.5 * s,
                ],
                axis=-1,
            ),
        ],
        axis=-2,
    )
    quaternion = np.take_along_axis(options, best[..., None, None], -2)[..., 0, :]
    quaternion = quaternion / np.linalg.norm(quaternion, axis=-1, keepdims=True)
    return np.where(quaternion[..., :1] < 0, -quaternion, quaternion)


def position_wxyz(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(..., 3)`` and quaternions ``(..., 4)`` of poses ``(..., 4, 4)``."""
    poses = np.asarray(poses, dtype=float)
    return poses[..., :3, 3].copy(), quaternion_wxyz(poses[..., :3, :3])


def quaternion_matrix(wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)`` (w, x, y, z)."""
    w, x, y, z = np.moveaxis(np.asarray(wxyz, dtype=float), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


__all__ = [
    "axis_motion",
    "position_wxyz",
    "quaternion_matrix",
    "quaternion_wxyz",
    "rotation_between",
]

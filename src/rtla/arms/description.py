"""An arm's forward kinematics as plain data: a serial chain of joints about z.

:meth:`rtla.Arm.chain_description` gives it for the arms that are serial chains (planar
arms and URDF chains), so code outside :mod:`rtla.arms` -- a trainer that writes the
kinematics in an autodiff library, say -- computes forward kinematics from one recursion
without asking what kind of arm it has:

    R, p = steps[0]                     (rotation, position of the first joint frame)
    for n in 0 .. N-1:
        revolute:  R <- R Rz(q_n)       (a turn about the frame's z axis)
        prismatic: p <- p + q_n R e_z   (a slide along it)
        p <- p + R t_{n+1};  R <- R R_{n+1}     (the fixed transform to the next frame)
    end-effector = p[:dim]

Every joint axis is z of its own frame: the constant change of frame that turns a
URDF axis onto z is folded into the fixed transforms (as :class:`rtla.SerialChain`
computes its own kinematics).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class ChainDescription:
    """Forward kinematics of an arm as a chain of z-axis joints and fixed transforms.

    Attributes
    ----------
    steps
        ``(N + 1, 4, 4)`` homogeneous transforms: ``steps[0]`` the pose of the first
        joint frame in W, ``steps[n + 1]`` the pose of the next frame (the tip's after
        the last joint) in the frame of joint n after its motion.
    prismatic
        ``(N,)`` bool: which joints slide along z (the others turn about it).
    dim
        Coordinates of the end-effector position the arm reports (2 planar, 3 spatial).
    """

    steps: np.ndarray
    prismatic: np.ndarray
    dim: int

    def __post_init__(self) -> None:
        steps = np.array(self.steps, dtype=float)
        prismatic = np.array(self.prismatic, dtype=bool).reshape(-1)
        if steps.shape != (prismatic.size + 1, 4, 4):
            raise ValueError(
                f"steps must be ({prismatic.size + 1}, 4, 4) for {prismatic.size} joints, "
                f"got {steps.shape}"
            )
        if self.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {self.dim}")
        for array in (steps, prismatic):
            array.setflags(write=False)
        object.__setattr__(self, "steps", steps)
        object.__setattr__(self, "prismatic", prismatic)

    @property
    def n_joints(self) -> int:
        """Number of joints N."""
        return int(self.prismatic.size)

    def forward(self, q: np.ndarray) -> np.ndarray:
        """The recursion of the module docstring in numpy, ``(..., N) -> (..., dim)`` (a
        reference for other implementations; arms have faster forms of their own)."""
        q = np.asarray(q, dtype=float)
        lead = q.shape[:-1]
        flat = q.reshape(-1, self.n_joints)
        rotation = np.broadcast_to(self.steps[0, :3, :3], (flat.shape[0], 3, 3)).copy()
        position = np.broadcast_to(self.steps[0, :3, 3], (flat.shape[0], 3)).copy()
        for n in range(self.n_joints):
            value = flat[:, n]
            if self.prismatic[n]:
                position = position + rotation[:, :, 2] * value[:, None]
            else:
                cosine, sine = np.cos(value)[:, None], np.sin(value)[:, None]
                first, second = rotation[:, :, 0], rotation[:, :, 1]
                rotation = np.stack(
                    [
                        first * cosine + second * sine,
                        second * cosine - first * sine,
                        rotation[:, :, 2],
                    ],
                    axis=-1,
                )
            step = self.steps[n + 1]
            position = position + rotation @ step[:3, 3]
            rotation = rotation @ step[:3, :3]
        return position[:, : self.dim].reshape(*lead, self.dim)


def planar_description(link_lengths: np.ndarray) -> ChainDescription:
    """A planar arm as a chain: revolute joints about z, links along x of each frame."""
    lengths = np.asarray(link_lengths, dtype=float).reshape(-1)
    steps = np.tile(np.eye(4), (lengths.size + 1, 1, 1))
    steps[1:, 0, 3] = lengths
    return ChainDescription(steps, np.zeros(lengths.size, dtype=bool), dim=2)


__all__ = ["ChainDescription", "planar_description"]

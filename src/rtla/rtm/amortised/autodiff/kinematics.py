"""Forward kinematics of any arm in PyTorch, batched, for autograd.

An arm that is a serial chain (:meth:`rtla.Arm.chain_description`: planar arms and URDF
chains) is computed by one recursion over its z-axis joints and fixed transforms, in
the dtype of the joint positions; any other arm goes through its own numpy
:meth:`~rtla.Arm.forward_and_jacobian` inside an autograd function (the Jacobian is
the backward pass).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from rtla.arms.base import Arm
from rtla.arms.description import ChainDescription


class _ArmForward(torch.autograd.Function):
    """``q (S, N) -> position (S, p)`` by the arm's numpy kinematics; backward ``g^T J``."""

    @staticmethod
    def forward(ctx: Any, q: torch.Tensor, arm: Arm) -> torch.Tensor:
        position, jacobian = arm.forward_and_jacobian(q.detach().cpu().numpy())
        ctx.save_for_backward(torch.from_numpy(np.asarray(jacobian)).to(q.dtype))
        return torch.from_numpy(np.asarray(position)).to(q.dtype)

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor, None]:
        (jacobian,) = ctx.saved_tensors
        return torch.einsum("sp,spn->sn", grad, jacobian), None


class _Link:
    """One fixed transform of a chain as constants of the dtype, with its shortcuts."""

    def __init__(self, step: np.ndarray, dtype: torch.dtype) -> None:
        self.offsets = [
            (axis, float(step[axis, 3])) for axis in range(3) if abs(step[axis, 3]) > 0.0
        ]
        rotation = step[:3, :3]
        self.rotation = (
            None if np.array_equal(rotation, np.eye(3)) else torch.tensor(rotation, dtype=dtype)
        )


class TorchKinematics:
    """End-effector positions ``(..., N) -> (..., p)`` of ``arm`` as a torch function.

    Parameters
    ----------
    arm
        Any arm.
    dtype
        The dtype of the chain's constants (the joint positions' dtype).
    """

    def __init__(self, arm: Arm, dtype: torch.dtype = torch.float32) -> None:
        self.arm = arm
        self.dim = arm.dim
        self.description: ChainDescription | None = arm.chain_description()
        if self.description is None:
            return
        steps = self.description.steps
        self.origin = torch.tensor(steps[0, :3, 3], dtype=dtype)
        self.first = torch.tensor(steps[0, :3, :3], dtype=dtype)
        self.links = [_Link(step, dtype) for step in steps[1:]]
        self.prismatic = [bool(p) for p in self.description.prismatic]

    def __call__(self, q: torch.Tensor) -> torch.Tensor:
        """Positions of the end-effector for joint positions ``q`` ``(..., N)``."""
        lead = q.shape[:-1]
        flat = q.reshape(-1, q.shape[-1])
        if self.description is None:
            position = _ArmForward.apply(flat, self.arm)
        else:
            position = self._chain(flat)
        return position.reshape(*lead, self.dim)

    def _chain(self, q: torch.Tensor) -> torch.Tensor:
        """The recursion of :mod:`rtla.arms.description` on columns ``c0, c1, c2`` of
        the running rotation (each ``(S, 3)``, or a constant ``(3,)`` before the first
        joint moves it)."""
        columns = [self.first[:, 0], self.first[:, 1], self.first[:, 2]]
        position: torch.Tensor = self.origin
        for n, link in enumerate(self.links):
            value = q[:, n : n + 1]
            if self.prismatic[n]:
                position = position + columns[2] * value
            else:
                cosine, sine = torch.cos(value), torch.sin(value)
                first, second = columns[0], columns[1]
                columns = [
                    first * cosine + second * sine,
                    second * cosine - first * sine,
                    columns[2],
                ]
            for axis, offset in link.offsets:
                position = position + offset * columns[axis]
            if link.rotation is not None and n + 1 < len(self.links):
                matrix = torch.stack(torch.broadcast_tensors(*columns), dim=-1) @ link.rotation
                columns = [matrix[..., 0], matrix[..., 1], matrix[..., 2]]
        return position[..., : self.dim].expand(q.shape[0], self.dim)


__all__ = ["TorchKinematics"]

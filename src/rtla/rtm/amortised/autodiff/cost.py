"""The task cost (eq. 3) of the amortised model's outputs, written once in PyTorch.

Autograd differentiates it, so a term costs its formula and no derivation. Both outputs
go through the closed form of :class:`rtla.rtm.amortised.costs.ClosedForm`:

* postures ``(..., H, N)`` executed as the minimum-effort profile ``theta_n = d_n v``
  from the start (``d = q - q0``; ``h^T v = 1``, so the final posture is the output);
* thetas ``(..., H, B, N)`` rolled out: ``[q(T) - q0, weighted accelerations] = theta @
  fused``.

Terms: reach ``k_T |x(q) - goal|^2``, comfort ``k_C max_n |q_n|``, acceleration, the
position-limit term on the final posture (as the numpy trainer: a minimum-effort move
from a start within the limits stays between start and posture), and -- what the
hand-derived numpy cost lacks -- the task's velocity, acceleration and jerk limits
(``k_L sum_n max(peak_n / bound_n - 1, 0)^2``, peaks over the time grid of
:data:`rtla.closed_form_cost.KINETIC_MATRICES`, linear in theta) and, for postures, the
rest term ``k_R |q'(T)|^2``. The
self-collision term (a mesh distance in numpy) is not trained on, by either trainer.
"""

from __future__ import annotations

import numpy as np
import torch

from rtla.closed_form_cost import KINETIC_MATRICES
from rtla.rtm.amortised.autodiff.kinematics import TorchKinematics
from rtla.rtm.amortised.costs import ClosedForm


class TorchCost:
    """The closed-form cost of postures or thetas for one arm and basis, in ``dtype``.

    Parameters
    ----------
    closed
        The closed-form pieces (arm, basis, weights, limits).
    output
        ``"posture"`` or ``"theta"`` (what the tensors given to :meth:`__call__` are).
    dtype
        The computation's dtype.
    """

    def __init__(self, closed: ClosedForm, output: str, dtype: torch.dtype) -> None:
        self.closed = closed
        self.output = output
        self.n = closed.n

        def tensor(values: np.ndarray) -> torch.Tensor:
            return torch.tensor(np.asarray(values, dtype=float), dtype=dtype)

        self.kinematics = TorchKinematics(closed.arm, dtype)
        self.move_cost = tensor(closed.move_cost)
        self.fused = tensor(closed.fused)
        self.limits = None if closed.limits is None else tensor(closed.limits)
        profile = closed.profile
        rollout = closed.rollout
        #: ``[(time matrix (K, B), its peak |M v| along the profile, (N,) bound)]``
        self.kinetic = []
        for kind, bound in closed.kinetic_bounds.items():
            matrix = np.asarray(KINETIC_MATRICES[kind](rollout), dtype=float)
            peak = float(np.max(np.abs(matrix @ profile)))
            self.kinetic.append((tensor(matrix), peak, tensor(bound)))
        final_velocity = np.asarray(rollout.velocity_matrix)[-1]  # q'(T) = theta^T (this)
        self.final_velocity = tensor(final_velocity)
        final_speed = float(final_velocity @ profile)
        #: k_R (v_T . v)^2: the rest cost of a unit move along the profile
        self.rest_per_move = closed.rest_weight * final_speed**2

    def __call__(
        self, out: torch.Tensor, starts: torch.Tensor, goals: torch.Tensor, reach_weight: float
    ) -> torch.Tensor:
        """Cost ``(..., H)`` of ``out`` (postures ``(..., H, N)`` or thetas ``(..., H, B,
        N)``) from ``starts`` ``(..., 1, N)`` to ``goals`` ``(..., 1, p)``."""
        closed = self.closed
        if self.output == "posture":
            final, cost = self._posture_terms(out, starts)
        else:
            final, cost = self._theta_terms(out, starts)
        residual = self.kinematics(final) - goals
        cost = cost + reach_weight * (residual * residual).sum(-1)
        cost = cost + closed.comfort_weight * final.abs().amax(-1)
        if self.limits is not None:
            excursion = torch.relu(final - self.limits[:, 1]) - torch.relu(
                self.limits[:, 0] - final
            )
            cost = cost + closed.limit_weight * (excursion * excursion).sum(-1)
        return cost

    def _kinetic(self, peaks: list[torch.Tensor]) -> torch.Tensor | float:
        """``k_L sum`` of the squared relative excess of each kind's ``(..., N)`` peaks."""
        total: torch.Tensor | float = 0.0
        for (_, _, bound), peak in zip(self.kinetic, peaks, strict=True):
            excess = torch.relu(peak / bound - 1.0)
            total = total + (excess * excess).sum(-1)
        return self.closed.limit_weight * total

    def _posture_terms(
        self, postures: torch.Tensor, starts: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        move = postures - starts
        squared = move * move
        cost = squared @ self.move_cost
        if self.rest_per_move > 0:
            cost = cost + self.rest_per_move * squared.sum(-1)
        if self.kinetic:
            size = move.abs()
            cost = cost + self._kinetic([size * peak for _, peak, _ in self.kinetic])
        return postures, cost

    def _theta_terms(
        self, thetas: torch.Tensor, starts: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        n, b = self.n, self.closed.b
        lead = thetas.shape[:-2]
        flat = thetas.reshape(-1, b * n) @ self.fused
        final = starts + flat[:, :n].reshape(*lead, n)
        accelerations = flat[:, n:]
        cost = (accelerations * accelerations).sum(-1).reshape(lead)
        if self.closed.rest_weight > 0:
            speed = torch.einsum("b,...bn->...n", self.final_velocity, thetas)
            cost = cost + self.closed.rest_weight * (speed * speed).sum(-1)
        if self.kinetic:
            peaks = [
                torch.einsum("kb,...bn->...kn", matrix, thetas).abs().amax(-2)
                for matrix, _, _ in self.kinetic
            ]
            cost = cost + self._kinetic(peaks)
        return final, cost


__all__ = ["TorchCost"]

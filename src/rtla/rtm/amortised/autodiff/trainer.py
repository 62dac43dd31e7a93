"""The torch trainer of the amortised model (``AmortisedSettings(trainer="torch")``).

The training loop, schedules, samplers, validation and initial weights are those of
:func:`rtla.rtm.amortised.training.train`; this stepper only replaces the gradient:
the network's forward pass and the cost (:class:`~rtla.rtm.amortised.autodiff.cost.TorchCost`)
in PyTorch, differentiated by autograd, and ``torch.optim.Adam`` with the same
hyper-parameters as the numpy :class:`~rtla.rtm.amortised.network.Adam`. The torch
parameters share memory with ``model.net``'s numpy arrays, so the model -- its numpy
inference, its validation while training, its npz file -- always holds the current
weights and never needs torch to predict or load.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch

from rtla.rtm.amortised.autodiff.cost import TorchCost
from rtla.rtm.amortised.training import head_weights

if TYPE_CHECKING:
    from rtla.rtm.amortised.model import AmortisedRTM


class TorchStepper:
    """Autograd gradient steps on ``model.net`` (in the dtype of its weights).

    Parameters
    ----------
    model
        The model whose network (initialised) is trained.
    """

    def __init__(self, model: AmortisedRTM) -> None:
        assert model.net is not None
        self.model = model
        weights = model.net.weights
        self.params = [torch.from_numpy(w).requires_grad_() for w in weights]
        self.dtype = self.params[0].dtype
        self.cost = TorchCost(model.closed_form, model.training.output, self.dtype)
        self.scale = 1.0 if model.training.output == "posture" else float(model.theta_scale)
        self.optimiser = torch.optim.Adam(
            self.params, lr=model.training.learning_rate, betas=(0.9, 0.999), eps=1e-8
        )

    def heads(self, goals: np.ndarray, starts: np.ndarray) -> torch.Tensor:
        """The network's head outputs ``(G, *head_shape)`` (thetas scaled)."""
        model = self.model
        a = torch.from_numpy(model.features(goals, starts)).to(self.dtype)
        pairs = len(self.params) // 2
        for i in range(pairs):
            a = torch.addmm(self.params[2 * i + 1], a, self.params[2 * i])
            if i < pairs - 1:
                a = torch.nn.functional.silu(a)
        out = a.reshape(goals.shape[0], *model.head_shape)
        return out if self.scale == 1.0 else self.scale * out

    def loss(
        self, goals: np.ndarray, starts: np.ndarray, weight: float, tau: float
    ) -> torch.Tensor:
        """The head-weighted mean cost of one batch (head weights not differentiated,
        :func:`rtla.rtm.amortised.training.head_weights`)."""
        numpy_dtype = self.model.net.weights[0].dtype  # type: ignore[union-attr]
        heads = self.heads(goals, starts)
        g = torch.from_numpy(np.asarray(goals, dtype=numpy_dtype))[:, None]
        s = torch.from_numpy(np.ascontiguousarray(starts, dtype=numpy_dtype))[:, None]
        cost = self.cost(heads, s, g, weight)
        weights = head_weights(cost.detach().numpy(), tau, self.model.training.keep_alive)
        return (torch.from_numpy(weights) * cost).sum()

    def gradient(
        self, goals: np.ndarray, starts: np.ndarray, weight: float, tau: float
    ) -> list[np.ndarray]:
        """Autograd gradient of :meth:`loss` for every weight array (``model.net``'s order)."""
        for p in self.params:
            p.grad = None
        self.loss(goals, starts, weight, tau).backward()
        return [p.grad.numpy().copy() for p in self.params]  # type: ignore[union-attr, unused-ignore]

    def step(
        self,
        goals: np.ndarray,
        starts: np.ndarray,
        weight: float,
        tau: float,
        learning_rate: float,
    ) -> None:
        """One Adam step on the head-weighted cost of one batch of tasks."""
        self.optimiser.zero_grad(set_to_none=True)
        self.loss(goals, starts, weight, tau).backward()
        for group in self.optimiser.param_groups:
            group["lr"] = learning_rate
        self.optimiser.step()

    def finish(self) -> None:
        """Copy the parameters into ``model.net`` (they share memory; this makes sure)."""
        assert self.model.net is not None
        with torch.no_grad():
            for array, param in zip(self.model.net.weights, self.params, strict=True):
                np.copyto(array, param.numpy())


__all__ = ["TorchStepper"]

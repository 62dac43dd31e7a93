"""The amortised model's network and optimiser: a float32 numpy MLP with hand-written
backpropagation, Adam, and the one-cycle learning-rate schedule."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np


def silu(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """SiLU ``a sigmoid(a)`` and the sigmoid (kept for the backward pass)."""
    with np.errstate(over="ignore"):  # exp(-a) = inf for a << 0 gives s = 0, exactly right
        s = 1.0 / (1.0 + np.exp(-a))
    return a * s, s


class MLP:
    """A plain MLP with SiLU hidden layers; weights are a list of (W, b) arrays."""

    def __init__(self, weights: list[np.ndarray]) -> None:
        self.weights = weights

    @classmethod
    def initialise(cls, sizes: list[int], rng: np.random.Generator, output_scale: float) -> MLP:
        """He-initialised weights for layer ``sizes`` (inputs first), zero biases; the
        output layer's standard deviation is ``output_scale / sqrt(fan_in)``."""
        weights = []
        for i, (fan_in, fan_out) in enumerate(itertools.pairwise(sizes)):
            last = i == len(sizes) - 2
            std = (output_scale if last else math.sqrt(2.0)) / math.sqrt(fan_in)
            weights.append(rng.normal(0.0, std, (fan_in, fan_out)).astype(np.float32))
            weights.append(np.zeros(fan_out, dtype=np.float32))
        return cls(weights)

    def forward(self, x: np.ndarray, keep: bool = False) -> tuple[np.ndarray, list]:
        """Outputs for inputs ``x`` ``(S, inputs)``, and the per-layer caches
        :meth:`backward` needs when ``keep`` (else an empty list)."""
        cache: list[tuple[Any, Any, Any]] = []
        a = x
        pairs = len(self.weights) // 2
        for i in range(pairs):
            w, b = self.weights[2 * i], self.weights[2 * i + 1]
            z = a @ w
            z += b
            if i < pairs - 1:
                out, s = silu(z)
                if keep:
                    cache.append((a, z, s))
                a = out
            else:
                if keep:
                    cache.append((a, None, None))
                a = z
        return a, cache

    def infer(self, x: np.ndarray, chunk: int = 4096) -> np.ndarray:
        """Forward pass without caches, in cache-sized chunks with in-place activations
        (one chunk, the usual query, is returned as computed, without a copy)."""
        if x.shape[0] <= chunk:
            with np.errstate(over="ignore"):  # exp(-z) = inf -> silu = -0, exactly right
                return self._infer_block(x)
        out = np.empty((x.shape[0], self.weights[-1].shape[0]), dtype=np.float32)
        with np.errstate(over="ignore"):
            for begin in range(0, x.shape[0], chunk):
                out[begin : begin + chunk] = self._infer_block(x[begin : begin + chunk])
        return out

    def _infer_block(self, a: np.ndarray) -> np.ndarray:
        """The forward pass of one block of rows (the caller ignores exp overflow)."""
        weights = self.weights
        last = len(weights) - 2
        for i in range(0, last + 1, 2):
            z = a @ weights[i]
            z += weights[i + 1]
            if i < last:  # silu(z) = z / (1 + exp(-z)), in one extra buffer
                denominator = np.negative(z)
                np.exp(denominator, out=denominator)
                denominator += 1.0
                np.divide(z, denominator, out=z)
            a = z
        return a

    def backward(self, grad_out: np.ndarray, cache: list) -> list[np.ndarray]:
        """Gradients of every weight array (same order as :attr:`weights`) from the
        gradient of the loss with respect to the outputs and :meth:`forward`'s caches."""
        grads: list[np.ndarray] = [None] * len(self.weights)  # type: ignore[list-item]
        grad = grad_out
        for i in range(len(cache) - 1, -1, -1):
            a, z, s = cache[i]
            if z is not None:  # grad * s (1 + z (1 - s)), in one buffer
                derivative = np.subtract(1.0, s)
                derivative *= z
                derivative += 1.0
                derivative *= s
                grad = grad * derivative
            grads[2 * i] = a.T @ grad
            grads[2 * i + 1] = grad.sum(axis=0)
            if i > 0:
                grad = grad @ self.weights[2 * i].T
        return grads


class Adam:
    """Adam with bias correction, updating the parameter arrays in place."""

    def __init__(self, params: list[np.ndarray], beta1=0.9, beta2=0.999, eps=1e-8) -> None:
        self.m = [np.zeros_like(p) for p in params]
        self.v = [np.zeros_like(p) for p in params]
        self.beta1, self.beta2, self.eps = beta1, beta2, eps
        self.t = 0

    def step(self, params: list[np.ndarray], grads: list[np.ndarray], lr: float) -> None:
        """One update of ``params`` (in place) with learning rate ``lr``."""
        self.t += 1
        c1 = 1.0 - self.beta1**self.t
        c2 = 1.0 - self.beta2**self.t
        for p, g, m, v in zip(params, grads, self.m, self.v, strict=True):
            # m = b1 m + (1 - b1) g; v = b2 v + (1 - b2) g^2;
            # p -= (lr / c1) m / (sqrt(v / c2) + eps), with two buffers
            scratch = np.multiply(g, 1.0 - self.beta1)
            m *= self.beta1
            m += scratch
            np.multiply(g, g, out=scratch)
            scratch *= 1.0 - self.beta2
            v *= self.beta2
            v += scratch
            np.divide(v, c2, out=scratch)
            np.sqrt(scratch, out=scratch)
            scratch += self.eps
            update = np.multiply(m, lr / c1)
            update /= scratch
            p -= update


def one_cycle_learning_rate(
    fraction: float, peak: float, warmup_fraction: float, final_fraction: float
) -> float:
    """Learning rate at ``fraction`` of training: linear warm-up from 5 % to ``peak``
    over ``warmup_fraction``, then cosine decay to ``final_fraction * peak``."""
    if warmup_fraction > 0 and fraction < warmup_fraction:
        return peak * (0.05 + 0.95 * fraction / warmup_fraction)
    rest = (fraction - warmup_fraction) / max(1e-12, 1.0 - warmup_fraction)
    low = final_fraction * peak
    return low + 0.5 * (peak - low) * (1.0 + math.cos(math.pi * min(1.0, rest)))


__all__ = ["MLP", "Adam", "one_cycle_learning_rate", "silu"]

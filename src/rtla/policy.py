"""The open-loop reach policy: normalised Gaussian basis functions (eq. 4-5).

A reach is ``q''(t) = theta^T g(t)`` with ``theta`` of shape ``(B, N)`` (one column
per joint) and ``g(t)`` the B normalised Gaussian activations

    psi_b(t) = exp(-(t - c_b)^2 / w^2),    g_b(t) = psi_b(t) / sum_b psi_b(t),

with centres ``c_b`` equally spaced over ``[0, T]`` (``c_b = T/2`` when B = 1) and a
common width ``w``. By default ``w`` makes neighbouring kernels cross at half their
height, ``w = spacing / (2 sqrt(ln 2))``. There is no goal attractor (sec. 2).

Time is discretised into ``M = round(T / dt)`` steps of ``dt_eff = T / M`` (``dt`` is
adjusted, if need be, so that the grid ends exactly at ``T``); the grid is
``t_k = k dt_eff`` for ``k = 0..M``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from rtla._validate import check_memory, integer, positive
from rtla.errors import ConfigurationError


@dataclass(frozen=True)
class RBFBasis:
    """Equally spaced, normalised Gaussian basis functions over ``[0, T]``.

    Parameters
    ----------
    n_basis
        Number B of basis functions per joint, >= 1.
    duration
        Duration T of the reach in seconds, > 0.
    dt
        Integration time step in seconds, ``0 < dt <= T``.
    width
        Width w of every Gaussian in seconds; ``None`` for half-height crossing of
        neighbours (``T / 2`` when B = 1).
    """

    n_basis: int = 5
    duration: float = 0.5
    dt: float = 1.0 / 50.0
    width: float | None = None

    def __post_init__(self) -> None:
        integer(self.n_basis, "n_basis (B)", minimum=1)
        positive(self.duration, "duration (T)")
        positive(self.dt, "dt")
        if self.dt > self.duration:
            raise ConfigurationError(
                f"dt must be <= duration T, got dt={self.dt} s and T={self.duration} s"
            )
        if self.width is not None:
            positive(self.width, "basis width")
        steps = self.duration / self.dt + 2
        check_memory(
            steps * self.n_basis * 8 * 4,
            f"n_basis={self.n_basis} (--basis) over {steps:.3g} steps (--duration / --dt)",
        )

    @cached_property
    def n_steps(self) -> int:
        """Number M of integration steps."""
        return max(1, round(self.duration / self.dt))

    @cached_property
    def step(self) -> float:
        """The integration step actually used, ``T / M`` (s)."""
        return self.duration / self.n_steps

    @cached_property
    def times(self) -> np.ndarray:
        """The time grid ``t_k``, shape ``(M + 1,)``."""
        return np.linspace(0.0, self.duration, self.n_steps + 1)

    @cached_property
    def centers(self) -> np.ndarray:
        """Centres ``c_b`` of the Gaussians, shape ``(B,)``."""
        if self.n_basis == 1:
            return np.array([self.duration / 2.0])
        return np.linspace(0.0, self.duration, self.n_basis)

    @cached_property
    def kernel_width(self) -> float:
        """The width ``w`` in use (s)."""
        if self.width is not None:
            return float(self.width)
        if self.n_basis == 1:
            return self.duration / 2.0
        spacing = self.duration / (self.n_basis - 1)
        return spacing / (2.0 * np.sqrt(np.log(2.0)))

    def activations(self, t: np.ndarray) -> np.ndarray:
        """Normalised activations ``g(t)``, shape ``(..., B)`` for ``t`` of shape ``(...)``."""
        t = np.asarray(t, dtype=float)[..., None]
        # Subtracting the largest exponent keeps the normalisation exact far from
        # every centre, where all psi_b would underflow.
        exponent = -((t - self.centers) ** 2) / self.kernel_width**2
        psi = np.exp(exponent - exponent.max(axis=-1, keepdims=True))
        return psi / psi.sum(axis=-1, keepdims=True)

    def activation_rates(self, t: np.ndarray) -> np.ndarray:
        """Time derivatives ``g'(t)`` of the normalised activations, ``(..., B)``:
        ``g_b' = g_b (a_b - sum_c g_c a_c)`` with ``a_b = -2 (t - c_b) / w^2``."""
        t = np.asarray(t, dtype=float)
        activations = self.activations(t)
        slopes = -2.0 * (t[..., None] - self.centers) / self.kernel_width**2
        mean_slope = np.sum(activations * slopes, axis=-1, keepdims=True)
        return activations * (slopes - mean_slope)

    @cached_property
    def rate_matrix(self) -> np.ndarray:
        """``G'[k, b] = g_b'(t_k)`` on the time grid, shape ``(M + 1, B)``: the jerk of
        the policy is ``G' theta``."""
        matrix = self.activation_rates(self.times)
        matrix.setflags(write=False)
        return matrix

    def scaled(self, factor: float) -> RBFBasis:
        """The same basis over ``factor`` times the duration, with the same number of
        steps (T, dt and an explicit width all scaled; see :mod:`rtla.execute.timing`)."""
        positive(factor, "time-scaling factor")
        width = None if self.width is None else self.width * factor
        return RBFBasis(self.n_basis, self.duration * factor, self.step * factor, width)

    @cached_property
    def matrix(self) -> np.ndarray:
        """``G[k, b] = g_b(t_k)`` on the time grid, shape ``(M + 1, B)``."""
        matrix = self.activations(self.times)
        matrix.setflags(write=False)
        return matrix

    def accelerations(self, theta: np.ndarray) -> np.ndarray:
        """Joint accelerations on the grid (eq. 4), ``(..., B, N) -> (..., M + 1, N)``."""
        return self.matrix @ np.asarray(theta, dtype=float)

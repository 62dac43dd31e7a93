"""Kinematic roll-outs: a stepped reference and its exact closed form.

Semi-implicit Euler from rest, with ``qdd_k = theta^T g(t_k)``:

    qd_k = qd_{k-1} + dt qdd_k,    q_k = q_{k-1} + dt qd_k,    k = 1..M.

Unrolling the two sums gives ``q_M = q_0 + dt^2 sum_{j=1..M} (M - j + 1) qdd_j``, so
the final configuration is linear in theta:

    q(T) = q_0 + theta^T h,    h = dt^2 sum_{j=1..M} (M - j + 1) g(t_j),

and the acceleration cost of eq. 2-3 summed over the applied steps is a
quadratic form, ``sum_k dt qdd_k^T W qdd_k = dt sum_n W_n theta_n^T (G^T G) theta_n``
with ``G`` the basis matrix on ``t_1..t_M``. :class:`ClosedFormRollout` uses these;
:class:`SteppedRollout` integrates step by step and is the reference the tests
compare against.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from rtla.policy import RBFBasis
from rtla.rollout.base import Trajectory


class SteppedRollout:
    """Reference roll-out: integrates every time step (vectorised over samples).

    Parameters
    ----------
    basis
        The basis functions (T, dt, B).
    """

    def __init__(self, basis: RBFBasis) -> None:
        self.basis = basis

    def trajectory(self, thetas: np.ndarray, start: np.ndarray) -> Trajectory:
        """Integrate the policy; arrays of shape ``(..., M + 1, N)``."""
        thetas = np.asarray(thetas, dtype=float)
        qdd = self.basis.accelerations(thetas)
        dt = self.basis.step
        q = np.empty_like(qdd)
        qd = np.empty_like(qdd)
        q_current = np.broadcast_to(np.asarray(start, dtype=float), qdd[..., 0, :].shape).copy()
        qd_current = np.zeros_like(q_current)
        q[..., 0, :] = q_current
        qd[..., 0, :] = qd_current
        for k in range(1, self.basis.n_steps + 1):
            qd_current = qd_current + dt * qdd[..., k, :]
            q_current = q_current + dt * qd_current
            q[..., k, :] = q_current
            qd[..., k, :] = qd_current
        return Trajectory(t=self.basis.times, q=q, qd=qd, qdd=qdd)

    def final_configuration(self, thetas: np.ndarray, start: np.ndarray) -> np.ndarray:
        """``q(T)`` by stepping, shape ``(..., N)``."""
        return self.trajectory(thetas, start).final_configuration

    def weighted_square_acceleration(self, thetas: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``sum_k dt sum_n weights_n qdd_{k,n}^2`` over the applied steps, shape ``(...)``."""
        qdd = self.basis.accelerations(np.asarray(thetas, dtype=float))[..., 1:, :]
        return self.basis.step * np.einsum("...kn,n->...", qdd**2, np.asarray(weights, float))


class ClosedFormRollout:
    """Exact closed form of :class:`SteppedRollout` (same floating-point model).

    Parameters
    ----------
    basis
        The basis functions (T, dt, B).
    """

    def __init__(self, basis: RBFBasis) -> None:
        self.basis = basis

    @cached_property
    def final_vector(self) -> np.ndarray:
        """``h`` with ``q(T) = q_0 + theta^T h``, shape ``(B,)``."""
        steps = self.basis.n_steps
        multiplicity = np.arange(steps, 0, -1, dtype=float)  # M - j + 1 for j = 1..M
        return self.basis.step**2 * (multiplicity @ self.basis.matrix[1:])

    @cached_property
    def position_matrix(self) -> np.ndarray:
        """``P`` with ``q(t_k) = q_0 + P[k] @ theta`` per joint, shape ``(M + 1, B)``:
        ``P[k] = dt^2 sum_{i<=k} sum_{1<=j<=i} g(t_j)``; ``P[M]`` is :attr:`final_vector`."""
        applied = self.basis.matrix.copy()
        applied[0] = 0.0  # the policy at t_0 is never integrated
        return self.basis.step**2 * np.cumsum(np.cumsum(applied, axis=0), axis=0)

    @cached_property
    def velocity_matrix(self) -> np.ndarray:
        """``V`` with ``qd(t_k) = V[k] @ theta`` per joint (from rest), ``(M + 1, B)``:
        ``V[k] = dt sum_{1<=j<=k} g(t_j)``; ``V[M]`` gives the final velocity."""
        applied = self.basis.matrix.copy()
        applied[0] = 0.0
        return self.basis.step * np.cumsum(applied, axis=0)

    @cached_property
    def gram(self) -> np.ndarray:
        """``dt G^T G`` over the applied steps, shape ``(B, B)``."""
        applied = self.basis.matrix[1:]
        return self.basis.step * (applied.T @ applied)

    @cached_property
    def minimum_effort_profile(self) -> np.ndarray:
        """``v`` of shape ``(B,)``: ``theta_n = d_n v`` moves joint n by ``d_n`` with the least
        acceleration cost, ``v = G^{-1} h / (h^T G^{-1} h)`` with ``G`` the :attr:`gram`."""
        solved = np.linalg.lstsq(self.gram, self.final_vector, rcond=None)[0]
        return solved / (self.final_vector @ solved)

    @cached_property
    def rest_to_rest_profile(self) -> np.ndarray:
        """``v`` of shape ``(B,)``: ``theta_n = d_n v`` moves joint n by ``d_n`` and ends it
        at rest (``qd(T) = 0``) with the least acceleration cost (the minimum-effort
        profile ends at its peak velocity): ``v = G^-1 A (A^T G^-1 A)^-1 (1, 0)`` with
        ``A = (h, V[M])``."""
        constraints = np.stack([self.final_vector, self.velocity_matrix[-1]], axis=1)  # (B, 2)
        solved = np.linalg.lstsq(self.gram, constraints, rcond=None)[0]
        weights = np.linalg.solve(constraints.T @ solved, np.array([1.0, 0.0]))
        return solved @ weights

    def zero_vibration_profile(self, mode: complex) -> np.ndarray:
        """``v`` of shape ``(B,)``: ``theta_n = d_n v`` moves joint n by ``d_n`` and leaves a
        lightly damped mode ``exp(mode t)`` of the servo-driven arm (``mode``: its
        eigenvalue, rad/s) unexcited at ``T``, and insensitive to its frequency: the
        mode's response to the planned accelerations ``a_k = v^T g(t_k)``,
        ``r(mode) = dt sum_k a_k exp(mode (T - t_k))``, and its derivative ``dr/dmode``
        are zero (a zero-vibration-derivative shaper; with B > 5 the least effort one)."""
        times = self.basis.times[1:]
        weights = self.basis.step * np.exp(mode * (self.basis.duration - times))
        rows = [weights, weights * (self.basis.duration - times)]
        applied = self.basis.matrix[1:]
        responses = [row @ applied for row in rows]
        parts = [part for r in responses for part in (r.real, r.imag)]
        constraints = np.stack([self.final_vector, *parts], axis=1)  # (B, 5)
        solved = np.linalg.lstsq(self.gram, constraints, rcond=None)[0]
        wanted = np.zeros(constraints.shape[1])
        wanted[0] = 1.0
        multipliers = np.linalg.lstsq(constraints.T @ solved, wanted, rcond=None)[0]
        return solved @ multipliers

    def thetas_for_moves(self, moves: np.ndarray, profile: np.ndarray | None = None) -> np.ndarray:
        """Thetas ``(..., B, N)`` that move the joints by ``moves`` ``(..., N)``: the
        minimum-effort ones, or those of another ``profile`` ``(B,)``."""
        profile = self.minimum_effort_profile if profile is None else profile
        return np.asarray(moves, dtype=float)[..., None, :] * profile[:, None]

    def final_configuration(self, thetas: np.ndarray, start: np.ndarray) -> np.ndarray:
        """``q(T) = q_0 + theta^T h``, shape ``(..., N)``."""
        return np.asarray(start, dtype=float) + self.final_vector @ np.asarray(thetas, float)

    def trajectory(self, thetas: np.ndarray, start: np.ndarray) -> Trajectory:
        """The whole trajectory, by cumulative sums instead of a time loop."""
        thetas = np.asarray(thetas, dtype=float)
        dt = self.basis.step
        qdd = self.basis.accelerations(thetas)
        applied = qdd.copy()
        applied[..., 0, :] = 0.0
        qd = dt * np.cumsum(applied, axis=-2)
        q = np.asarray(start, dtype=float)[..., None, :] + dt * np.cumsum(qd, axis=-2)
        return Trajectory(t=self.basis.times, q=q, qd=qd, qdd=qdd)

    def weighted_square_acceleration(self, thetas: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``dt sum_n weights_n theta_n^T G^T G theta_n``, shape ``(...)``."""
        thetas = np.asarray(thetas, dtype=float)
        return np.einsum("...bn,bc,...cn,n->...", thetas, self.gram, thetas, weights)

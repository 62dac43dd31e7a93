"""Segment plans: the rest of a movement from a moving state, ending at rest.

A closed-loop re-plan at ``t_S`` starts from the *measured* state ``(q_S, q'_S)`` of the
arm (so the servos' reference restarts where the arm is, and the tracking error with
it) and has the remaining ``K = (T - t_S) / dt`` steps of the policy's grid to arrive.
Its plan is a sequence of reference accelerations ``a_1..a_K`` per joint, integrated
like the policy (semi-implicit Euler, :mod:`rtla.rollout.kinematic`)::

    q'_k = q'_{k-1} + dt a_k,    q_k = q_{k-1} + dt q'_k,

so ``q_K = q_S + K dt q'_S + dt^2 sum_j (K - j + 1) a_j`` and ``q'_K = q'_S + dt sum_j a_j``
are linear in ``a``. :func:`segment_accelerations` returns the smoothest such plan (least
squared change of acceleration, ``sum_j (a_j - a_{j-1})^2`` with ``a_0`` the reference
acceleration at ``t_S``) that ends at the target *at rest*: ``q_K = target``, ``q'_K = 0``
and ``a_K = 0``. Three linear constraints per joint and a quadratic cost: the plan is a
fixed linear map of ``(target - q_S - K dt q'_S, q'_S, a_0)``, solved once per ``K`` (its
KKT system) and applied to every goal and joint at once.

A minimum-effort plan (today's open-loop profile, :attr:`ClosedFormRollout.minimum_effort_profile`)
ends at its peak velocity, so a servo lags it most at ``T``; a plan that arrives at rest
gives the servos time to settle, and the error at ``T`` depends much less on the arm's
gains, damping and masses.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from rtla.errors import ConfigurationError


@lru_cache(maxsize=256)
def segment_map(steps: int, dt: float) -> np.ndarray:
    """The linear map ``(K, 3)`` from ``(gap, q'_S, a_0)`` of one joint to the plan's
    accelerations ``a_1..a_K`` (``gap = target - q_S - K dt q'_S``).

    Parameters
    ----------
    steps
        ``K >= 3``, the grid steps left (three constraints).
    dt
        The policy's step (s).
    """
    if steps < 3:
        raise ConfigurationError(f"a segment plan needs at least 3 steps, got {steps}")
    k = steps
    # cost sum_{j=1..K} (a_j - a_{j-1})^2 = a^T D^T D a - 2 a_0 a_1 + a_0^2
    difference = np.eye(k) - np.eye(k, k=-1)
    hessian = 2.0 * difference.T @ difference
    constraints = np.zeros((3, k))
    constraints[0] = dt**2 * np.arange(k, 0, -1, dtype=float)  # q_K - q_S - K dt q'_S
    constraints[1] = dt  # q'_K - q'_S
    constraints[2, -1] = 1.0  # a_K
    kkt = np.zeros((k + 3, k + 3))
    kkt[:k, :k] = hessian
    kkt[:k, k:] = constraints.T
    kkt[k:, :k] = constraints
    # right-hand sides for gap, q'_S and a_0 (unit values): linear term 2 a_0 e_1,
    # constraints (gap, -q'_S, 0)
    rhs = np.zeros((k + 3, 3))
    rhs[k, 0] = 1.0
    rhs[k + 1, 1] = -1.0
    rhs[0, 2] = 2.0
    solution = np.linalg.solve(kkt, rhs)[:k]
    solution.setflags(write=False)
    return solution


def segment_accelerations(
    q: np.ndarray,
    qd: np.ndarray,
    target: np.ndarray,
    steps: int,
    dt: float,
    acceleration: np.ndarray | None = None,
) -> np.ndarray:
    """The rest-ending plan from ``(q, qd)`` to ``target`` in ``steps`` grid steps.

    Parameters
    ----------
    q, qd, target
        ``(..., N)``: measured angles and velocities, and the angles to end at.
    steps, dt
        Grid steps left and their length (s).
    acceleration
        ``(..., N)`` reference acceleration at the start (continuity; default 0).

    Returns
    -------
    numpy.ndarray
        Accelerations ``(..., K, N)`` of the steps ``t_S + dt .. T``.
    """
    q, qd, target = (np.asarray(a, dtype=float) for a in (q, qd, target))
    a0 = np.zeros_like(q) if acceleration is None else np.asarray(acceleration, dtype=float)
    gap = target - q - steps * dt * qd
    inputs = np.stack(np.broadcast_arrays(gap, qd, a0), axis=-1)  # (..., N, 3)
    return np.einsum("kc,...nc->...kn", segment_map(steps, dt), inputs)


def integrate_segment(
    q: np.ndarray, qd: np.ndarray, accelerations: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Angles and velocities ``(..., K + 1, N)`` of a plan from ``(q, qd)`` (first row:
    the start), integrated as the policy is."""
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    velocities = qd[..., None, :] + dt * np.cumsum(accelerations, axis=-2)
    angles = q[..., None, :] + dt * np.cumsum(velocities, axis=-2)
    return (
        np.concatenate([q[..., None, :], angles], axis=-2),
        np.concatenate([qd[..., None, :], velocities], axis=-2),
    )


__all__ = ["integrate_segment", "segment_accelerations", "segment_map"]

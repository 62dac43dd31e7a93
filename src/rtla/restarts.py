"""Restarts of PI^BB run as one batch: several initial means per task, the best kept.

PI^BB is a local search. From one start it can end in a local minimum, typically with
a joint pressed against its position limit (the UR5's elbow, limits +-pi, from its
elbow-up ready pose, reaching goals that need the elbow bent the other way). In the
manner of the restarts of IPOP/BIPOP-CMA-ES, but run at once rather than one after
another, :func:`rtla.solve` can optimise every task from R + 1 initial means: the given
one (zeros: from scratch) and R minimum-effort moves towards postures drawn uniformly
within the joint's range (its position limits, or [-pi, pi]) and pulled towards the
start by ``restart_spread``. All (R + 1) G candidates are one PI^BB batch of the same
update budget (vectorised over restarts), and each task keeps its candidate of lowest
cost (the task's own objective, eq. 3) among those that succeeded -- ended within R_c
without any charged limit excess (joint limits over the whole movement) -- or, when
none did, of lowest cost overall.
"""

from __future__ import annotations

import numpy as np

from rtla.rollout.kinematic import ClosedFormRollout
from rtla.task import ReachTask


def restart_means(
    task: ReachTask,
    initial_theta: np.ndarray,
    restarts: int,
    spread: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """The initial means of the candidates of a batch of G tasks.

    Parameters
    ----------
    task
        A batch of G tasks (its arm's :meth:`~rtla.Arm.sampling_range` and its starts).
    initial_theta
        ``(G, B, N)``: the first candidate of every task.
    restarts
        R, the candidates added per task.
    spread
        Fraction of the way from the start to a posture uniform within the joint's range.
    rng
        Draws the postures.

    Returns
    -------
    numpy.ndarray
        ``(G (R + 1), B, N)``, task-major: candidate ``c`` of task ``g`` is row
        ``g (R + 1) + c``; candidate 0 is ``initial_theta[g]`` and candidate ``c > 0``
        adds to it the minimum-effort move ``spread (u - q_0)``, ``u`` uniform in range.
    """
    n_tasks = initial_theta.shape[0]
    low, high = task.arm.sampling_range().T
    starts = np.broadcast_to(task.start, (n_tasks, task.n_joints))
    postures = rng.uniform(low, high, (n_tasks, restarts, task.n_joints))
    moves = np.zeros((n_tasks, restarts + 1, task.n_joints))
    moves[:, 1:] = spread * (postures - starts[:, None])
    rollout = ClosedFormRollout(task.basis)
    means = initial_theta[:, None] + rollout.thetas_for_moves(moves)
    return means.reshape(n_tasks * (restarts + 1), *initial_theta.shape[1:])


def best_candidates(
    cost: np.ndarray, restarts: int, succeeded: np.ndarray | None = None
) -> np.ndarray:
    """Rows (into the candidate batch) of each task's best candidate, ``(G,)``: the
    lowest-cost one among those that ``succeeded`` (when given and any did), else the
    lowest-cost one."""
    per_task = np.asarray(cost, dtype=float).reshape(-1, restarts + 1)
    if succeeded is not None:
        good = np.asarray(succeeded, dtype=bool).reshape(per_task.shape)
        good |= ~good.any(axis=1, keepdims=True)  # none did: all compete on cost
        per_task = np.where(good, per_task, np.inf)
    return np.arange(per_task.shape[0]) * (restarts + 1) + np.argmin(per_task, axis=1)


__all__ = ["best_candidates", "restart_means"]

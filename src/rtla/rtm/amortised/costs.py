"""The task cost (eq. 1-3) of the amortised model's outputs in closed form, with gradients.

The kinematic closed form makes the cost of a reach cheap and exact: ``q(T) = q0 +
theta^T h`` is linear in theta, the acceleration cost is a quadratic form, and the
arm's own forward kinematics and Jacobian (:meth:`rtla.Arm.forward_and_jacobian`, the
same for every arm type) give the reach term and its gradient. Two outputs are costed:

* :func:`posture_cost` -- final postures executed as the minimum-effort profile from the
  start (``output="posture"``), plus the joint-limit term on the posture;
* :func:`theta_cost` -- the B x N parameters themselves (``output="theta"``), without a
  joint-limit term (:attr:`ClosedForm.limits` must be None).
"""

from __future__ import annotations

import numpy as np

from rtla.arms.base import Arm
from rtla.cost import joint_weights
from rtla.errors import ConfigurationError
from rtla.rollout.kinematic import ClosedFormRollout
from rtla.task import ReachSettings, ReachTask

#: cost ``(...)``, its gradient (same shape as the input, or None) and the distance (m).
CostAndGradient = tuple[np.ndarray, np.ndarray | None, np.ndarray]


class ClosedForm:
    """The closed-form pieces of the cost for one arm and basis.

    Attributes
    ----------
    arm, n, b
        The arm, its number of joints N and the number of basis functions B.
    h, gram
        ``q(T) - q0 = theta^T h``; the acceleration Gram matrix of the basis.
    profile
        Minimum-effort theta column per unit move, ``v = Gram^-1 h / (h^T Gram^-1 h)``.
    move_cost
        ``(N,)`` acceleration cost of moving each joint by 1 rad along ``profile``.
    fused
        ``(B N, N + B N)`` :attr:`rtla.ReachTask.closed_form_matrix`.
    limits, limit_weight
        ``(N, 2)`` position limits when the cost has a joint-limit term (finite limits
        and ``limit_weight > 0``), else None; its weight k_L.
    rollout, kinetic_bounds, rest_weight
        The closed-form roll-out, the task's ``{kind: (N,) bound}`` velocity /
        acceleration / jerk limits and its k_R (charged by the task; the torch trainer
        trains on them, the hand-derived numpy cost here does not).
    """

    def __init__(self, arm: Arm, reach: ReachSettings) -> None:
        basis = reach.basis()
        rollout = ClosedFormRollout(basis)
        self.arm = arm
        self.n = arm.n_joints
        self.b = basis.n_basis
        task = ReachTask(
            arm, np.zeros(arm.dim), start=arm.default_start(), settings=_any_goal(reach)
        )
        self.limits = task.limits
        self.limit_weight = reach.limit_weight
        self.rollout = rollout
        self.kinetic_bounds = task.kinetic_bounds
        self.rest_weight = reach.rest_weight
        h = rollout.final_vector
        gram = rollout.gram
        self.profile = rollout.minimum_effort_profile  # v: theta column per unit move
        self.effort = float(self.profile @ gram @ self.profile)  # v^T gram v = 1 / h^T G^-1 h
        self.h = h
        self.gram = gram
        self.joint_weights = joint_weights(self.n)
        self.comfort_weight = reach.comfort_weight
        self.acceleration_weight = reach.acceleration_weight
        # c_n: acceleration cost of moving joint n by 1 rad with the minimum-effort profile
        self.move_cost = self.acceleration_weight * self.joint_weights * self.effort
        self.fused = np.asarray(task.closed_form_matrix)  # (B N, N + B N)

    def thetas_from_postures(self, postures: np.ndarray, starts: np.ndarray) -> np.ndarray:
        """``theta_n = (q_n - q0_n) v``: ``(..., N) -> (..., B, N)``."""
        return (postures - starts)[..., None, :] * self.profile[:, None]


def _any_goal(reach: ReachSettings) -> ReachSettings:
    data = reach.to_dict()
    data["allow_unreachable"] = True
    return ReachSettings(**data)


def _add_comfort_subgradient(
    grad: np.ndarray, postures: np.ndarray, worst: np.ndarray, weight: float
) -> None:
    """Add ``d(weight max_n |q_n|)/dq`` (in place): ``weight sign(q_n)`` on the largest
    joint ``worst`` (``(..., 1)`` indices), 0 elsewhere (a subgradient where the largest
    two tie)."""
    sign = np.sign(np.take_along_axis(postures, worst, -1))
    np.put_along_axis(grad, worst, np.take_along_axis(grad, worst, -1) + weight * sign, -1)


def _largest_magnitude(postures: np.ndarray) -> np.ndarray:
    """``max_n |q_n|`` over the last axis, one joint column at a time for many postures
    (the same values as ``np.abs(postures).max(-1)``: a reduction over a short last axis
    costs several times the arithmetic; a few postures take the one call)."""
    magnitude = np.abs(postures)
    if magnitude.size < 1024:
        return magnitude.max(axis=-1)
    largest = magnitude[..., 0].copy()
    for joint in range(1, magnitude.shape[-1]):
        np.maximum(largest, magnitude[..., joint], out=largest)
    return largest


def _add_limit_term(
    cost: np.ndarray, postures: np.ndarray, low: np.ndarray, high: np.ndarray, weight: float
) -> np.ndarray:
    """``cost`` ``(...)`` plus ``weight`` times the squared excursion of ``postures``
    ``(..., N)`` beyond ``[low, high]``, computed where a posture is outside the limits
    (inside, the term is exactly 0 and the cost unchanged)."""
    n = postures.shape[-1]
    flat = postures.reshape(-1, n)
    hits = np.flatnonzero((flat > high) | (flat < low))
    if hits.size == 0:
        return cost
    outside_rows = np.zeros(flat.shape[0], dtype=bool)
    outside_rows[hits // n] = True
    rows = np.flatnonzero(outside_rows)
    cost = np.ascontiguousarray(cost)
    flat_cost = cost.reshape(-1)  # a view: the rows outside are updated in place
    outside = flat[rows]
    excursion = np.maximum(outside - high, 0.0) - np.maximum(low - outside, 0.0)
    flat_cost[rows] = flat_cost[rows] + weight * np.sum(excursion * excursion, axis=-1)
    return cost


def _final_posture_cost(
    closed: ClosedForm,
    postures: np.ndarray,
    goals: np.ndarray,
    reach_weight: float,
    gradient: bool,
    effort: np.ndarray,
    effort_gradient: np.ndarray | None,
    position: np.ndarray | None = None,
) -> CostAndGradient:
    """Reach, comfort and joint-limit terms of final ``postures`` ``(..., N)`` (in the
    precision of the arm's kinematics, the result in the postures' dtype), plus a given
    ``effort`` cost.

    ``effort_gradient`` (the effort's gradient with respect to the postures, or None) is
    added to the returned posture gradient. ``position``: the arm's forward kinematics
    of the postures ``(..., p)`` when the caller has it (without the gradient).
    """
    dtype = postures.dtype
    arm = closed.arm
    flat = postures.reshape(-1, closed.n)  # the arm computes in its own precision
    worst = None
    if gradient:
        position, jacobian = arm.forward_and_jacobian(flat)
        worst = np.argmax(np.abs(postures), axis=-1)[..., None]  # the joint furthest from 0
        comfort = np.abs(np.take_along_axis(postures, worst, -1)[..., 0])  # max_n |q_n|
    else:
        if position is None:
            position = arm.forward(flat)
        jacobian = None
        comfort = _largest_magnitude(postures)  # the same max_n |q_n|, without its index
    shape = postures.shape[:-1]
    residual = position.reshape(*shape, arm.dim) - goals
    squared = residual[..., 0] * residual[..., 0]
    for axis in range(1, arm.dim):  # the sum over the p coordinates, in their order
        squared += residual[..., axis] * residual[..., axis]
    cost = reach_weight * squared + closed.comfort_weight * comfort + effort
    excursion = None
    if closed.limits is not None:
        low, high = closed.limits[:, 0].astype(dtype), closed.limits[:, 1].astype(dtype)
        if gradient or cost.shape != shape:
            excursion = np.maximum(postures - high, 0.0) - np.maximum(low - postures, 0.0)
            cost = cost + closed.limit_weight * np.sum(excursion * excursion, axis=-1)
        else:
            cost = _add_limit_term(cost, postures, low, high, closed.limit_weight)
    cost = cost.astype(dtype, copy=False)
    if not gradient:
        return cost, None, np.sqrt(squared)
    assert jacobian is not None and worst is not None
    along = np.einsum("si,sin->sn", residual.reshape(-1, arm.dim), jacobian)  # r^T J
    grad = 2.0 * reach_weight * along.reshape(postures.shape)
    if effort_gradient is not None:
        grad += effort_gradient
    if excursion is not None:
        grad += 2.0 * closed.limit_weight * excursion
    _add_comfort_subgradient(grad, postures, worst, closed.comfort_weight)
    return cost, grad, np.sqrt(squared)


def posture_cost(
    closed: ClosedForm,
    postures: np.ndarray,
    starts: np.ndarray,
    goals: np.ndarray,
    reach_weight: float,
    gradient: bool,
    position: np.ndarray | None = None,
) -> CostAndGradient:
    """Cost (eq. 3) of minimum-effort reaches ending in ``postures`` ``(..., H, N)``.

    ``starts``/``goals`` broadcast as ``(..., 1, N)``/``(..., 1, p)``. The joint-limit
    term is taken on the posture: a minimum-effort move from a start inside the limits
    stays between start and posture, so the posture alone decides it. Returns the cost
    ``(..., H)``, its gradient with respect to the postures (or None) and the distance.
    ``position``: where the postures put the end-effector ``(..., H, p)``, when the
    caller has it (without the gradient; else the arm's forward kinematics computes it).
    """
    dtype = postures.dtype
    move = postures - starts
    move_cost = closed.move_cost.astype(dtype)
    effort = (move * move) @ move_cost
    effort_gradient = 2.0 * move * move_cost if gradient else None
    cost, grad, distance = _final_posture_cost(
        closed, postures, goals, reach_weight, gradient, effort, effort_gradient, position
    )
    return cost, None if grad is None else grad.astype(dtype, copy=False), distance


def theta_cost(
    closed: ClosedForm,
    thetas: np.ndarray,
    starts: np.ndarray,
    goals: np.ndarray,
    reach_weight: float,
    gradient: bool,
) -> CostAndGradient:
    """Cost (eq. 3) of ``thetas`` ``(..., H, B, N)`` and its gradient (same shape).

    Without a joint-limit term: refused when the cost has one (:attr:`ClosedForm.limits`).
    """
    if closed.limits is not None:
        raise ConfigurationError(
            "the theta-output cost has no joint-limit term: use output='posture' for an "
            f"arm with position limits ({closed.arm.spec}) or limit_weight=0"
        )
    n, b = closed.n, closed.b
    lead = thetas.shape[:-2]
    fused = closed.fused.astype(thetas.dtype)
    flat = thetas.reshape(-1, b * n) @ fused
    displacement = flat[:, :n].reshape(*lead, n)
    acceleration = flat[:, n:]
    postures = starts + displacement
    effort = np.einsum("ij,ij->i", acceleration, acceleration).reshape(lead)
    cost, grad_q, distance = _final_posture_cost(
        closed, postures, goals, reach_weight, gradient, effort, None
    )
    if grad_q is None:
        return cost, None, distance
    grad_flat = np.concatenate([grad_q.reshape(-1, n), 2.0 * acceleration], axis=1) @ fused.T
    return cost, grad_flat.reshape(thetas.shape).astype(thetas.dtype, copy=False), distance


__all__ = ["ClosedForm", "CostAndGradient", "posture_cost", "theta_cost"]

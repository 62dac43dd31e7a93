"""The reach task: one arm, a start configuration and a goal (or a batch of them).

A :class:`ReachTask` turns policy parameters ``theta`` of shape ``(B, N)`` into the
final configuration, the final end-effector position and the cost of eq. 1-3. All
methods are batched: ``thetas`` of shape ``(*task_shape, *sample_shape, B, N)``
give results of shape ``(*task_shape, *sample_shape)``, where ``task_shape`` is the
batch shape of the goals/starts (``()`` for a single task).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cached_property
from typing import Any

import numpy as np

from rtla._validate import finite_array
from rtla.arms.base import Arm
from rtla.closed_form_cost import BLOCK, ClosedFormCost
from rtla.cost import (
    acceleration_cost,
    comfort_cost,
    joint_weights,
    kinetic_limit_cost,
    limit_cost,
    reach_cost,
    rest_cost,
)
from rtla.errors import ConfigurationError
from rtla.reach_settings import ReachSettings
from rtla.rollout.base import Rollout, Trajectory
from rtla.rollout.kinematic import ClosedFormRollout, SteppedRollout


class ReachTask:
    """Reach from ``start`` (at rest) to ``goal`` within the duration T.

    Parameters
    ----------
    arm
        The arm model (e.g. :class:`rtla.PlanarArm`).
    goal
        Goal position(s) in the world frame, shape ``(p,)`` or ``(*task_shape, p)``.
    start
        Start configuration(s) in rad, shape ``(N,)`` or ``(*task_shape, N)``;
        ``None`` for the arm's default start.
    rollout
        How to execute a policy; the exact kinematic closed form by default.
    **settings
        Fields of :class:`ReachSettings` (``n_basis``, ``duration``, ``dt``,
        ``reach_weight``, ``radius``, ...); unknown names raise ``ValueError``.

    Examples
    --------
    >>> import rtla
    >>> task = rtla.ReachTask(rtla.arm_from_spec("planar:0.5,0.3,0.2"), goal=(0.4, 0.5))
    >>> task.cost(np.zeros((task.n_basis, 3))).round(3)  # stretched arm, 0.78 m away
    np.float64(6100.0)
    """

    def __init__(
        self,
        arm: Arm,
        goal: Any,
        start: Any = None,
        *,
        rollout: Rollout | None = None,
        settings: ReachSettings | None = None,
        **kwargs: Any,
    ) -> None:
        if settings is not None and kwargs:
            raise ConfigurationError("give either settings= or keyword settings, not both")
        self.settings = settings if settings is not None else ReachSettings.from_kwargs(**kwargs)
        self.arm = arm
        goal = finite_array(goal, "goal", last_dim=arm.dim)
        start = arm.default_start() if start is None else start
        start = finite_array(start, "start", last_dim=arm.n_joints)
        try:
            self.task_shape = np.broadcast_shapes(goal.shape[:-1], start.shape[:-1])
        except ValueError:
            raise ConfigurationError(
                f"goal batch {goal.shape[:-1]} and start batch {start.shape[:-1]} do not match"
            ) from None
        if not self.settings.allow_unreachable:
            outside = np.asarray(arm.distance_outside(goal))
            if np.any(outside > 0):
                worst = int(np.argmax(outside.reshape(-1)))
                bad = goal.reshape(-1, arm.dim)[worst]
                raise ConfigurationError(
                    f"goal {np.round(bad, 6).tolist()} is {outside.reshape(-1)[worst]:.4g} m "
                    f"outside the reachable set of {arm.spec} (allow_unreachable / "
                    "--allow-unreachable to optimise anyway)"
                )
        self.goal = goal
        self.start = start
        self.basis = self.settings.basis()
        self.weights = self.settings.cost_weights()
        self.rollout = rollout if rollout is not None else ClosedFormRollout(self.basis)
        self.radius = self.settings.convergence_radius(arm)
        self.limits = self._joint_limits(arm, start)
        self.kinetic_bounds = self._kinetic_bounds(arm)
        self.path_cost = self._collision_term(arm)

    def _collision_term(self, arm: Arm) -> Callable[[np.ndarray], np.ndarray] | None:
        """The self-collision cost of whole paths when ``collision_weight > 0`` and the
        arm has collision geometry, else ``None``."""
        if self.settings.collision_weight == 0:
            return None
        from rtla.collision.terms import collision_cost_term

        return collision_cost_term(arm, weight=self.settings.collision_weight)

    def _kinetic_bounds(self, arm: Arm) -> dict[str, np.ndarray]:
        """``{kind: (N,) bound}`` of the velocity/acceleration/jerk limits the settings
        charge (``limit_kinds``) and the arm has, with k_L > 0."""
        if self.weights.limit_weight == 0:
            return {}
        return {
            kind: np.array(getattr(arm.limits, kind), dtype=float)
            for kind in self.settings.limit_kinds
            if kind != "position" and arm.limits.has(kind)
        }

    def _joint_limits(self, arm: Arm, start: np.ndarray) -> np.ndarray | None:
        """The arm's ``(N, 2)`` joint limits if it has finite ones and k_L > 0, else None;
        a start outside them is an error."""
        limits = arm.joint_limits
        if limits is None or not np.any(np.isfinite(limits)) or self.weights.limit_weight == 0:
            return None
        limits = np.asarray(limits, dtype=float)
        rows = np.asarray(start, dtype=float).reshape(-1, arm.n_joints)
        outside = (rows < limits[:, 0] - 1e-9) | (rows > limits[:, 1] + 1e-9)
        if np.any(outside):
            row, joint = (int(i) for i in np.argwhere(outside)[0])
            raise ConfigurationError(
                f"start joint {joint + 1} = {rows[row, joint]:.4g} is outside its limits "
                f"[{limits[joint, 0]:.4g}, {limits[joint, 1]:.4g}] of {arm.spec}"
            )
        return limits

    # ------------------------------------------------------------------ shape
    @property
    def n_basis(self) -> int:
        """Number B of basis functions per joint."""
        return self.basis.n_basis

    @property
    def n_joints(self) -> int:
        """Number N of joints."""
        return self.arm.n_joints

    @property
    def theta_shape(self) -> tuple[int, int]:
        """Shape ``(B, N)`` of one policy's parameters."""
        return (self.n_basis, self.n_joints)

    def __repr__(self) -> str:
        shape = f", tasks={self.task_shape}" if self.task_shape else ""
        return f"ReachTask(arm={self.arm.spec!r}, goal={self.goal.tolist()}{shape})"

    def subset(self, index: Any) -> ReachTask:
        """The tasks ``index`` selects (batched tasks only), same settings and roll-out."""
        goal = np.broadcast_to(self.goal, (*self.task_shape, self.arm.dim))[index]
        start = np.broadcast_to(self.start, (*self.task_shape, self.n_joints))[index]
        self.prepare()  # build the cached matrices once, for every subset
        sub = object.__new__(type(self))  # a subclass stays itself (its own costs)
        sub.__dict__.update(self.__dict__)  # settings, basis, roll-out and cached matrices
        sub.goal, sub.start = goal, start
        sub.task_shape = np.broadcast_shapes(goal.shape[:-1], start.shape[:-1])
        return sub

    # ------------------------------------------------------------ evaluation
    def _check_thetas(self, thetas: Any) -> np.ndarray:
        thetas = np.asarray(thetas, dtype=float)
        if thetas.shape[-2:] != self.theta_shape:
            raise ConfigurationError(
                f"thetas must end in shape (B, N) = {self.theta_shape}, got {thetas.shape}"
            )
        lead = thetas.shape[:-2]
        if lead[: len(self.task_shape)] != self.task_shape:
            raise ConfigurationError(
                f"thetas {thetas.shape} must start with the task shape {self.task_shape}"
            )
        return thetas

    def _expand(self, array: np.ndarray, thetas: np.ndarray) -> np.ndarray:
        """Insert sample axes after the task axes of goal/start."""
        extra = thetas.ndim - 2 - len(self.task_shape)
        batch = array.shape[:-1]
        return array.reshape(*batch, *([1] * extra), array.shape[-1]) if batch else array

    @cached_property
    def closed_form(self) -> ClosedFormCost | None:
        """The batched closed-form cost (:class:`rtla.closed_form_cost.ClosedFormCost`)
        when the roll-out is the kinematic closed form, else ``None``."""
        if not isinstance(self.rollout, ClosedFormRollout):
            return None
        return ClosedFormCost(
            self.rollout,
            self.weights,
            self.n_joints,
            self.limits,
            self.kinetic_bounds,
            self.path_cost,
        )

    def prepare(self) -> ReachTask:
        """Build the cached closed-form matrices now, so that every :meth:`subset` and
        :meth:`as_batch` view (and a forked worker) shares them; returns ``self``."""
        if self.closed_form is not None:
            self.closed_form.prepare()
        return self

    @property
    def closed_form_matrix(self) -> np.ndarray | None:
        """``(B N, N + B N)`` matrix mapping theta flattened as ``(B, N)`` to
        ``[q(T) - q0, square-root-weighted accelerations]`` (the sum of squares of the
        latter is the acceleration cost); None when the roll-out is not the closed form."""
        if self.closed_form is None:
            return None
        return self.closed_form.matrix[:, : self.n_joints * (1 + self.n_basis)]

    def as_batch(self) -> ReachTask:
        """This task as a batch: a single task becomes a batch of one task (same
        settings, roll-out and cached matrices); a batch is returned as it is."""
        if self.task_shape:
            return self
        self.prepare()
        batch = object.__new__(type(self))  # a subclass keeps its own costs
        batch.__dict__.update(self.__dict__)
        batch.goal = self.goal[None]
        batch.start = self.start[None]
        batch.task_shape = (1,)
        return batch

    def evaluate(self, thetas: Any) -> dict[str, np.ndarray]:
        """Everything about the roll-outs of ``thetas`` in one pass.

        Returns
        -------
        dict
            ``cost`` (eq. 3, plus the limit terms for arms with limits and the rest
            term when ``rest_weight > 0``), ``reach``, ``comfort``, ``acceleration``,
            ``limits`` and ``rest`` cost terms,
            ``distance`` (m), each of shape ``(...)``, and ``final_configuration``
            ``(..., N)`` and ``final_position`` ``(..., p)``.
        """
        thetas = self._check_thetas(thetas)
        start = self._expand(self.start, thetas)
        goal = self._expand(self.goal, thetas)
        if self.closed_form is not None:
            return self.closed_form.evaluate(self.arm, thetas, start, goal)
        n = self.n_joints
        trajectory = None
        if (
            self.limits is not None
            or self.kinetic_bounds
            or self.weights.rest_weight > 0
            or self.path_cost is not None
        ):
            trajectory = self.rollout.trajectory(thetas, start)  # a simulator runs once
            final_q = trajectory.q[..., -1, :]
        else:
            final_q = self.rollout.final_configuration(thetas, start)
        acceleration = self.weights.acceleration_weight * self.rollout.weighted_square_acceleration(
            thetas, joint_weights(n)
        )
        final_position = self.arm.forward(final_q)
        squared = np.sum((final_position - goal) ** 2, axis=-1)
        reach = self.weights.reach_weight * squared
        comfort = comfort_cost(final_q, self.weights)
        limits = np.zeros_like(reach)
        rest = np.zeros_like(reach)
        if trajectory is not None:
            limits = self._trajectory_limit_cost(trajectory, thetas)
            rest = rest_cost(trajectory.qd[..., -1, :], self.weights)
        return {
            "cost": reach + comfort + acceleration + limits + rest,
            "rest": rest,
            "reach": reach,
            "comfort": comfort,
            "acceleration": acceleration,
            "limits": limits,
            "distance": np.sqrt(squared),
            "final_configuration": final_q,
            "final_position": final_position,
        }

    def evaluate_brief(self, thetas: Any) -> dict[str, np.ndarray]:
        """:meth:`evaluate` reduced to what :func:`rtla.solve` reads per update: at least
        ``cost``, ``distance``, ``final_configuration`` and ``final_position`` (the
        same values; the last two may be views). A subclass with its own
        :meth:`evaluate` gets that one."""
        if self.closed_form is None or type(self).evaluate is not ReachTask.evaluate:
            return self.evaluate(thetas)
        thetas = self._check_thetas(thetas)
        start, goal = self._expand(self.start, thetas), self._expand(self.goal, thetas)
        return self.closed_form.evaluate(self.arm, thetas, start, goal, components=False)

    def brief_evaluator(
        self, sample_shape: tuple[int, ...]
    ) -> Callable[[np.ndarray], dict[str, np.ndarray]]:
        """:meth:`evaluate_brief` for thetas of shape ``(*task_shape, *sample_shape, B,
        N)`` only, with start and goal laid out once for every call (what
        :func:`rtla.solve` calls every update); the same values."""
        lead = (*self.task_shape, *sample_shape)
        tasks, samples = math.prod(self.task_shape), math.prod(sample_shape)
        closed_form = self.closed_form
        if (
            closed_form is None
            or type(self).evaluate is not ReachTask.evaluate
            or tasks * samples > BLOCK
        ):
            return self.evaluate_brief

        def rows(array: np.ndarray) -> np.ndarray:  # (..., k) -> (k, S), one column per theta
            k = array.shape[-1]
            if array.ndim > 1 and array.shape[:-1] != self.task_shape:
                array = np.broadcast_to(array, (*self.task_shape, k))
            out = np.empty((k, tasks, samples))
            out[...] = array.reshape(-1, k).T[:, :, None]
            return out.reshape(k, tasks * samples)

        start, goal = rows(self.start), rows(self.goal)
        start_rows = start if start.any() else None  # from zeros: nothing to add
        arm, shape = self.arm, (*lead, *self.theta_shape)

        def evaluate(thetas: np.ndarray) -> dict[str, np.ndarray]:
            if thetas.shape != shape:
                raise ConfigurationError(f"thetas must have shape {shape}, got {thetas.shape}")
            return closed_form.evaluate_rows(arm, thetas, start_rows, goal)

        return evaluate

    def _trajectory_limit_cost(self, trajectory: Trajectory, thetas: np.ndarray) -> np.ndarray:
        """The limit terms from a trajectory (the simulated velocities and accelerations,
        the planned jerk)."""
        total = np.zeros(trajectory.q.shape[:-2])
        if self.limits is not None:
            total = total + limit_cost(trajectory.q, self.limits, self.weights)
        values = {
            "velocity": lambda: trajectory.qd[..., 1:, :],
            "acceleration": lambda: trajectory.qdd,
            "jerk": lambda: self.basis.rate_matrix @ thetas,
        }
        for kind, bound in self.kinetic_bounds.items():
            total = total + kinetic_limit_cost(values[kind](), bound, self.weights)
        if self.path_cost is not None:
            total = total + self.path_cost(trajectory.q)
        return total

    def cost(self, thetas: Any) -> np.ndarray:
        """Total cost J of eq. 3 for each theta, shape ``(...)``."""
        return self.evaluate(thetas)["cost"]

    def final_configuration(self, thetas: Any) -> np.ndarray:
        """``q(T)``, shape ``(..., N)``."""
        thetas = self._check_thetas(thetas)
        return self.rollout.final_configuration(thetas, self._expand(self.start, thetas))

    def final_position(self, thetas: Any) -> np.ndarray:
        """End-effector position at T in the world frame, shape ``(..., p)``."""
        return self.arm.forward(self.final_configuration(thetas))

    def distance(self, thetas: Any) -> np.ndarray:
        """``||p(T) - p_goal||`` in metres, shape ``(...)``."""
        thetas = self._check_thetas(thetas)
        goal = self._expand(self.goal, thetas)
        return np.linalg.norm(self.final_position(thetas) - goal, axis=-1)

    def success(self, thetas: Any) -> np.ndarray:
        """Task completion ``||p(T) - p_goal|| < R_c``, shape ``(...)``."""
        return self.distance(thetas) < self.radius

    def trajectory(self, theta: Any) -> Trajectory:
        """The roll-out of ``theta`` on the time grid (t, q, qd, qdd)."""
        thetas = self._check_thetas(theta)
        return self.rollout.trajectory(thetas, self._expand(self.start, thetas))

    def reference_cost(self, thetas: Any) -> np.ndarray:
        """Cost of eq. 1-3 from a stepped trajectory (slow; the reference for tests)."""
        thetas = self._check_thetas(thetas)
        trajectory = SteppedRollout(self.basis).trajectory(thetas, self._expand(self.start, thetas))
        final_q = trajectory.final_configuration
        final_position = self.arm.forward(final_q)
        total = (
            reach_cost(final_position, self._expand(self.goal, thetas), self.weights)
            + comfort_cost(final_q, self.weights)
            + acceleration_cost(trajectory.qdd, self.basis.step, self.weights)
        )
        total = total + self._trajectory_limit_cost(trajectory, thetas)
        return total + rest_cost(trajectory.qd[..., -1, :], self.weights)

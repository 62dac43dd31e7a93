"""The task cost of a kinematic roll-out in closed form, for a whole batch at once.

With the semi-implicit Euler roll-out from rest, ``q(T) - q0`` is linear in theta and
the weighted acceleration cost is a quadratic form (:mod:`rtla.rollout.kinematic`).
:class:`ClosedFormCost` stacks both into one matrix, so a block of S samples costs one
``(n + BN) x BN`` by ``BN x S`` product plus one forward-kinematics call on the final
configurations; position limits along the whole movement add a second product with
the position matrix of the roll-out. :class:`rtla.ReachTask` uses it whenever its
roll-out is the kinematic closed form.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cached_property
from typing import Any

import numpy as np

from rtla.arms.base import Arm
from rtla.cost import CostWeights, joint_weights
from rtla.rollout.kinematic import ClosedFormRollout

#: Samples per block in the closed-form evaluation (temporaries of a block stay in cache).
BLOCK = 8192

#: The time matrices ``(K, B)`` of the kinetic quantities (values = matrix @ theta).
KINETIC_MATRICES = {
    "velocity": lambda rollout: rollout.velocity_matrix[1:],
    "acceleration": lambda rollout: rollout.basis.matrix,
    "jerk": lambda rollout: rollout.basis.rate_matrix,
}


def columns(array: np.ndarray, lead: tuple[int, ...]) -> np.ndarray:
    """``array`` ``(..., k)``, broadcastable to ``(*lead, k)``, as a view ``(k, ...)``
    broadcastable to ``(k, *lead)`` (start and goal against a block's rows)."""
    pad = len(lead) + 1 - array.ndim
    aligned = array.reshape((1,) * pad + array.shape)
    return aligned.transpose(-1, *range(aligned.ndim - 1))


def _flat(thetas: np.ndarray, n_joints: int) -> tuple[np.ndarray, int, tuple[int, ...]]:
    """``thetas`` ``(*lead, B, N)`` as ``(S, BN)`` rows without a copy when possible,
    with its layout (0: theta as (B, N); 1: as (N, B), e.g. PI^BB's samples) and lead."""
    lead = thetas.shape[:-2]
    total = math.prod(lead)
    swapped = thetas.swapaxes(-1, -2)
    if swapped.flags.c_contiguous and not thetas.flags.c_contiguous:
        # joint-major memory (e.g. PI^BB samples): use it as is, no copy
        return swapped.reshape(total, thetas.shape[-2] * n_joints), 1, lead
    return thetas.reshape(total, thetas.shape[-2] * n_joints), 0, lead


def _joint_major(matrix: np.ndarray, n_basis: int, n_joints: int) -> np.ndarray:
    """Rows of a matrix over theta flattened as (B, N) reordered for theta as (N, B)."""
    reordered = matrix.reshape(n_basis, n_joints, -1).transpose(1, 0, 2)
    return np.ascontiguousarray(reordered.reshape(n_basis * n_joints, -1))


class ClosedFormCost:
    """Costs of eq. 1-3 (and the joint-limit and rest terms) of kinematic roll-outs.

    Parameters
    ----------
    rollout
        The closed-form roll-out (its basis fixes B, T and dt).
    weights
        The cost weights.
    n_joints
        N.
    position_limits
        ``(N, 2)`` position limits charged along the movement, or ``None``.
    kinetic_bounds
        ``{kind: (N,) bound}`` of the velocity, acceleration and jerk limits charged
        along the movement (relative excess, :func:`rtla.cost.kinetic_limit_cost`).
    path_cost
        A cost of whole paths ``(b, M + 1, N) -> (b,)`` added to the limit term (the
        self-collision term, :func:`rtla.collision.collision_cost_term`), or ``None``.
    """

    def __init__(
        self,
        rollout: ClosedFormRollout,
        weights: CostWeights,
        n_joints: int,
        position_limits: np.ndarray | None = None,
        kinetic_bounds: dict[str, np.ndarray] | None = None,
        path_cost: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.rollout = rollout
        self.weights = weights
        self.n_joints = n_joints
        self.n_basis = rollout.basis.n_basis
        self.position_limits = position_limits
        self.kinetic_bounds = dict(kinetic_bounds or {})
        self.path_cost = path_cost
        unknown = set(self.kinetic_bounds) - set(KINETIC_MATRICES)
        if unknown:
            raise ValueError(f"unknown kinetic limit kinds {sorted(unknown)}")

    @cached_property
    def matrix(self) -> np.ndarray:
        """``(BN, N + BN)`` matrix mapping theta flattened as (B, N) to ``[q(T) - q0,
        square-root-weighted accelerations]``: the sum of squares of the second part
        is the acceleration cost."""
        gram = self.rollout.gram
        values, vectors = np.linalg.eigh(gram)
        root = (vectors * np.sqrt(np.clip(values, 0.0, None))).T  # root.T @ root = gram
        scale = np.sqrt(self.weights.acceleration_weight * joint_weights(self.n_joints))
        displacement = np.kron(self.rollout.final_vector[:, None], np.eye(self.n_joints))
        acceleration = np.kron(root.T, np.diag(scale))
        blocks = [displacement, acceleration]
        if self.weights.rest_weight > 0:  # sqrt(k_R) q'(T): its sum of squares is the rest term
            final_velocity = self.rollout.velocity_matrix[-1]
            blocks.append(
                np.sqrt(self.weights.rest_weight)
                * np.kron(final_velocity[:, None], np.eye(self.n_joints))
            )
        return np.ascontiguousarray(np.hstack(blocks))

    @cached_property
    def matrix_joint_major(self) -> np.ndarray:
        """:attr:`matrix` with its rows for theta flattened as (N, B) (PI^BB's layout)."""
        return _joint_major(self.matrix, self.n_basis, self.n_joints)

    @cached_property
    def position_matrix(self) -> np.ndarray | None:
        """``(BN, M N)`` matrix mapping theta (B, N) to ``q(t_k) - q0`` for k = 1..M,
        joint fastest, or ``None`` without position limits."""
        if self.position_limits is None:
            return None
        positions = self.rollout.position_matrix[1:]  # (M, B)
        return np.ascontiguousarray(np.kron(positions.T, np.eye(self.n_joints)))

    @cached_property
    def position_matrix_joint_major(self) -> np.ndarray | None:
        """:attr:`position_matrix` with its rows for theta flattened as (N, B)."""
        matrix = self.position_matrix
        return None if matrix is None else _joint_major(matrix, self.n_basis, self.n_joints)

    @cached_property
    def kinetic_matrices(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """``{kind: (matrix, joint-major matrix)}`` mapping theta to the kind's values on
        the time grid, ``(BN, K N)`` joint fastest, for every charged kinetic limit."""
        matrices = {}
        for kind in self.kinetic_bounds:
            time_matrix = KINETIC_MATRICES[kind](self.rollout)  # (K, B)
            matrix = np.ascontiguousarray(np.kron(time_matrix.T, np.eye(self.n_joints)))
            matrices[kind] = (matrix, _joint_major(matrix, self.n_basis, self.n_joints))
        return matrices

    def prepare(self) -> None:
        """Build every cached matrix now (before the object is shared or copied)."""
        self.matrix_joint_major  # noqa: B018
        self.position_matrix_joint_major  # noqa: B018
        self.kinetic_matrices  # noqa: B018

    def evaluate(
        self,
        arm: Arm,
        thetas: np.ndarray,
        start: np.ndarray,
        goal: np.ndarray,
        *,
        components: bool = True,
    ) -> dict[str, np.ndarray]:
        """The cost terms of ``thetas`` ``(..., B, N)`` from ``start`` to ``goal``
        (broadcast to ``(..., N)`` and ``(..., p)``), in blocks with samples along rows.
        ``components=False`` returns only ``cost``, ``distance``, ``final_configuration``
        and ``final_position`` (the last two may be read-only-in-spirit views), which is
        all that :func:`rtla.solve` reads per update.

        One GEMM per block gives ``q(T) - q0`` and the square-root-weighted
        accelerations of every sample as the ROWS of an ``(n + BN, block)`` array, so
        the reductions over joints (cumulative angles, largest angle, sum of squares)
        are operations between long rows rather than over a short last axis. Blocks
        of :data:`BLOCK` samples keep the temporaries in cache.
        """
        n, dim = self.n_joints, arm.dim
        flat, layout, lead = _flat(thetas, n)
        total = flat.shape[0]
        if total <= BLOCK:
            # One block (e.g. one PI^BB update): start and goal broadcast inside the
            # block's arithmetic instead of being copied out to one row per sample.
            terms = self._block(
                arm, flat, layout, lead, columns(start, lead), columns(goal, lead), components
            )
            return self._assemble(lead, n, dim, terms, components)
        starts = np.broadcast_to(start, (*lead, n)).reshape(total, n)
        goals = np.broadcast_to(goal, (*lead, dim)).reshape(total, dim)
        final_q = np.empty((total, n))
        final_position = np.empty((total, dim))
        squared, comfort, acceleration = np.empty(total), np.empty(total), np.empty(total)
        limits, collision, rest = np.zeros(total), np.zeros(total), np.zeros(total)
        for first in range(0, total, BLOCK):
            block = slice(first, min(first + BLOCK, total))
            size = block.stop - block.start
            terms = self._block(arm, flat[block], layout, (size,), starts[block].T, goals[block].T)
            final_q[block], final_position[block] = terms[0], terms[1]
            squared[block], comfort[block], acceleration[block] = terms[2:5]
            for whole, part in zip((limits, collision, rest), terms[5:], strict=True):
                if part is not None:
                    whole[block] = part
        terms = (final_q, final_position, squared, comfort, acceleration, limits, collision, rest)
        return self._assemble(lead, n, dim, terms, components)

    def evaluate_rows(
        self, arm: Arm, thetas: np.ndarray, start: np.ndarray | None, goal: np.ndarray
    ) -> dict[str, np.ndarray]:
        """:meth:`evaluate` with ``components=False`` of at most :data:`BLOCK` thetas
        ``(*lead, B, N)``, with ``start`` and ``goal`` given as rows ``(N, S)`` and
        ``(p, S)``, one column per theta (``start=None``: all zeros): what
        :func:`rtla.solve` calls every update, its rows laid out once (the same values
        as :meth:`evaluate`)."""
        n, weights = self.n_joints, self.weights
        lead = thetas.shape[:-2]
        swapped = thetas.swapaxes(-1, -2)
        if swapped.flags.c_contiguous and not thetas.flags.c_contiguous:  # as _flat
            flat, layout = swapped.reshape(-1, thetas.shape[-2] * n), 1
        else:
            flat, layout = thetas.reshape(-1, thetas.shape[-2] * n), 0
        if (
            not lead
            or self.position_limits is not None
            or self.kinetic_bounds
            or self.path_cost is not None
            or weights.rest_weight > 0
        ):
            terms = self._block(arm, flat, layout, (flat.shape[0],), start, goal, False)
            return self._assemble(lead, n, arm.dim, terms, False)
        # _block and _assemble of reach, comfort and accelerations alone, straight through
        rows = (self.matrix_joint_major if layout else self.matrix).T @ flat.T
        accelerations = rows[n:]
        np.square(accelerations, out=accelerations)
        q_rows = rows[:n]
        if start is not None:
            q_rows += start
        comfort = np.maximum.reduce(np.abs(q_rows), axis=0)
        if weights.comfort_weight != 1.0:  # x * 1.0 is x
            comfort *= weights.comfort_weight
        position_rows = arm.forward_columns(q_rows)  # (p, b)
        difference = position_rows - goal
        squared = np.add.reduce(np.square(difference, out=difference), axis=0)
        cost = weights.reach_weight * squared
        cost += comfort
        cost += np.add.reduce(accelerations, axis=0)
        return {
            "cost": cost.reshape(lead),
            "distance": np.sqrt(squared).reshape(lead),
            "final_configuration": q_rows.T.reshape(*lead, n),
            "final_position": position_rows.T.reshape(*lead, arm.dim),
        }

    def _assemble(
        self, lead: tuple[int, ...], n: int, dim: int, terms: tuple[Any, ...], components: bool
    ) -> dict[str, np.ndarray]:
        """The cost terms of :meth:`evaluate` from the raw terms of :meth:`_block`."""
        final_q, final_position, squared, comfort, acceleration, limits, collision, rest = terms
        weights = self.weights
        if weights.comfort_weight != 1.0:  # x * 1.0 is x
            comfort *= weights.comfort_weight
        reach = weights.reach_weight * squared
        if not components and limits is None and collision is None and rest is None:
            reach += comfort  # in place: reach is not returned
            reach += acceleration
            return {
                "cost": reach.reshape(lead) if lead else reach[0],
                "distance": np.sqrt(squared).reshape(lead) if lead else np.sqrt(squared[0]),
                "final_configuration": final_q.reshape(*lead, n),
                "final_position": final_position.reshape(*lead, dim),
            }
        total_cost = reach + comfort + acceleration
        total = total_cost.shape[0]
        if limits is None and collision is None:
            limits = np.zeros(total)  # no limit term: adding it would add exact zeros
        else:
            limits = np.zeros(total) if limits is None else limits
            limits *= weights.limit_weight
            if collision is not None:
                limits += collision
            total_cost += limits
        if rest is None:
            rest = np.zeros(total)
        elif self.weights.rest_weight > 0:
            total_cost += rest
        # one theta: numpy scalars (np.float64, a float), as numpy's own reductions give
        shaped = (lambda a: a.reshape(lead)) if lead else (lambda a: a[0])
        return {
            "cost": shaped(total_cost),
            "rest": shaped(rest),
            "reach": shaped(reach),
            "comfort": shaped(comfort),
            "acceleration": shaped(acceleration),
            "limits": shaped(limits),
            "distance": shaped(np.sqrt(squared)),
            "final_configuration": final_q.reshape(*lead, n),
            "final_position": final_position.reshape(*lead, dim),
        }

    def _block(
        self,
        arm: Arm,
        flat: np.ndarray,
        layout: int,
        lead: tuple[int, ...],
        start: np.ndarray | None,
        goal: np.ndarray,
        copy: bool = True,
    ) -> tuple[Any, ...]:
        """The raw terms of one block of ``b`` samples ``flat`` ``(b, BN)`` (samples of
        shape ``lead``; ``start`` and ``goal`` as :func:`columns`, broadcastable to
        ``(n, *lead)`` and ``(p, *lead)``, ``start=None`` for zeros): final
        configurations ``(b, n)`` and positions ``(b, p)``, the squared distances, the
        comfort angle, the acceleration cost, the limit terms without k_L (``None``
        without limits) and the rest term (``None`` without it)."""
        n, size = self.n_joints, flat.shape[0]
        fused = self.matrix_joint_major if layout else self.matrix
        rows = fused.T @ flat.T  # (n + BN [+ n], b)
        rest = None
        if self.weights.rest_weight > 0:
            rest = np.square(rows[n + self.n_basis * n :]).sum(axis=0)
            accelerations = rows[n : n + self.n_basis * n]
        else:
            accelerations = rows[n:]
        np.square(accelerations, out=accelerations)
        acceleration = np.add.reduce(accelerations, axis=0)
        q_rows = rows[:n]
        flat_lead = len(lead) == 1  # one sample axis: rows as they are, no reshapes
        if start is not None:  # None: a start of zeros, nothing to add
            q_by_sample = q_rows if flat_lead else q_rows.reshape(n, *lead)  # a view
            q_by_sample += start
        final_q = q_rows.T.copy() if copy else q_rows.T
        comfort = np.maximum.reduce(np.abs(q_rows), axis=0)
        limits = collision = None
        if self.position_limits is not None or self.kinetic_bounds or self.path_cost is not None:
            start_rows = np.broadcast_to(0.0 if start is None else start, (n, *lead))
            start_rows = start_rows.reshape(n, size)
            limits, collision = self._path_terms(flat, layout, start_rows)
        position_rows = arm.forward_columns(q_rows)  # (p, b)
        final_position = position_rows.T.copy() if copy else position_rows.T
        # the rows of (p - goal)^2 summed one after the other (x, then y, then z)
        difference = (position_rows if flat_lead else position_rows.reshape(arm.dim, *lead)) - goal
        squared = np.add.reduce(np.square(difference, out=difference), axis=0)
        return (
            final_q,
            final_position,
            squared if flat_lead else squared.reshape(size),
            comfort,
            acceleration,
            limits,
            collision,
            rest,
        )

    def _path_terms(
        self, flat: np.ndarray, layout: int, start_rows: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """The position- and kinetic-limit terms (without k_L) and the collision term
        (``None`` without one) along the whole movement of one block, each ``(b,)``;
        ``start_rows`` ``(n, b)``."""
        n, size = self.n_joints, flat.shape[0]
        limits = np.zeros(size)
        limit_matrix = self.position_matrix_joint_major if layout else self.position_matrix
        if limit_matrix is not None:
            limits = self._limit_rows(limit_matrix, flat, start_rows)
        for kind, matrices in self.kinetic_matrices.items():
            bound = self.kinetic_bounds[kind]
            values = (matrices[layout].T @ flat.T).reshape(-1, n, size)
            peak = np.abs(values).max(axis=0)  # (N, b)
            excess = np.maximum(peak / bound[:, None] - 1.0, 0.0)
            limits += np.square(excess).sum(axis=0)
        if self.path_cost is not None:
            positions = self.rollout.position_matrix  # (M + 1, B)
            theta_rows = flat.reshape(-1, self.n_basis, n)
            if layout == 1:
                theta_rows = flat.reshape(-1, n, self.n_basis).swapaxes(1, 2)
            path = np.einsum("kb,sbn->skn", positions, theta_rows) + start_rows.T[:, None]
            return limits, self.path_cost(path)
        return limits, None

    def _limit_rows(
        self, matrix: np.ndarray, flat: np.ndarray, start_rows: np.ndarray
    ) -> np.ndarray:
        """``sum_n v_n^2`` (no k_L) for one block of samples, ``(b,)``."""
        n = self.n_joints
        assert self.position_limits is not None
        q = (matrix.T @ flat.T).reshape(-1, n, flat.shape[0])  # (M, N, b)
        q += start_rows[None]
        beyond = np.maximum(
            q.max(axis=0) - self.position_limits[:, 1:2],
            self.position_limits[:, 0:1] - q.min(axis=0),
        )
        np.maximum(beyond, 0.0, out=beyond)
        return np.square(beyond).sum(axis=0)


__all__ = ["BLOCK", "KINETIC_MATRICES", "ClosedFormCost"]

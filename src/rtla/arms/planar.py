"""Planar serial arms with unconstrained revolute joints (specification sec. 2).

Convention: joint angle ``q[n]`` is relative to the previous link; ``q = 0`` is
the arm stretched along +x of the world frame W, whose origin is the base joint.
Angles are in radians, lengths in metres. The absolute orientation of link n is
``sum(q[:n+1])``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rtla.arms.base import Arm, JointLimits, check_joint_vector
from rtla.arms.description import ChainDescription, planar_description
from rtla.errors import ConfigurationError


class PlanarArm(Arm):
    """A planar arm of N links joined by unconstrained revolute joints.

    Parameters
    ----------
    link_lengths
        Lengths of the N links in metres, base first; each must be finite and > 0.
    name
        Optional name used in the spec (``"human"``...); defaults to the
        ``planar:L1,...`` form.
    limits
        Optional joint limits (the specification's planar arms have none, sec. 2).

    Examples
    --------
    >>> arm = PlanarArm([0.5, 0.3, 0.2])
    >>> arm.forward(np.zeros(3))
    array([1., 0.])
    >>> arm.reach
    1.0
    """

    dim = 2

    def __init__(
        self,
        link_lengths: Sequence[float] | np.ndarray,
        name: str | None = None,
        *,
        limits: JointLimits | None = None,
    ) -> None:
        try:
            lengths = np.asarray(link_lengths, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ConfigurationError(
                f"link lengths must be numbers, got {link_lengths!r}"
            ) from None
        if lengths.size == 0:
            raise ConfigurationError("a planar arm needs at least one link length")
        if not np.all(np.isfinite(lengths)) or np.any(lengths <= 0):
            raise ConfigurationError(
                f"link lengths must be finite and > 0 m, got {lengths.tolist()}"
            )
        self.link_lengths = lengths
        self.link_lengths.setflags(write=False)
        self.n_joints = int(lengths.size)
        self._name = name
        if limits is not None and limits.n_joints != self.n_joints:
            raise ConfigurationError(
                f"limits are for {limits.n_joints} joints, the arm has {self.n_joints}"
            )
        self._limits = limits

    @property
    def reach(self) -> float:
        """Total length of the arm, the outer radius of the reachable annulus (m)."""
        return float(self.link_lengths.sum())

    def reachable_annulus(self) -> tuple[float, float] | None:
        """Inner and outer radius of the reachable annulus (m); the inner one is 0 when
        the arm can fold onto its base. ``None`` when position limits restrict it."""
        if self.limits.has("position"):
            return None
        inner = float(max(0.0, 2.0 * self.link_lengths.max() - self.link_lengths.sum()))
        return inner, self.reach

    @property
    def inner_radius(self) -> float:
        """Inner radius of the reachable annulus of the free arm (m); 0 when the arm can
        fold onto its base."""
        return float(max(0.0, 2.0 * self.link_lengths.max() - self.link_lengths.sum()))

    def same_kinematics(self, other: Arm) -> bool:
        """Same link lengths (to 1e-12 relative), whatever the spec's spelling."""
        if self.spec == other.spec:
            return True
        if not isinstance(other, PlanarArm) or other.n_joints != self.n_joints:
            return False
        return bool(np.allclose(self.link_lengths, other.link_lengths, rtol=1e-12, atol=0.0))

    @property
    def spec(self) -> str:
        """Arm spec understood by :func:`rtla.arm_from_spec`."""
        if self._name is not None:
            return self._name
        return "planar:" + ",".join(f"{length:.12g}" for length in self.link_lengths)

    def __repr__(self) -> str:
        return f"PlanarArm({self.link_lengths.tolist()!r})"

    def default_start(self) -> np.ndarray:
        """All joints at zero: the arm stretched along +x."""
        return np.zeros(self.n_joints)

    def forward(self, q: np.ndarray) -> np.ndarray:
        """End-effector position in W.

        Parameters
        ----------
        q
            Joint angles, shape ``(..., N)``.

        Returns
        -------
        numpy.ndarray
            Positions, shape ``(..., 2)``.
        """
        absolute = np.cumsum(q, axis=-1)
        position = np.empty((*absolute.shape[:-1], 2))
        position[..., 0] = np.cos(absolute) @ self.link_lengths
        position[..., 1] = np.sin(absolute) @ self.link_lengths
        return position  # np.stack's values, without its overhead on small batches

    def forward_columns(self, q_columns: np.ndarray) -> np.ndarray:
        """End-effector positions of configurations stored as columns, ``(N, S) -> (2, S)``.

        The same sums as :meth:`forward`, accumulated over rows (long contiguous
        vectors), which is what the closed-form cost's blocks hold.
        """
        # add.accumulate sums the rows one after the other (no pairwise summation)
        absolute = np.add.accumulate(np.asarray(q_columns, dtype=float), axis=0)
        return np.array(
            [self.link_lengths @ np.cos(absolute), self.link_lengths @ np.sin(absolute)]
        )

    def forward_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position ``(..., 2)`` and its Jacobian ``(..., 2, N)``.

        Column n is the sum over the links from n on of ``l_i (-sin a_i, cos a_i)``,
        ``a_i`` the absolute angle of link i. float32 input is computed in float32 (the
        amortised model's training), anything else in float64.
        """
        q = np.asarray(q)
        if q.dtype != np.float32:
            q = check_joint_vector(q, self.n_joints, self.spec)
        elif q.shape[-1:] != (self.n_joints,):
            check_joint_vector(q, self.n_joints, self.spec)  # raises, naming the shape
        lengths = self.link_lengths.astype(q.dtype, copy=False)
        absolute = np.cumsum(q, axis=-1)
        x_terms = lengths * np.cos(absolute)
        y_terms = lengths * np.sin(absolute)
        x, y = x_terms.sum(axis=-1), y_terms.sum(axis=-1)
        # sums over the links from n on: the total less the links before n
        tail_x = x[..., None] - np.cumsum(x_terms, axis=-1) + x_terms
        tail_y = y[..., None] - np.cumsum(y_terms, axis=-1) + y_terms
        jacobian = np.empty((*q.shape[:-1], 2, self.n_joints), dtype=x_terms.dtype)
        np.negative(tail_y, out=jacobian[..., 0, :])
        jacobian[..., 1, :] = tail_x
        return np.stack([x, y], axis=-1), jacobian

    def chain_description(self) -> ChainDescription:
        """Revolute joints about z, link n along x of joint n's frame."""
        return planar_description(self.link_lengths)

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Base, joint and end-effector positions, shape ``(..., N+1, 2)``."""
        q = np.asarray(q, dtype=float)
        absolute = np.cumsum(q, axis=-1)
        steps = self.link_lengths[:, None] * np.stack([np.cos(absolute), np.sin(absolute)], -1)
        points = np.cumsum(steps, axis=-2)
        base = np.zeros((*q.shape[:-1], 1, 2))
        return np.concatenate([base, points], axis=-2)

    def distance_outside(self, goal: np.ndarray) -> np.ndarray:
        """Distance (m) by which ``goal`` lies outside the reachable annulus; 0 inside."""
        radius = np.linalg.norm(np.asarray(goal, dtype=float), axis=-1)
        return np.maximum(0.0, np.maximum(radius - self.reach, self.inner_radius - radius))

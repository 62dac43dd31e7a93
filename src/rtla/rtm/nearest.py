"""Nearest-neighbour reach task model: the baseline of spec sec. 6.

The model stores examples ``(point, start, theta)``: from ``start`` (at rest), the
roll-out of ``theta`` ends with the end-effector at ``point``. Goal babbling supplies
them -- the final mean of every solved task, and (hindsight) any roll-out, whose
reached point is by construction a solved example for reaching that point.

A query ``(goal, start)`` looks up the ``k`` nearest examples in the feature space
``[point / reach, start_weight * start]`` with a :class:`scipy.spatial.cKDTree`.

Start correction (on by default): the final configuration is linear in theta,
``q(T) = q_S + theta^T h``, so the neighbour's theta is shifted by the
least-acceleration change that makes the roll-out from the *query's* start end in the
neighbour's final configuration:

    theta = theta_nb + u (q_nb - q_S)^T,    u = Gram^-1 h / (h^T Gram^-1 h),

which minimises ``theta^T Gram theta`` (the acceleration cost) among all changes with
``delta^T h = q_nb - q_S``. With one neighbour the prediction then reaches exactly the
neighbour's point whatever the start; no inverse kinematics is involved, only the
linear roll-out map. With ``k > 1`` the corrected thetas are averaged with
inverse-distance weights.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from rtla._validate import finite_array, integer, positive
from rtla.arms.base import Arm
from rtla.errors import ConfigurationError
from rtla.rollout.kinematic import ClosedFormRollout
from rtla.rtm.base import ReachTaskModel, register_model
from rtla.task import ReachSettings


@register_model
class NearestNeighbourRTM(ReachTaskModel):
    """k-nearest-neighbour RTM over (goal, start) features.

    Parameters
    ----------
    arm, settings
        The arm and reach settings the examples were solved for.
    k
        Number of neighbours (1 by default: averaging thetas of different solution
        branches gives a theta that reaches neither).
    start_weight
        Weight of the start angles (per rad) relative to the goal coordinates
        (divided by the arm's reach) in the feature distance. ``None``: 0 with
        ``start_correction`` (the correction makes the start irrelevant for where
        the arm ends), 0.25 without.
    start_correction
        Shift each neighbour's theta so that it ends in the neighbour's final
        configuration from the query's start (see the module docstring).

    Examples
    --------
    >>> import rtla
    >>> arm = rtla.arm_from_spec("planar:0.5,0.3,0.2")
    >>> thetas = np.random.default_rng(0).normal(0, 5, (50, 5, 3))
    >>> task = rtla.ReachTask(arm, np.zeros(2), settings=rtla.ReachSettings(allow_unreachable=True))
    >>> points = task.final_position(thetas)
    >>> model = NearestNeighbourRTM(arm).fit(points, np.zeros((50, 3)), thetas)
    >>> bool(np.allclose(model.predict(points[7]), thetas[7]))
    True
    """

    kind = "nearest"

    def __init__(
        self,
        arm: Arm,
        settings: ReachSettings | None = None,
        *,
        k: int = 1,
        start_weight: float | None = None,
        start_correction: bool = True,
    ) -> None:
        super().__init__(arm, settings)
        self.k = integer(k, "k (neighbours)", minimum=1)
        if start_weight is None:
            start_weight = 0.0 if start_correction else 0.25
        self.start_weight = positive(start_weight, "start_weight", allow_zero=True)
        self.start_correction = bool(start_correction)
        rollout = ClosedFormRollout(self.settings.basis())
        #: Theta column per unit move of the final posture (``u`` with ``u^T h = 1``),
        #: used by the start correction.
        self.minimum_effort_profile = rollout.minimum_effort_profile
        self._h = rollout.final_vector
        self.points = np.empty((0, arm.dim))
        self.starts = np.empty((0, arm.n_joints))
        self.thetas = np.empty((0, *self.theta_shape))
        self._tree: cKDTree | None = None

    # ---------------------------------------------------------------- fitting
    def fit(self, points: Any, starts: Any, thetas: Any) -> NearestNeighbourRTM:
        """Store examples and build the search tree.

        Parameters
        ----------
        points
            ``(M, p)``: where the roll-out of each theta ends (or the goal it solved).
        starts
            ``(M, N)`` or ``(N,)``: the start of each example.
        thetas
            ``(M, B, N)``.
        """
        points = finite_array(points, "points", last_dim=self.arm.dim).reshape(-1, self.arm.dim)
        thetas = finite_array(thetas, "thetas").reshape(-1, *self.theta_shape)
        starts = finite_array(starts, "starts", last_dim=self.n_joints).reshape(-1, self.n_joints)
        starts = np.broadcast_to(starts, (points.shape[0], self.n_joints))
        if thetas.shape[0] != points.shape[0]:
            raise ConfigurationError(f"{points.shape[0]} points but {thetas.shape[0]} thetas")
        if points.shape[0] == 0:
            raise ConfigurationError("a nearest-neighbour model needs at least one example")
        self.points = np.ascontiguousarray(points)
        self.starts = np.ascontiguousarray(starts)
        self.thetas = np.ascontiguousarray(thetas)
        self._tree = cKDTree(self._features(self.points, self.starts))
        return self

    @property
    def is_fitted(self) -> bool:
        return self._tree is not None

    @property
    def n_examples(self) -> int:
        """Number M of stored examples."""
        return int(self.points.shape[0])

    def _features(self, points: np.ndarray, starts: np.ndarray) -> np.ndarray:
        scaled = points / self.arm.reach
        if self.start_weight == 0.0:
            return scaled
        return np.hstack([scaled, self.start_weight * starts])

    # ------------------------------------------------------------- predicting
    def neighbours(self, goals: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances and indices ``(G, k)`` of the nearest examples."""
        assert self._tree is not None
        k = min(self.k, self.n_examples)
        distance, index = self._tree.query(self._features(goals, starts), k=k)
        return distance.reshape(goals.shape[0], k), index.reshape(goals.shape[0], k)

    def _predict(self, goals: np.ndarray, starts: np.ndarray) -> np.ndarray:
        distance, index = self.neighbours(goals, starts)
        thetas = self.thetas[index]  # (G, k, B, N)
        if self.start_correction:
            # From the query's start, theta_nb ends at q_S + theta_nb^T h; the neighbour's
            # final configuration is s_nb + theta_nb^T h: the missing shift is s_nb - q_S.
            shift = self.starts[index] - starts[:, None, :]  # (G, k, N)
            thetas = thetas + self.minimum_effort_profile[:, None] * shift[:, :, None, :]
        if index.shape[1] == 1:
            return thetas[:, 0]
        exact = distance <= 1e-15
        inverse = 1.0 / np.maximum(distance, 1e-300)
        weights = np.where(exact.any(axis=1, keepdims=True), exact, inverse)
        weights = weights / weights.sum(axis=1, keepdims=True)
        return np.einsum("gk,gkbn->gbn", weights, thetas)

    # ------------------------------------------------------------ persistence
    def arrays(self) -> dict[str, np.ndarray]:
        return {"points": self.points, "starts": self.starts, "thetas": self.thetas}

    def config(self) -> dict[str, Any]:
        return {
            "k": self.k,
            "start_weight": self.start_weight,
            "start_correction": self.start_correction,
            "n_examples": self.n_examples,
        }

    @classmethod
    def from_config(
        cls,
        config: dict[str, Any],
        arrays: dict[str, np.ndarray],
        arm: Arm,
        settings: ReachSettings,
    ) -> NearestNeighbourRTM:
        model = cls(arm, settings, **cls._options_from_config(config))
        missing = sorted({"points", "starts", "thetas"} - set(arrays))
        if missing:
            raise ConfigurationError(f"{cls.kind} model file lacks array(s) {missing}")
        count = config.get("n_examples")
        if count is not None and count != len(arrays["points"]):
            raise ConfigurationError(
                f"{cls.kind} model: config says {count!r} examples, the arrays hold "
                f"{len(arrays['points'])}"
            )
        return model.fit(arrays["points"], arrays["starts"], arrays["thetas"])

    @classmethod
    def _options_from_config(cls, config: dict[str, Any]) -> dict[str, Any]:
        """Constructor options saved by :meth:`config` (subclasses add theirs)."""
        return {
            "k": int(config.get("k", 1)),
            "start_weight": float(config.get("start_weight", 0.0)),
            "start_correction": bool(config.get("start_correction", True)),
        }

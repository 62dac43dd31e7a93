"""The interface every arm model implements, and the limits an arm carries.

An arm is a kinematic model: forward kinematics from joint positions to the
end-effector position in the world frame W, batched over leading axes, plus what
the stages around the learner need to know about the robot without asking what
kind of arm it is: its joint limits (:class:`JointLimits`), its reachable set
(:meth:`Arm.reachable_annulus`, :meth:`Arm.distance_outside`,
:meth:`Arm.sampling_range`) and, for training reach task models on the task cost,
the Jacobian of the end-effector position (:meth:`Arm.forward_and_jacobian`). The
learner itself never uses a Jacobian to move the arm (no inverse kinematics,
specification sec. 2).

To add an arm type, subclass :class:`Arm` in one new module of :mod:`rtla.arms` and
give :func:`rtla.arm_from_spec` its spec (docs/architecture.md).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtla.arms.description import ChainDescription
from rtla.errors import ConfigurationError

#: The kinds of joint limit, in the order reports list them.
LIMIT_KINDS = ("position", "velocity", "acceleration", "jerk", "effort")

#: Units of each kind for revolute joints (prismatic: m instead of rad, N instead of N m).
LIMIT_UNITS = {
    "position": "rad",
    "velocity": "rad/s",
    "acceleration": "rad/s^2",
    "jerk": "rad/s^3",
    "effort": "N m",
}


def _bounds(values: Any, n_joints: int, kind: str) -> np.ndarray:
    """Symmetric bounds ``(N,)`` > 0 (``inf`` for none) from a scalar or N values."""
    if values is None:
        return np.full(n_joints, np.inf)
    try:
        array = np.array(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{kind} limits must be numbers, got {values!r}") from None
    if array.size == 1:
        array = np.full(n_joints, float(array[0]))
    if array.size != n_joints:
        raise ConfigurationError(
            f"{kind} limits: give one value or one per joint ({n_joints}), got {array.size}"
        )
    if np.any(np.isnan(array)) or np.any(array <= 0):
        raise ConfigurationError(f"{kind} limits must be > 0 (inf for none), got {array.tolist()}")
    return array


def _position_bounds(values: Any, n_joints: int) -> np.ndarray:
    if values is None:
        return np.tile([-np.inf, np.inf], (n_joints, 1))
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(f"position limits must be numbers, got {values!r}") from None
    if array.shape != (n_joints, 2):
        raise ConfigurationError(
            f"position limits must be one (lower, upper) pair per joint ({n_joints}), "
            f"got shape {array.shape}"
        )
    if np.any(np.isnan(array)) or np.any(array[:, 0] > array[:, 1]):
        raise ConfigurationError(
            f"position limits must be (lower <= upper) pairs, got {array.tolist()}"
        )
    return array


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Limits of every joint of an arm; ``inf`` (or ``-inf, inf``) where a joint has none.

    Parameters
    ----------
    position
        ``(N, 2)`` lower and upper joint positions (rad, or m for prismatic joints).
    velocity, acceleration, jerk, effort
        ``(N,)`` symmetric bounds on ``|q'|``, ``|q''|``, ``|q'''|`` and the joint
        torque ``|tau|`` (rad/s, rad/s^2, rad/s^3, N m); a scalar applies to every joint.

    Examples
    --------
    >>> limits = JointLimits.unlimited(2).replace(velocity=[2.0, 3.0])
    >>> limits.has("velocity"), limits.has("jerk")
    (True, False)
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    effort: np.ndarray
    n_joints: int = field(init=False)

    def __post_init__(self) -> None:
        n = int(np.shape(self.position)[0])
        object.__setattr__(self, "n_joints", n)
        object.__setattr__(self, "position", _position_bounds(self.position, n))
        for kind in LIMIT_KINDS[1:]:
            object.__setattr__(self, kind, _bounds(getattr(self, kind), n, kind))
        for kind in LIMIT_KINDS:
            getattr(self, kind).setflags(write=False)

    @classmethod
    def unlimited(cls, n_joints: int) -> JointLimits:
        """Limits of an arm whose joints have none (planar arms, spec sec. 2)."""
        return cls.build(n_joints)

    @classmethod
    def build(
        cls,
        n_joints: int,
        *,
        position: Any = None,
        velocity: Any = None,
        acceleration: Any = None,
        jerk: Any = None,
        effort: Any = None,
    ) -> JointLimits:
        """Limits from optional parts (``None``: no limit of that kind)."""
        return cls(
            _position_bounds(position, n_joints),
            _bounds(velocity, n_joints, "velocity"),
            _bounds(acceleration, n_joints, "acceleration"),
            _bounds(jerk, n_joints, "jerk"),
            _bounds(effort, n_joints, "effort"),
        )

    def has(self, kind: str) -> bool:
        """Whether any joint has a finite limit of ``kind`` (one of :data:`LIMIT_KINDS`)."""
        if kind not in LIMIT_KINDS:
            raise ConfigurationError(
                f"unknown limit kind {kind!r}; known: {', '.join(LIMIT_KINDS)}"
            )
        return bool(np.any(np.isfinite(getattr(self, kind))))

    def replace(self, **kinds: Any) -> JointLimits:
        """A copy with the given kinds replaced (``None`` removes a kind's limits)."""
        unknown = set(kinds) - set(LIMIT_KINDS)
        if unknown:
            raise ConfigurationError(
                f"unknown limit kind(s) {sorted(unknown)}; known: {', '.join(LIMIT_KINDS)}"
            )
        parts = {kind: getattr(self, kind) for kind in LIMIT_KINDS}
        parts.update(kinds)
        return JointLimits.build(self.n_joints, **parts)

    def to_dict(self) -> dict[str, list[Any]]:
        """JSON-ready form: ``null`` for an infinite bound."""

        def plain(array: np.ndarray) -> list[Any]:
            return [plain(row) if np.ndim(row) else _finite_or_none(row) for row in array]

        return {kind: plain(getattr(self, kind)) for kind in LIMIT_KINDS}

    @classmethod
    def from_dict(cls, data: dict[str, Any], n_joints: int) -> JointLimits:
        """Inverse of :meth:`to_dict` (``null`` -> no limit)."""

        def restore(value: Any, fill: float) -> Any:
            if value is None:
                return None
            array = np.array(value, dtype=object)
            array[array == None] = fill  # noqa: E711 -- element-wise on an object array
            return array.astype(float)

        position = restore(data.get("position"), np.nan)
        if position is not None:
            position = np.where(np.isnan(position), [[-np.inf, np.inf]], position)
        return cls.build(
            n_joints,
            position=position,
            **{kind: restore(data.get(kind), np.inf) for kind in LIMIT_KINDS[1:]},
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, JointLimits):
            return NotImplemented
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in LIMIT_KINDS)

    def __hash__(self) -> int:
        return hash(tuple(getattr(self, k).tobytes() for k in LIMIT_KINDS))


def _finite_or_none(value: Any) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


class Arm(ABC):
    """A kinematic arm model (the complete interface every arm implements).

    Attributes
    ----------
    n_joints : int
        Number of actuated joints N.
    dim : int
        Dimension p of the workspace (2 for planar arms, 3 for spatial ones).
    """

    n_joints: int
    dim: int
    _limits: JointLimits | None = None

    # --------------------------------------------------------------- identity
    @property
    @abstractmethod
    def spec(self) -> str:
        """The arm spec that rebuilds this arm with :func:`rtla.arm_from_spec`."""

    @property
    def name(self) -> str:
        """A readable name (the robot's, or the spec)."""
        return self.spec

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names, base first (the URDF's for URDF chains; ``q1..qN`` otherwise)."""
        return tuple(f"q{n + 1}" for n in range(self.n_joints))

    @property
    def urdf_source(self) -> tuple[str, str, str] | None:
        """``(urdf_path, base_link, tip_link)`` when the arm was read from a URDF (its
        dynamics and collision geometry come from there), else ``None``."""
        return None

    def same_kinematics(self, other: Arm) -> bool:
        """Whether ``other`` has the same kinematics (a model trained for one serves both)."""
        return self.spec == other.spec

    # ----------------------------------------------------------------- limits
    @property
    def limits(self) -> JointLimits:
        """Every joint limit of the arm (none by default)."""
        if self._limits is None:
            return JointLimits.unlimited(self.n_joints)
        return self._limits

    def with_limits(self, limits: JointLimits) -> Arm:
        """A copy of this arm with other limits (``--limits FILE``)."""
        if limits.n_joints != self.n_joints:
            raise ConfigurationError(
                f"limits are for {limits.n_joints} joints, {self.spec} has {self.n_joints}"
            )
        copy = object.__new__(type(self))
        copy.__dict__.update(self.__dict__)
        copy._limits = limits
        return copy

    @property
    def joint_limits(self) -> np.ndarray | None:
        """``(N, 2)`` position limits if any joint has a finite one, else ``None``."""
        limits = self.limits
        return limits.position if limits.has("position") else None

    def within_limits(self, q: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
        """Whether every joint of ``q`` (``(..., N)``) is within its position limits."""
        q = np.asarray(q, dtype=float)
        low, high = self.limits.position.T
        return np.all((q >= low - tolerance) & (q <= high + tolerance), axis=-1)

    def sampling_range(self) -> np.ndarray:
        """Per-joint range for sampling configurations, ``(N, 2)``: the position
        limits, with unlimited joints in ``[-pi, pi]``."""
        low, high = self.limits.position.T.copy()
        low = np.where(np.isfinite(low), low, -math.pi)
        high = np.where(np.isfinite(high), high, math.pi)
        return np.stack([low, high], axis=-1)

    # -------------------------------------------------------------- reach set
    @property
    @abstractmethod
    def reach(self) -> float:
        """Largest distance from the base to the end-effector, in metres."""

    def reachable_annulus(self) -> tuple[float, float] | None:
        """``(inner, outer)`` radii about the base when the reachable set is exactly
        that annulus (planar arms with free joints), else ``None`` (then goals are
        sampled by forward kinematics, :func:`rtla.sampling.sample_goals_fk`)."""
        return None

    @property
    def inner_radius(self) -> float:
        """Radius about the base inside which no goal is reachable (m); 0 if unknown."""
        annulus = self.reachable_annulus()
        return annulus[0] if annulus is not None else 0.0

    @abstractmethod
    def distance_outside(self, goal: np.ndarray) -> np.ndarray:
        """How far ``goal`` (``(..., p)``) lies outside the reachable set, 0 inside
        (a lower bound where the set is not known exactly)."""

    # ------------------------------------------------------------- kinematics
    @abstractmethod
    def default_start(self) -> np.ndarray:
        """The start configuration used when none is given, shape ``(N,)``."""

    @abstractmethod
    def forward(self, q: np.ndarray) -> np.ndarray:
        """End-effector position, ``(..., N) -> (..., p)``."""

    def forward_columns(self, q_columns: np.ndarray) -> np.ndarray:
        """Forward kinematics of configurations stored as columns, ``(N, S) -> (p, S)``
        (the layout of the closed-form cost's blocks; arms override it when they have
        a faster row-wise form)."""
        return np.ascontiguousarray(self.forward(np.asarray(q_columns).T).T)

    @abstractmethod
    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Positions of the base (or first joint), every joint and the end-effector,
        ``(..., N+1, p)``."""

    @abstractmethod
    def forward_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position ``(..., p)`` and its Jacobian ``dp/dq`` ``(..., p, N)``
        (used to train reach task models on the task cost, never to move the arm)."""

    def chain_description(self) -> ChainDescription | None:
        """The forward kinematics as a chain of z-axis joints and fixed transforms
        (:class:`rtla.arms.description.ChainDescription`), for code that writes the
        kinematics in another library (the torch trainer of the amortised model);
        ``None`` for an arm that is not such a chain (such code then uses
        :meth:`forward_and_jacobian`)."""
        return None


def check_joint_vector(q: np.ndarray, n_joints: int, what: str) -> np.ndarray:
    """``q`` as a float array whose last axis has ``n_joints`` entries."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (n_joints,):
        raise ConfigurationError(
            f"joint vector must end in {n_joints} values for {what}, got {q.shape}"
        )
    return q


__all__ = ["LIMIT_KINDS", "LIMIT_UNITS", "Arm", "JointLimits", "check_joint_vector"]

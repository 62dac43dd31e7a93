"""Everything that defines a reach besides arm, start and goal (:class:`ReachSettings`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from rtla._validate import positive, settings_from_kwargs
from rtla.arms.base import Arm
from rtla.cost import CostWeights
from rtla.errors import ConfigurationError
from rtla.policy import RBFBasis

#: Limit kinds that can enter the cost (linear in theta along the movement).
COST_LIMIT_KINDS = ("position", "velocity", "acceleration", "jerk")


@dataclass(frozen=True)
class ReachSettings:
    """Everything that defines a reach besides arm, start and goal.

    Parameters
    ----------
    n_basis
        Basis functions B per joint, see :class:`rtla.policy.RBFBasis`.
    duration
        Reach duration T in s.
    dt
        Integration step in s (T / dt steps).
    width
        Width w of the Gaussians in s; ``None`` for the spacing of their centres.
    reach_weight
        k_T of eq. 1, on the squared final distance in m^2.
    comfort_weight
        Factor on the comfort term max_n |q_n(T)| of eq. 1 (rad).
    acceleration_weight
        k_t of eq. 2, on the weighted squared accelerations.
    limit_weight
        k_L on the squared excursions beyond the joint limits (arms with limits).
    rest_weight
        k_R on the squared final velocity ||q'(T)||^2: 0 lets a reach end moving (as
        in the specification); > 0 makes it end at rest, as a robot must.
    collision_weight
        k_S on self-collision along the movement: the summed squared shortfall of
        every link pair's clearance below a margin, on a capsule proxy of the robot's
        collision meshes (:mod:`rtla.collision`; robots with collision geometry only).
        0 leaves it out (it makes a roll-out's cost about 30 times dearer).
    limit_kinds
        Which of the arm's limits enter the cost along the movement: position
        (always, with k_L > 0) and any of velocity, acceleration, jerk. Kinetic
        limits can instead be met exactly by time scaling (``--duration auto``).
    radius
        Convergence radius R_c in m; ``None`` for 1 % of the arm's reach.
    allow_unreachable
        Accept goals outside the reachable set (the optimiser then gets as close
        as it can); by default such a goal is an error.

    Notes
    -----
    See :class:`rtla.cost.CostWeights` for what the weights' defaults mean.
    """

    n_basis: int = 5
    duration: float = 0.5
    dt: float = 1.0 / 50.0
    width: float | None = None
    reach_weight: float = 1e4
    comfort_weight: float = 1.0
    acceleration_weight: float = 1e-5
    limit_weight: float = 1e4
    radius: float | None = None
    allow_unreachable: bool = False
    rest_weight: float = 0.0
    limit_kinds: tuple[str, ...] = ("position",)
    collision_weight: float = 0.0

    def __post_init__(self) -> None:
        positive(self.collision_weight, "collision_weight (k_S)", allow_zero=True)
        kinds = self.limit_kinds
        if isinstance(kinds, str):
            kinds = tuple(part.strip() for part in kinds.split(",") if part.strip())
        try:
            kinds = tuple(kinds)
        except TypeError:
            raise ConfigurationError(
                f"limit_kinds must be a list of names, got {kinds!r}"
            ) from None
        unknown = [kind for kind in kinds if kind not in COST_LIMIT_KINDS]
        if unknown:
            raise ConfigurationError(
                f"limit_kinds: unknown kind(s) {', '.join(map(str, unknown))}; "
                f"known: {', '.join(COST_LIMIT_KINDS)}"
            )
        if "position" not in kinds:
            raise ConfigurationError(
                "limit_kinds must include position (set limit_weight=0 to drop it)"
            )
        ordered = tuple(kind for kind in COST_LIMIT_KINDS if kind in kinds)
        object.__setattr__(self, "limit_kinds", ordered)
        self.basis()  # validates B, T, dt, width
        self.cost_weights()
        if self.radius is not None:
            positive(self.radius, "radius (R_c)")

    @classmethod
    def from_kwargs(cls, **settings: Any) -> ReachSettings:
        """Build from keyword arguments, naming any unknown one."""
        return settings_from_kwargs(cls, "reach", settings)

    def basis(self) -> RBFBasis:
        """The basis functions these settings describe."""
        return RBFBasis(self.n_basis, self.duration, self.dt, self.width)

    def cost_weights(self) -> CostWeights:
        """The cost weights these settings describe."""
        return CostWeights(
            self.reach_weight,
            self.comfort_weight,
            self.acceleration_weight,
            self.limit_weight,
            self.rest_weight,
        )

    def convergence_radius(self, arm: Arm) -> float:
        """R_c for ``arm`` (m)."""
        return float(self.radius) if self.radius is not None else 0.01 * arm.reach

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (for JSON metadata)."""
        data = asdict(self)
        data["limit_kinds"] = list(self.limit_kinds)
        return data


__all__ = ["COST_LIMIT_KINDS", "ReachSettings"]

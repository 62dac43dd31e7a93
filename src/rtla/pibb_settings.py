"""The settings of PI^BB and of the :func:`rtla.solve` loop around it (:class:`PIBBSettings`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from rtla._validate import choice, integer, positive, settings_from_kwargs
from rtla.errors import ConfigurationError

COVARIANCE_UPDATES = ("adapt", "decay", "fixed")
COVARIANCE_STRUCTURES = ("diagonal", "per_joint", "full")
#: Restarts of ``restarts=None`` for a task from scratch that charges position limits.
AUTO_RESTARTS = 9

#: Named sets of settings (:meth:`PIBBSettings.preset`, ``rtla reach --preset``), each
#: the fields it changes from the defaults. ``"default"``: the class defaults (those of
#: the published figures). ``"fast"``: for a quick single reach from scratch, fewer
#: roll-outs to R_c for the same budget of 2,000 roll-outs: K = 10 roll-outs per update
#: (200 updates), a wide initial exploration (covariance 20 I, ceiling 40) that the
#: covariance adaptation narrows within a few updates, and no restarts on robots with
#: position limits (fewer roll-outs, at the price of a goal caught in a local minimum
#: now and then). benchmarks/results/peers.md measures both against CMA-ES.
PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    "fast": {
        "updates": 200,
        "rollouts": 10,
        "initial_covariance": 20.0,
        "max_eigenvalue": 40.0,
        "restarts": 0,
    },
}


@dataclass(frozen=True)
class PIBBSettings:
    """Settings of PI^BB and of the :func:`rtla.solve` loop around it.

    Parameters
    ----------
    updates
        Largest number of updates.
    rollouts
        Roll-outs K per update, >= 2 (including the mean when ``include_mean``).
    eliteness
        h in the cost-to-weight mapping, >= 0 (0 gives plain averaging).
    covariance
        ``"adapt"`` (reward-weighted), ``"decay"`` (multiply by ``decay``) or ``"fixed"``.
    decay
        Factor per update for ``covariance="decay"``, in (0, 1].
    structure
        ``"diagonal"``, ``"per_joint"`` or ``"full"``.
    initial_covariance
        The initial covariance is ``initial_covariance * I``.
    min_eigenvalue, min_relative_eigenvalue, max_eigenvalue
        Eigenvalue bounds (absolute floor, floor relative to the block's largest
        eigenvalue, ceiling). ``max_eigenvalue=inf`` and floors of 0 disable them.
    final_min_eigenvalue
        ``None`` keeps the absolute floor ``min_eigenvalue`` throughout; a number lets
        it decay log-linearly from ``min_eigenvalue`` (first update) to this value
        (last of ``updates``), so that exploration may shrink for precision once the
        mean is near its goal (the floor of 0.05 holds reaches to about 1-2 mm).
    include_mean
        Evaluate the current mean as the first of the K roll-outs.
    stop_on_success
        Stop a task as soon as the mean reaches within R_c of its goal.
    restarts
        Extra initial means per task, optimised in the same batch for the same
        update budget, the lowest-cost candidate kept (:mod:`rtla.restarts`): 0
        disables them; ``None`` (default) means :data:`AUTO_RESTARTS` (9) for a search
        from scratch on a task that charges position limits (the local minima of a
        joint pressed against its limit), else 0.
    restart_spread
        A restart starts with the minimum-effort move this fraction of the way from
        the start to a posture uniform within each joint's range, in (0, 1].
    restart_collapse
        With restarts, the fraction of ``updates`` after which every candidate of a task
        continues from the mean and covariance of its lowest-cost one (all R + 1 then
        refine the best basin found, as successive halving keeps only the best arm);
        ``None`` lets the candidates run apart to the end. In (0, 1).
    plateau_updates, plateau_tolerance
        Stop a task once its mean cost improved by less than ``plateau_tolerance``
        (relative) over the last ``plateau_updates`` updates; 0 disables it.

    Notes
    -----
    The defaults are those of the PDFF study (K = 20, diagonal covariance per joint,
    eigenvalues in [max(0.05, 0.05 largest), 10]) except two, chosen for solving
    reaches rather than for studying exploration: eliteness h = 30 (study: 10) and an
    initial covariance of 2 I (study: 0.05 I); docs/math.md gives the measurements
    behind them (benchmarks/results/core.md). With the study's values the goals that
    fail lie near full reach: from the stretched start (a singular configuration) bending a joint
    either way shortens the arm equally, so reward-weighted averaging of symmetric
    samples keeps the mean straight; a higher eliteness lets the best sample break
    the tie. ``rtla pdff`` uses the study's values.
    """

    updates: int = 100
    rollouts: int = 20
    eliteness: float = 30.0
    covariance: str = "adapt"
    decay: float = 0.95
    structure: str = "diagonal"
    initial_covariance: float = 2.0
    min_eigenvalue: float = 0.05
    min_relative_eigenvalue: float = 0.05
    max_eigenvalue: float = 10.0
    final_min_eigenvalue: float | None = None
    include_mean: bool = True
    stop_on_success: bool = False
    plateau_updates: int = 0
    plateau_tolerance: float = 1e-3
    restarts: int | None = None
    restart_spread: float = 0.5
    restart_collapse: float | None = 0.5

    def __post_init__(self) -> None:
        integer(self.updates, "updates", minimum=0)
        integer(self.rollouts, "rollouts (K)", minimum=2)
        positive(self.eliteness, "eliteness (h)", allow_zero=True)
        choice(self.covariance, "covariance", COVARIANCE_UPDATES)
        choice(self.structure, "structure", COVARIANCE_STRUCTURES)
        positive(self.decay, "decay")
        if self.decay > 1:
            raise ConfigurationError(f"decay must be in (0, 1], got {self.decay}")
        positive(self.initial_covariance, "initial_covariance")
        positive(self.min_eigenvalue, "min_eigenvalue", allow_zero=True)
        positive(self.min_relative_eigenvalue, "min_relative_eigenvalue", allow_zero=True)
        if self.min_relative_eigenvalue > 1:
            raise ConfigurationError(
                f"min_relative_eigenvalue must be in [0, 1], got {self.min_relative_eigenvalue}"
            )
        if not self.max_eigenvalue > 0:
            raise ConfigurationError(f"max_eigenvalue must be > 0, got {self.max_eigenvalue}")
        if self.max_eigenvalue < self.min_eigenvalue:
            raise ConfigurationError(
                f"max_eigenvalue ({self.max_eigenvalue}) must be >= min_eigenvalue "
                f"({self.min_eigenvalue})"
            )
        if self.final_min_eigenvalue is not None:
            positive(self.final_min_eigenvalue, "final_min_eigenvalue")
            if self.final_min_eigenvalue > self.max_eigenvalue:
                raise ConfigurationError(
                    f"final_min_eigenvalue ({self.final_min_eigenvalue}) must be <= "
                    f"max_eigenvalue ({self.max_eigenvalue})"
                )
        if self.restarts is not None:
            integer(self.restarts, "restarts", minimum=0)
        positive(self.restart_spread, "restart_spread")
        if self.restart_spread > 1:
            raise ConfigurationError(f"restart_spread must be in (0, 1], got {self.restart_spread}")
        if self.restart_collapse is not None:
            positive(self.restart_collapse, "restart_collapse")
            if self.restart_collapse >= 1:
                raise ConfigurationError(
                    f"restart_collapse must be in (0, 1) or None, got {self.restart_collapse}"
                )
        integer(self.plateau_updates, "plateau_updates", minimum=0)
        positive(self.plateau_tolerance, "plateau_tolerance", allow_zero=True)

    @classmethod
    def preset(cls, name: str = "default", **settings: Any) -> PIBBSettings:
        """The settings of preset ``name`` (:data:`PRESETS`), fields in ``settings``
        overriding it, e.g. ``PIBBSettings.preset("fast", stop_on_success=True)``."""
        choice(name, "preset", tuple(PRESETS))
        return cls.from_kwargs(**{**PRESETS[name], **settings})

    @classmethod
    def from_kwargs(cls, **settings: Any) -> PIBBSettings:
        """Build from keyword arguments, naming any unknown one."""
        return settings_from_kwargs(cls, "PI^BB", settings)

    def restarts_for(self, *, position_limits: bool, from_scratch: bool) -> int:
        """The number of restarts of a search: ``restarts``, or for ``None``
        :data:`AUTO_RESTARTS` when it starts from scratch on a task that charges
        position limits, else 0."""
        if self.restarts is not None:
            return int(self.restarts)
        return AUTO_RESTARTS if position_limits and from_scratch else 0

    def collapse_update(self) -> int | None:
        """The update after which the restarts of a task collapse onto its best
        candidate (:attr:`restart_collapse`), or ``None``."""
        if self.restart_collapse is None:
            return None
        update = round(self.restart_collapse * self.updates)
        return update if 0 < update < self.updates else None

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (for JSON metadata)."""
        return asdict(self)


__all__ = [
    "AUTO_RESTARTS",
    "COVARIANCE_STRUCTURES",
    "COVARIANCE_UPDATES",
    "PRESETS",
    "PIBBSettings",
]

"""Refinement: a few PI^BB updates started from a model's prediction.

The prediction is the initial mean and the covariance starts small, so the search
stays near the predicted solution branch; every task of the batch runs in one
:func:`rtla.solve` call. The result is never worse than the prediction: a task whose
refined mean costs more than the prediction keeps the prediction.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from rtla._validate import integer, positive
from rtla.pibb import PIBBSettings
from rtla.rtm.base import ReachTaskModel
from rtla.solve import SolveResult, solve
from rtla.task import ReachTask

#: Initial covariance (per basis weight) of a refinement: 40 % of the
#: from-scratch exploration of the PDFF settings (0.05).
REFINE_COVARIANCE = 0.02


def refine_settings(
    updates: int,
    covariance: float = REFINE_COVARIANCE,
    base: PIBBSettings | None = None,
    **overrides: Any,
) -> PIBBSettings:
    """PI^BB settings of a refinement: ``updates`` updates from a small covariance.

    The eigenvalue floor is lowered with the initial covariance (the PDFF floor of
    0.05 would immediately widen the search again).
    """
    base = base if base is not None else PIBBSettings()
    fields = {
        "updates": integer(updates, "refine updates", minimum=0),
        "initial_covariance": positive(covariance, "refine covariance"),
        "min_eigenvalue": min(base.min_eigenvalue, 0.1 * covariance),
        **overrides,
    }
    return replace(base, **fields)


def refine(
    model_or_thetas: ReachTaskModel | np.ndarray,
    task: ReachTask,
    updates: int = 10,
    *,
    seed: int | np.random.Generator | None = 0,
    covariance: float = REFINE_COVARIANCE,
    settings: PIBBSettings | None = None,
    **pibb_settings: Any,
) -> SolveResult:
    """Improve predictions with ``updates`` PI^BB updates each (batched).

    Parameters
    ----------
    model_or_thetas
        A :class:`~rtla.rtm.base.ReachTaskModel` (it predicts for ``task`` after
        checking arm and settings) or thetas ``(B, N)`` / ``(G, B, N)``.
    task
        One task or a 1-D batch.
    updates
        PI^BB updates per task (0 returns the prediction's outcome).
    seed
        Seed of the refinement's samples.
    covariance
        Initial covariance ``covariance * I`` around the prediction.
    settings, **pibb_settings
        Full PI^BB settings (``covariance`` is then ignored) or overrides of the
        defaults of :func:`refine_settings` (e.g. ``stop_on_success=True``).

    Returns
    -------
    SolveResult
        As :func:`rtla.solve`; ``theta`` is the better (lower cost) of the refined
        mean and the prediction.
    """
    if isinstance(model_or_thetas, ReachTaskModel):
        initial = model_or_thetas.predict_task(task)
    else:
        initial = np.asarray(model_or_thetas, dtype=float)
    if settings is None:
        settings = refine_settings(updates, covariance, **pibb_settings)
    result = solve(task, seed=seed, initial_theta=initial, settings=settings)
    batch = task.task_shape != ()
    initial = np.broadcast_to(initial, np.shape(result.theta))
    before = task.evaluate(initial)
    worse = np.asarray(before["cost"] < result.cost)
    if not worse.any():
        return result
    if not batch:
        return replace(
            result,
            theta=initial.copy(),
            final_distance=float(before["distance"]),
            success=bool(before["distance"] < task.radius),
            cost=float(before["cost"]),
            final_configuration=before["final_configuration"],
            final_position=before["final_position"],
        )
    theta = result.theta.copy()
    theta[worse] = initial[worse]
    distance = np.where(worse, before["distance"], result.final_distance)
    return replace(
        result,
        theta=theta,
        final_distance=distance,
        success=distance < task.radius,
        cost=np.where(worse, before["cost"], result.cost),
        final_configuration=np.where(
            worse[:, None], before["final_configuration"], result.final_configuration
        ),
        final_position=np.where(worse[:, None], before["final_position"], result.final_position),
    )

"""Closed-loop figures of a reach task model: its reaches re-planned during execution.

:func:`closed_loop_metrics` executes a model's reaches with
:func:`rtla.rollout.closed_loop.closed_loop_reaches` (re-planned every ``DT`` s from the
simulated state) and reports what ``rtla evaluate --replan-every DT`` prints: success
within R_c, median / p95 / max distance, the time per goal of the whole execution and
of the re-plans (batched, and one goal alone).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from rtla.rollout.closed_loop import ClosedLoopRun, Reference, closed_loop_reaches
from rtla.rtm.base import ReachTaskModel


def closed_loop_metrics(
    model: ReachTaskModel,
    rollout: Any,
    goals: np.ndarray,
    starts: np.ndarray,
    every: float,
    radius: float,
) -> tuple[dict[str, Any], np.ndarray, ClosedLoopRun]:
    """Metrics of the closed-loop reaches (the ``closed_loop`` entry of
    :func:`rtla.evaluate.evaluate_model`), each goal's final distance ``(G,)`` and the
    run itself."""
    started = time.perf_counter()
    run = closed_loop_reaches(model, rollout, goals, starts, every)
    elapsed = time.perf_counter() - started
    distance = np.linalg.norm(model.arm.forward(run.final_configuration) - goals, axis=-1)
    g, replans = len(goals), len(run.replan_steps)
    metrics: dict[str, Any] = {
        "success_rate": float(np.mean(distance < radius)),
        "median_distance_m": float(np.median(distance)),
        "p95_distance_m": float(np.quantile(distance, 0.95)),
        "max_distance_m": float(np.max(distance)),
        "replan_every_s": float(every),
        "replan_origin": model.replan_origin,
        "replans": replans,
        "time_per_goal_s": elapsed / g,
        "replan_time_per_goal_s": float(sum(run.replan_seconds)) / (g * replans),
        "single_replan_time_s": single_replan_time(model, run, goals, starts, rollout),
    }
    return metrics, distance, run


def single_replan_time(
    model: ReachTaskModel,
    run: ClosedLoopRun,
    goals: np.ndarray,
    starts: np.ndarray,
    rollout: Any = None,
    count: int = 50,
) -> float:
    """Median time (s) of one goal's re-plan at the run's first re-plan instant (as the
    closed loop asks it: continuing the reference for a ``"reference"`` model, through
    the nominal simulator of ``rollout`` for a ``"predictive"`` one)."""
    k = run.replan_steps[0]
    remaining = float(run.t[-1] - run.t[k])
    targets = model.kinematic_target(goals[:count], starts[:count])
    now = run.references[k]
    continued = model.replan_origin == "reference"
    times = []
    if model.replan_origin == "predictive":
        from rtla.rollout.predictive import PredictiveReplanner

        basis = rollout.basis
        for i in range(min(count, len(goals))):
            plan = basis.accelerations(model.predict(goals[i : i + 1], starts[i : i + 1]))[:, 1:]
            replanner = PredictiveReplanner(
                rollout.nominal(), targets[i : i + 1], starts[i : i + 1], plan
            )
            one = Reference(now.q[i : i + 1], now.qd[i : i + 1], now.accelerations[i : i + 1])
            started = time.perf_counter()
            replanner(run.q[i : i + 1, k], run.qd[i : i + 1, k], remaining, one)
            times.append(time.perf_counter() - started)
        return float(np.median(times))
    for i in range(min(count, len(goals))):
        reference = Reference(now.q[i], now.qd[i], now.accelerations[i]) if continued else None
        started = time.perf_counter()
        model.replan(
            run.q[i, k], run.qd[i, k], remaining, goals[i], targets=targets[i], reference=reference
        )
        times.append(time.perf_counter() - started)
    return float(np.median(times))


__all__ = ["closed_loop_metrics", "single_replan_time"]

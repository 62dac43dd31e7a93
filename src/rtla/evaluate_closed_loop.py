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

from rtla.rollout.closed_loop import ClosedLoopRun, Reference, Samples, closed_loop_reaches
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
    }
    if run.observe_seconds:  # the planner's work on the samples between re-plans
        metrics["observe_time_per_goal_s"] = float(sum(run.observe_seconds)) / (g * replans)
    split: dict[str, float] = {}
    metrics["single_replan_time_s"] = single_replan_time(
        model, run, goals, starts, rollout, split=split
    )
    if split:
        metrics["single_replan_split_s"] = split
    return metrics, distance, run


def single_replan_time(
    model: ReachTaskModel,
    run: ClosedLoopRun,
    goals: np.ndarray,
    starts: np.ndarray,
    rollout: Any = None,
    count: int = 50,
    split: dict[str, float] | None = None,
    clock: Any = time.perf_counter,
) -> float:
    """Median time (s) of one goal's re-plan at the run's first re-plan instant (as the
    closed loop asks it: continuing the reference for a ``"reference"`` model, through
    the nominal simulator of ``rollout`` for a ``"predictive"`` one, which is first
    handed the states the run measured before that instant; ``split`` then receives the
    medians of its identification, prediction and planning, in wall time). ``clock``:
    the timer (:func:`time.process_time` for CPU time)."""
    k = run.replan_steps[0]
    remaining = float(run.t[-1] - run.t[k])
    targets = model.kinematic_target(goals[:count], starts[:count])
    now = run.references[k]
    continued = model.replan_origin == "reference"
    times = []
    if model.replan_origin == "predictive":
        from rtla.rollout.predictive import PredictiveReplanner

        basis = rollout.basis
        parts: list[dict[str, float]] = []
        for i in range(min(count, len(goals))):
            one = slice(i, i + 1)
            plan = basis.accelerations(model.predict(goals[one], starts[one]))[:, 1:]
            replanner = PredictiveReplanner(rollout.nominal(), targets[one], starts[one], plan)
            first = run.samples[0] if run.samples else None
            if first is not None:  # what the arm measured before the first re-plan
                replanner.observe(_one_goal(first, one))
            current = Reference(now.q[one], now.qd[one], now.accelerations[one])
            started = clock()
            replanner(run.q[one, k], run.qd[one, k], remaining, current)
            times.append(clock() - started)
            parts.append(replanner.times.history[-1])
        if split is not None:
            split.update({name: float(np.median([p[name] for p in parts])) for name in parts[0]})
        return float(np.median(times))
    for i in range(min(count, len(goals))):
        reference = Reference(now.q[i], now.qd[i], now.accelerations[i]) if continued else None
        started = clock()
        model.replan(
            run.q[i, k], run.qd[i, k], remaining, goals[i], targets=targets[i], reference=reference
        )
        times.append(clock() - started)
    return float(np.median(times))


def _one_goal(samples: Samples, one: slice) -> Samples:
    return Samples(
        samples.step,
        samples.q[one],
        samples.qd[one],
        samples.targets_q[one],
        samples.targets_qd[one],
    )


__all__ = ["closed_loop_metrics", "single_replan_time"]

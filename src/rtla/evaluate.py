"""Held-out evaluation of a reach task model.

Held-out goals are drawn uniformly by area over the reachable set
(:func:`heldout_goals`) from a seed stream babbling never uses -- never from where
babbling happened to land (a test set from the babbled points favours the babbler;
explauto issue 26). Starts: the arm's default start, or uniform in the training
start range when the model was trained with varying starts.

:func:`evaluate_model` reports, one-shot and (``refine > 0``) after refinement:
success rate within R_c, median / p95 / max final distance, mean cost, and the gap
of the mean cost to solving every goal with PI^BB from scratch (the babbling
settings), plus the query time per goal.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from rtla.pibb import PIBBSettings
from rtla.rtm.base import ReachTaskModel
from rtla.rtm.refinement import refine
from rtla.sampling import DEFAULT_START_RANGE, sample_goals, sample_starts
from rtla.solve import solve

#: Entropy word that separates evaluation seeds from babbling seeds.
_EVALUATION_STREAM = 0x45564C  # "EVL"


def training_summary(model: ReachTaskModel) -> dict[str, Any]:
    """The ``training_data`` entry of the model's metadata ({} if none)."""
    summary = model.metadata.get("training_data", {})
    return summary if isinstance(summary, dict) else {}


def heldout_goals(model: ReachTaskModel, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` held-out goals uniform over the reachable set, and their starts."""
    rng = np.random.default_rng(np.random.SeedSequence([_EVALUATION_STREAM, int(seed)]))
    goals = sample_goals(model.arm, n, rng)
    summary = training_summary(model)
    if summary.get("vary_start"):
        start_range = tuple(summary.get("start_range", DEFAULT_START_RANGE))
        starts = sample_starts(model.arm, n, rng, start_range)
    else:
        starts = np.broadcast_to(model.arm.default_start(), (n, model.n_joints)).copy()
    return goals, starts


def _metrics(distance: np.ndarray, cost: np.ndarray, radius: float) -> dict[str, float]:
    return {
        "success_rate": float(np.mean(distance < radius)),
        "median_distance_m": float(np.median(distance)),
        "p95_distance_m": float(np.quantile(distance, 0.95)),
        "max_distance_m": float(np.max(distance)),
        "mean_cost": float(np.mean(cost)),
    }


def query_times(model: ReachTaskModel, goals: np.ndarray, starts: np.ndarray) -> dict[str, float]:
    """Batched time per goal and median single-query time (s)."""
    started = time.perf_counter()
    model.predict(goals, starts)
    batched = (time.perf_counter() - started) / len(goals)
    singles = []
    for i in range(min(len(goals), 200)):
        started = time.perf_counter()
        model.predict(goals[i], starts[i])
        singles.append(time.perf_counter() - started)
    return {"query_time_per_goal_s": batched, "single_query_time_s": float(np.median(singles))}


def evaluate_model(
    model: ReachTaskModel,
    goals: np.ndarray,
    starts: np.ndarray,
    *,
    refine_updates: int = 0,
    refine_space: str = "posture",
    seed: int = 0,
    scratch: bool = True,
    pibb_settings: PIBBSettings | None = None,
    rollout: Any = None,
    replan_every: float | None = None,
) -> dict[str, Any]:
    """Metrics of ``model`` on ``goals`` from ``starts`` (see the module docstring).

    Returns
    -------
    dict
        ``n_goals``, ``convergence_radius_m``, ``one_shot`` (metrics), ``refined``
        (when ``refine_updates > 0``), ``scratch`` (metrics of PI^BB from scratch),
        ``cost_gap_to_scratch`` (one-shot and refined mean cost minus scratch),
        query times, and the per-goal arrays ``distance_one_shot`` /
        ``distance_refined`` (for the error map).

    ``rollout`` executes predictions, refinements and scratch solves (the kinematic
    closed form by default; a :class:`rtla.rollout.mujoco.MujocoRollout` judges the
    model on the simulated, servo-driven arm, and then needs ``refine_space="theta"``).
    With ``replan_every`` (s) and a MuJoCo ``rollout``, the one-shot reaches are also
    executed in closed loop, re-planned from the simulated state every ``replan_every``
    s: ``closed_loop`` (:func:`rtla.evaluate_closed_loop.closed_loop_metrics`) and the
    per-goal ``distance_closed_loop``.
    """
    goals = np.asarray(goals, dtype=float)
    starts = np.asarray(starts, dtype=float)
    task = model.task(goals, starts, rollout=rollout, allow_unreachable=True)
    if pibb_settings is None:
        stored = model.metadata.get("pibb_settings")
        try:
            if not isinstance(stored, dict):
                raise TypeError("no stored PI^BB settings")
            pibb_settings = PIBBSettings.from_kwargs(**stored)
        except (TypeError, ValueError):  # absent or not PI^BB settings: the defaults
            pibb_settings = PIBBSettings(plateau_updates=20)
    result: dict[str, Any] = {"n_goals": len(goals), "convergence_radius_m": task.radius}
    result.update(query_times(model, goals, starts))
    thetas = model.predict(goals, starts)
    outcome = task.evaluate(thetas)
    result["one_shot"] = _metrics(outcome["distance"], outcome["cost"], task.radius)
    result["distance_one_shot"] = outcome["distance"]
    if replan_every is not None:
        from rtla.evaluate_closed_loop import closed_loop_metrics

        closed, distance, _ = closed_loop_metrics(
            model, rollout, goals, starts, replan_every, task.radius
        )
        result["closed_loop"] = closed
        result["distance_closed_loop"] = distance
    gap: dict[str, float] = {}
    if refine_updates > 0:
        started = time.perf_counter()
        refined = refine(thetas, task, refine_updates, seed=seed, space=refine_space)
        result["refined"] = _metrics(refined.final_distance, refined.cost, task.radius)
        result["refined"]["updates"] = int(refine_updates)
        result["refined"]["space"] = refine_space
        result["refined"]["within_0.1pct_reach"] = float(
            np.mean(refined.final_distance < 1e-3 * model.arm.reach)
        )
        result["refined"]["time_per_goal_s"] = (time.perf_counter() - started) / len(goals)
        result["distance_refined"] = refined.final_distance
    if scratch:
        started = time.perf_counter()
        solved = solve(task, seed=seed, settings=pibb_settings)
        result["scratch"] = _metrics(solved.final_distance, solved.cost, task.radius)
        result["scratch"]["time_per_goal_s"] = (time.perf_counter() - started) / len(goals)
        result["scratch"]["mean_updates"] = float(np.mean(solved.updates))
        gap["one_shot"] = result["one_shot"]["mean_cost"] - result["scratch"]["mean_cost"]
        if "refined" in result:
            gap["refined"] = result["refined"]["mean_cost"] - result["scratch"]["mean_cost"]
        result["cost_gap_to_scratch"] = gap
    return result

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
from collections.abc import Callable, Iterable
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


def _pibb_settings(model: ReachTaskModel, pibb_settings: PIBBSettings | None) -> PIBBSettings:
    if pibb_settings is not None:
        return pibb_settings
    stored = model.metadata.get("pibb_settings")
    try:
        if not isinstance(stored, dict):
            raise TypeError("no stored PI^BB settings")
        return PIBBSettings.from_kwargs(**stored)
    except (TypeError, ValueError):  # absent or not PI^BB settings: the defaults
        return PIBBSettings(plateau_updates=20)


def evaluate_chunk(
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
    """The per-goal outcomes of one batch of goals (what :func:`evaluate_model` and
    :func:`evaluate_chunks` summarise): ``distance_one_shot``, ``cost_one_shot`` and,
    when run, ``distance_refined`` / ``cost_refined`` / ``refine_time_s`` and
    ``distance_scratch`` / ``cost_scratch`` / ``updates_scratch`` / ``scratch_time_s``
    and, re-planned every ``replan_every`` s (closed loop), ``distance_closed_loop`` /
    ``closed_loop`` (that chunk's metrics).
    """
    goals = np.asarray(goals, dtype=float)
    starts = np.asarray(starts, dtype=float)
    task = model.task(goals, starts, rollout=rollout, allow_unreachable=True)
    thetas = model.predict(goals, starts)
    outcome = task.evaluate(thetas)
    part: dict[str, Any] = {
        "radius": task.radius,
        "distance_one_shot": np.asarray(outcome["distance"], dtype=float),
        "cost_one_shot": np.asarray(outcome["cost"], dtype=float),
    }
    if replan_every is not None:
        from rtla.evaluate_closed_loop import closed_loop_metrics

        closed, distance, _ = closed_loop_metrics(
            model, rollout, goals, starts, replan_every, task.radius
        )
        part["closed_loop"] = closed
        part["distance_closed_loop"] = distance
    if refine_updates > 0:
        started = time.perf_counter()
        refined = refine(thetas, task, refine_updates, seed=seed, space=refine_space)
        part["refine_time_s"] = time.perf_counter() - started
        part["distance_refined"] = np.asarray(refined.final_distance, dtype=float)
        part["cost_refined"] = np.asarray(refined.cost, dtype=float)
    if scratch:
        started = time.perf_counter()
        solved = solve(task, seed=seed, settings=_pibb_settings(model, pibb_settings))
        part["scratch_time_s"] = time.perf_counter() - started
        part["distance_scratch"] = np.asarray(solved.final_distance, dtype=float)
        part["cost_scratch"] = np.asarray(solved.cost, dtype=float)
        part["updates_scratch"] = np.asarray(solved.updates, dtype=float)
    return part


def summarise(
    parts: list[dict[str, Any]],
    model: ReachTaskModel,
    times: dict[str, float],
    refine_updates: int = 0,
    refine_space: str = "posture",
) -> dict[str, Any]:
    """The result of :func:`evaluate_model` from the :func:`evaluate_chunk` parts."""

    def joined(key: str) -> np.ndarray:
        return np.concatenate([part[key] for part in parts])

    radius = parts[0]["radius"]
    n = sum(len(part["distance_one_shot"]) for part in parts)
    result: dict[str, Any] = {"n_goals": n, "convergence_radius_m": radius, **times}
    result["one_shot"] = _metrics(joined("distance_one_shot"), joined("cost_one_shot"), radius)
    result["distance_one_shot"] = joined("distance_one_shot")
    if "distance_closed_loop" in parts[0]:
        result["closed_loop"] = _closed_loop_summary(parts, joined("distance_closed_loop"), n)
        result["distance_closed_loop"] = joined("distance_closed_loop")
    if "distance_refined" in parts[0]:
        distance = joined("distance_refined")
        result["refined"] = _metrics(distance, joined("cost_refined"), radius)
        result["refined"]["updates"] = int(refine_updates)
        result["refined"]["space"] = refine_space
        result["refined"]["within_0.1pct_reach"] = float(np.mean(distance < 1e-3 * model.arm.reach))
        result["refined"]["time_per_goal_s"] = sum(p["refine_time_s"] for p in parts) / n
        result["distance_refined"] = distance
    if "distance_scratch" in parts[0]:
        result["scratch"] = _metrics(joined("distance_scratch"), joined("cost_scratch"), radius)
        result["scratch"]["time_per_goal_s"] = sum(p["scratch_time_s"] for p in parts) / n
        result["scratch"]["mean_updates"] = float(np.mean(joined("updates_scratch")))
        gap = {"one_shot": result["one_shot"]["mean_cost"] - result["scratch"]["mean_cost"]}
        if "refined" in result:
            gap["refined"] = result["refined"]["mean_cost"] - result["scratch"]["mean_cost"]
        result["cost_gap_to_scratch"] = gap
    return result


def _closed_loop_summary(
    parts: list[dict[str, Any]], distance: np.ndarray, n: int
) -> dict[str, Any]:
    """The ``closed_loop`` metrics of every chunk's goals together."""
    first = parts[0]["closed_loop"]
    sizes = [len(part["distance_closed_loop"]) for part in parts]

    def mean_of(key: str) -> float:
        return sum(p["closed_loop"][key] * m for p, m in zip(parts, sizes, strict=True)) / n

    summary = {
        "success_rate": float(np.mean(distance < parts[0]["radius"])),
        "median_distance_m": float(np.median(distance)),
        "p95_distance_m": float(np.quantile(distance, 0.95)),
        "max_distance_m": float(np.max(distance)),
        "replan_every_s": first["replan_every_s"],
        "replan_origin": first["replan_origin"],
        "replans": first["replans"],
        "time_per_goal_s": mean_of("time_per_goal_s"),
        "replan_time_per_goal_s": mean_of("replan_time_per_goal_s"),
        "single_replan_time_s": first["single_replan_time_s"],
    }
    if "observe_time_per_goal_s" in first:  # predictive re-plans
        summary["observe_time_per_goal_s"] = mean_of("observe_time_per_goal_s")
    if "single_replan_split_s" in first:
        summary["single_replan_split_s"] = first["single_replan_split_s"]
    return summary


def evaluate_chunks(
    model: ReachTaskModel,
    chunks: Iterable[tuple[np.ndarray, np.ndarray]],
    *,
    refine_updates: int = 0,
    refine_space: str = "posture",
    seeds: Callable[[int], int] = lambda index: 0,
    scratch: bool = True,
    pibb_settings: PIBBSettings | None = None,
    rollout: Any = None,
    on_chunk: Callable[[np.ndarray, np.ndarray, dict[str, Any]], None] | None = None,
    replan_every: float | None = None,
) -> dict[str, Any]:
    """:func:`evaluate_model` over goals that come in chunks ``(goals, starts)``.

    Only per-goal numbers are kept (a few floats per goal); ``on_chunk(goals, starts,
    part)`` sees each chunk's outcome as it is done (to write it out). Chunk ``i`` is
    refined and solved with seed ``seeds(i)``; query times are those of the first
    chunk.
    """
    parts: list[dict[str, Any]] = []
    times: dict[str, float] = {}
    for index, (goals, starts) in enumerate(chunks):
        if index == 0:
            times = query_times(model, np.asarray(goals, float), np.asarray(starts, float))
        part = evaluate_chunk(
            model,
            goals,
            starts,
            refine_updates=refine_updates,
            refine_space=refine_space,
            seed=seeds(index),
            scratch=scratch,
            pibb_settings=pibb_settings,
            rollout=rollout,
            replan_every=replan_every,
        )
        if on_chunk is not None:
            on_chunk(goals, starts, part)
        parts.append(part)
    return summarise(parts, model, times, refine_updates, refine_space)


def evaluate_model(
    model: ReachTaskModel,
    goals: np.ndarray,
    starts: np.ndarray,
    *,
    rollout: Any = None,
    replan_every: float | None = None,
    refine_updates: int = 0,
    refine_space: str = "posture",
    seed: int = 0,
    scratch: bool = True,
    pibb_settings: PIBBSettings | None = None,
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
    s (:mod:`rtla.evaluate_closed_loop`): ``closed_loop`` (metrics) and
    ``distance_closed_loop``.
    """
    goals = np.asarray(goals, dtype=float)
    starts = np.asarray(starts, dtype=float)
    return evaluate_chunks(
        model,
        [(goals, starts)],
        refine_updates=refine_updates,
        refine_space=refine_space,
        seeds=lambda index: seed,
        scratch=scratch,
        pibb_settings=pibb_settings,
        rollout=rollout,
        replan_every=replan_every,
    )

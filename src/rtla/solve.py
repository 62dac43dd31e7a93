"""The convenience loop: optimise a :class:`ReachTask` with PI^BB.

``solve`` drives a :class:`rtla.pibb.PIBB` with the task's closed-form roll-outs.
For a batch of tasks (goal of shape ``(G, p)``) every task is optimised at once and
stops on its own (success, plateau or the update budget).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from rtla._validate import check_memory
from rtla.errors import ConfigurationError
from rtla.pibb import PIBB, PIBBSettings
from rtla.restarts import best_candidates, restart_means
from rtla.task import ReachTask

#: The default settings, built (and validated) once.
_DEFAULTS = PIBBSettings()

#: Called after every update with (update index, number of tasks still running).
ProgressCallback = Callable[[int, int], None]


@dataclass
class SolveResult:
    """What :func:`solve` found.

    For a batch of G tasks every field gains a leading task axis and the history
    arrays are ``(records, G, ...)``, NaN after a task stopped.

    Attributes
    ----------
    theta : numpy.ndarray
        The final mean, ``(B, N)``.
    final_distance : float
        ``||p(T) - p_goal||`` of ``theta`` (m).
    success : bool
        ``final_distance < R_c``.
    cost : float
        Cost of ``theta`` (eq. 3).
    final_configuration, final_position : numpy.ndarray
        ``q(T)`` (rad) and ``p(T)`` (m) of ``theta``.
    updates : int
        PI^BB updates performed.
    convergence_radius : float
        R_c (m).
    history : dict of numpy.ndarray
        Per record (record ``u`` describes the distribution before update ``u``; the
        last one is the returned mean): ``cost`` and ``distance_m`` of the mean,
        ``exploration`` (records x N, the largest eigenvalue per joint) and
        ``rollouts`` (cumulative roll-outs evaluated).
    wall_time_s : float
        Time spent in :func:`solve`.
    """

    theta: np.ndarray
    final_distance: Any
    success: Any
    cost: Any
    final_configuration: np.ndarray
    final_position: np.ndarray
    updates: Any
    convergence_radius: float
    history: dict[str, np.ndarray] = field(repr=False)
    wall_time_s: float = 0.0


def check_solve_sizes(
    settings: PIBBSettings, n_tasks: int, theta_shape: tuple[int, int], steps: int, dim: int
) -> None:
    """Refuse ``updates`` / ``rollouts`` whose arrays for ``n_tasks`` tasks of
    ``theta_shape`` over ``steps`` time steps cannot be allocated (before allocating)."""
    n_basis, n_joints = theta_shape
    history = (settings.updates + 1) * n_tasks * (3 + n_joints) * 8
    check_memory(history, f"updates={settings.updates} (--updates) for {n_tasks} task(s)")
    per_rollout = (3 * n_basis * n_joints + 4 * (steps + 1) * (n_joints + dim)) * 8
    check_memory(
        settings.rollouts * n_tasks * per_rollout,
        f"rollouts={settings.rollouts} (--rollouts) for {n_tasks} task(s)",
    )


def solve(
    task: ReachTask,
    seed: int | np.random.Generator | None = None,
    *,
    initial_theta: np.ndarray | None = None,
    initial_covariance: np.ndarray | None = None,
    progress: ProgressCallback | None = None,
    settings: PIBBSettings | None = None,
    **pibb_settings: Any,
) -> SolveResult:
    """Optimise ``theta`` for ``task`` with PI^BB, from scratch (zeros) by default.

    Parameters
    ----------
    task
        A single task or a batch (goal/start with leading axis G).
    seed
        Seed or generator; the same seed gives the same result.
    initial_theta
        Start of the search, ``(B, N)`` or ``(G, B, N)``; zeros by default.
    initial_covariance
        Initial covariance blocks (see :attr:`rtla.pibb.PIBB.covariance`); a number
        is the PI^BB setting ``initial_covariance`` (the covariance ``number * I``).
    progress
        Optional callback ``(update, n_running)`` after every update.
    settings, **pibb_settings
        :class:`rtla.pibb.PIBBSettings`, or its fields as keywords.

    Returns
    -------
    SolveResult

    Examples
    --------
    >>> import rtla
    >>> task = rtla.ReachTask(rtla.arm_from_spec("human"), goal=(0.0, 0.5))
    >>> result = rtla.solve(task, seed=0)
    >>> bool(result.success)
    True
    """
    started = time.perf_counter()
    if initial_covariance is not None and np.ndim(initial_covariance) == 0:
        # A number is the PI^BB setting of that name (``initial_covariance * I``).
        pibb_settings["initial_covariance"], initial_covariance = initial_covariance, None
    if settings is not None and pibb_settings:
        raise ConfigurationError("give either settings= or keyword PI^BB settings, not both")
    if settings is None:  # the defaults are validated once (a frozen dataclass)
        settings = PIBBSettings.from_kwargs(**pibb_settings) if pibb_settings else _DEFAULTS
    if len(task.task_shape) > 1:
        raise ConfigurationError(f"solve() takes one task or a 1-D batch, got {task.task_shape}")
    single = task.task_shape == ()
    n_tasks = 1 if single else task.task_shape[0]
    batch = task if not single else _as_batch(task)
    restarts = settings.restarts_for(
        position_limits=batch.limits is not None, from_scratch=initial_theta is None
    )
    if restarts:
        result = _solve_restarts(
            batch, seed, initial_theta, initial_covariance, progress, settings, restarts
        )
        result.wall_time_s = time.perf_counter() - started
        return _squeeze(result) if single else result
    if initial_theta is None:
        initial_theta = np.zeros((n_tasks, *task.theta_shape))
    else:
        initial_theta = np.asarray(initial_theta, dtype=float)
        initial_theta = np.broadcast_to(initial_theta, (n_tasks, *task.theta_shape)).copy()
    result = _optimise(batch, seed, initial_theta, initial_covariance, progress, settings)
    result.wall_time_s = time.perf_counter() - started
    return _squeeze(result) if single else result


def _optimise(
    task: ReachTask,
    seed: int | np.random.Generator | None,
    initial_theta: np.ndarray,
    initial_covariance: np.ndarray | None,
    progress: ProgressCallback | None,
    settings: PIBBSettings,
    copies: int = 1,
) -> SolveResult:
    """The PI^BB loop over a batch of G tasks from ``initial_theta`` ``(G, B, N)``.
    With ``copies`` > 1 the batch holds ``copies`` consecutive candidates per goal,
    which collapse onto each goal's lowest-cost one after
    :meth:`~rtla.pibb.PIBBSettings.collapse_update` updates."""
    n_tasks = task.task_shape[0]
    check_solve_sizes(settings, n_tasks, task.theta_shape, task.basis.n_steps, task.arm.dim)
    optimiser = PIBB(initial_theta, settings=settings, seed=seed, covariance=initial_covariance)
    collapse = settings.collapse_update() if copies > 1 else None

    records = settings.updates + 1
    n = task.n_joints
    history = {
        "cost": np.full((records, n_tasks), np.nan),
        "distance_m": np.full((records, n_tasks), np.nan),
        "exploration": np.full((records, n_tasks, n), np.nan),
    }
    spent = [0]  # roll-outs of each running task after each record (shared by all)
    last_record = np.zeros(n_tasks, dtype=int)
    final = {
        "cost": np.zeros(n_tasks),
        "distance": np.zeros(n_tasks),
        "final_configuration": np.zeros((n_tasks, n)),
        "final_position": np.zeros((n_tasks, task.arm.dim)),
    }
    theta_out = initial_theta.copy()
    plateau = settings.plateau_updates

    sub, running = task, n_tasks  # the running tasks' view, rebuilt when one stops
    every = np.arange(n_tasks)
    evaluators: dict[int, Callable[[np.ndarray], dict[str, np.ndarray]]] = {}
    last, include_mean, radius = settings.updates, settings.include_mean, task.radius
    cost_history, distance_history = history["cost"], history["distance_m"]
    exploration_history = history["exploration"]
    for update in range(records):
        if running == n_tasks:
            index: Any = every
            where: Any = slice(None)  # every task runs: slices, no fancy-indexed copies
        else:
            index = where = np.flatnonzero(optimiser.active)
            if index.size == 0:
                break
            if index.size != sub.task_shape[0]:
                sub, evaluators = task.subset(index), {}
        exploration = optimiser.exploration()
        if update < last:
            evaluated = optimiser.ask()
            if not include_mean:
                mean = optimiser.task_means(where)[:, None]
                evaluated = np.concatenate([mean, evaluated], axis=1)
        else:
            evaluated = optimiser.task_means(where)[:, None]
        samples = evaluated.shape[1]
        if samples not in evaluators:  # start and goal laid out once per set of tasks
            evaluators[samples] = sub.brief_evaluator((samples,))
        outcome = evaluators[samples](evaluated)
        mean_cost, mean_distance = outcome["cost"][:, 0], outcome["distance"][:, 0]
        spent.append(spent[-1] + samples)
        cost_history[update, where] = mean_cost
        distance_history[update, where] = mean_distance
        exploration_history[update, where] = exploration[where]

        finished: Any = None  # nothing can finish: no mask to build and test
        if update >= last:
            finished = np.ones(index.size, dtype=bool)
        elif settings.stop_on_success:
            finished = mean_distance < radius
        if plateau and update >= plateau:
            before = cost_history[update - plateau, where]
            stalled = (before - mean_cost) <= settings.plateau_tolerance * np.abs(before)
            finished = stalled if finished is None else finished | stalled
        if finished is not None and not finished.any():
            finished = None
        if finished is not None:
            done = index[finished]
            last_record[done] = update
            theta_out[done] = optimiser.task_means(done)
            final["cost"][done] = mean_cost[finished]
            final["distance"][done] = mean_distance[finished]
            for key in ("final_configuration", "final_position"):
                final[key][done] = outcome[key][:, 0][finished]
            optimiser.stop(done)
            running -= done.size
        if update < last:
            optimiser.tell(
                outcome["cost"] if include_mean else outcome["cost"][:, 1:],
                keep=None if finished is None else ~finished,
            )
        if update + 1 == collapse:
            _collapse(optimiser, cost_history[update], copies)
        if progress is not None:
            progress(update, running)

    used = int(last_record.max()) + 1
    history = {key: value[:used] for key, value in history.items()}
    recorded = np.arange(used)[:, None] <= last_record  # (records, G): task still running
    spent_by_record = np.array(spent[1 : used + 1], dtype=float)[:, None]
    history["rollouts"] = np.where(recorded, spent_by_record, np.nan)
    success = final["distance"] < task.radius
    result = SolveResult(
        theta=theta_out,
        final_distance=final["distance"],
        success=success,
        cost=final["cost"],
        final_configuration=final["final_configuration"],
        final_position=final["final_position"],
        updates=last_record.copy(),
        convergence_radius=task.radius,
        history=history,
    )
    return result


def _collapse(optimiser: PIBB, mean_cost: np.ndarray, copies: int) -> None:
    """Let every running candidate of a goal continue from the goal's running candidate
    of lowest mean cost (``mean_cost`` ``(G copies,)``, candidates goal-major)."""
    running = optimiser.active.reshape(-1, copies)
    cost = np.where(running, mean_cost.reshape(-1, copies), np.inf)
    best = np.arange(cost.shape[0]) * copies + np.argmin(cost, axis=1)
    sources = np.where(optimiser.active, np.repeat(best, copies), np.arange(optimiser.n_tasks))
    optimiser.continue_from(sources)


def _solve_restarts(
    batch: ReachTask,
    seed: int | np.random.Generator | None,
    initial_theta: np.ndarray | None,
    initial_covariance: np.ndarray | None,
    progress: ProgressCallback | None,
    settings: PIBBSettings,
    restarts: int,
) -> SolveResult:
    """:func:`solve` of a batch from R + 1 initial means per task (:mod:`rtla.restarts`),
    one PI^BB batch; every task keeps its lowest-cost candidate among those within R_c
    and their charged limits (:func:`rtla.restarts.best_candidates`).
    ``history["rollouts"]`` counts the roll-outs of all of a task's candidates."""
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    n_tasks, copies = batch.task_shape[0], restarts + 1
    first = np.zeros((n_tasks, *batch.theta_shape)) if initial_theta is None else initial_theta
    first = np.broadcast_to(np.asarray(first, dtype=float), (n_tasks, *batch.theta_shape))
    means = restart_means(batch, first, restarts, settings.restart_spread, rng)
    if initial_covariance is not None and np.shape(initial_covariance)[0] == n_tasks:
        initial_covariance = np.repeat(np.asarray(initial_covariance), copies, axis=0)
    expanded = batch.subset(np.repeat(np.arange(n_tasks), copies))
    candidates = _optimise(
        expanded,
        rng,
        means,
        initial_covariance,
        progress,
        replace(settings, restarts=0),
        copies,
    )
    within_limits = expanded.evaluate(candidates.theta)["limits"] == 0
    rows = best_candidates(candidates.cost, restarts, candidates.success & within_limits)
    history = {key: value[:, rows] for key, value in candidates.history.items()}
    spent = np.fmax.accumulate(candidates.history["rollouts"], axis=0)
    spent = np.nan_to_num(spent).reshape(len(spent), n_tasks, copies).sum(axis=2)
    history["rollouts"] = np.where(np.isnan(history["rollouts"]), np.nan, spent)
    return SolveResult(
        theta=candidates.theta[rows],
        final_distance=candidates.final_distance[rows],
        success=candidates.success[rows],
        cost=candidates.cost[rows],
        final_configuration=candidates.final_configuration[rows],
        final_position=candidates.final_position[rows],
        updates=candidates.updates[rows],
        convergence_radius=candidates.convergence_radius,
        history=history,
    )


def _as_batch(task: ReachTask) -> ReachTask:
    """View a single task as a batch of one."""
    return task.subset(np.array([0])) if task.task_shape else task.as_batch()


def _squeeze(result: SolveResult) -> SolveResult:
    return SolveResult(
        theta=result.theta[0],
        final_distance=float(result.final_distance[0]),
        success=bool(result.success[0]),
        cost=float(result.cost[0]),
        final_configuration=result.final_configuration[0],
        final_position=result.final_position[0],
        updates=int(result.updates[0]),
        convergence_radius=result.convergence_radius,
        history={key: value[:, 0] for key, value in result.history.items()},
        wall_time_s=result.wall_time_s,
    )

"""The worker side of babbling: one planned chunk in, one solved chunk out.

:class:`ChunkPlan` is the work item a backend sends to a worker and :func:`solve_chunk`
the module-level function the worker runs: one batched :func:`rtla.solve` over the
chunk's tasks (PI^BB samples from the chunk's solving seed), then the hindsight
roll-outs (from its hindsight seed), in the plan's simulator: the closed form, or the
worker's one MuJoCo roll-out (:func:`rtla.babbling.simulator.simulator_rollout`,
built at the worker's first chunk and reused). Both are plain data, so they travel to
local processes and Ray tasks alike.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from rtla.arms import arm_from_spec
from rtla.babbling.config import chunk_seeds
from rtla.babbling.simulator import DEFAULT_SIMULATOR, simulator_rollout
from rtla.pibb import PIBBSettings
from rtla.processes import single_blas_thread
from rtla.solve import solve
from rtla.store.records import HindsightRollouts, SolvedChunk, SolvedTasks
from rtla.task import ReachSettings, ReachTask


@dataclass(frozen=True)
class ChunkPlan:
    """Everything a worker needs to solve one chunk.

    Attributes
    ----------
    arm : str
        Arm spec.
    reach, pibb
        The run's :class:`rtla.ReachSettings` and :class:`rtla.PIBBSettings`.
    seed, chunk
        The run's seed and the chunk index (they select the chunk's seed streams).
    goals, starts : numpy.ndarray
        ``(n, p)`` and ``(n, N)``.
    hindsight : int
        Extra roll-outs per task around its final mean.
    initial_thetas : numpy.ndarray or None
        ``(n, B, N)`` means to start PI^BB from (None: zeros).
    simulator : str
        Where the roll-outs run (``kinematic`` or ``mujoco``).
    simulator_threads : int or None
        MuJoCo threads of the worker's roll-out (None: every core); how the work is
        executed, never what it gives.
    """

    arm: str
    reach: ReachSettings
    pibb: PIBBSettings
    seed: int
    chunk: int
    goals: np.ndarray
    starts: np.ndarray
    hindsight: int = 0
    initial_thetas: np.ndarray | None = None
    simulator: str = DEFAULT_SIMULATOR
    simulator_threads: int | None = None


def solve_chunk(plan: ChunkPlan) -> SolvedChunk:
    """Solve the tasks of ``plan`` and draw its hindsight roll-outs (runs in a worker).

    With one BLAS thread (:func:`rtla.processes.single_blas_thread`): the same plan gives
    the same bits in this process, a local worker or a Ray task.
    """
    with single_blas_thread():
        return _solve_chunk(plan)


def _solve_chunk(plan: ChunkPlan) -> SolvedChunk:
    started = time.perf_counter()
    arm = arm_from_spec(plan.arm)
    settings = dataclasses.replace(plan.reach, allow_unreachable=True)
    rollout = simulator_rollout(plan.simulator, plan.arm, plan.reach, plan.simulator_threads)
    task = ReachTask(arm, plan.goals, plan.starts, settings=settings, rollout=rollout)
    _, solving, hindsight_seed = chunk_seeds(plan.seed, plan.chunk)
    result = solve(
        task,
        seed=np.random.default_rng(solving),
        initial_theta=plan.initial_thetas,
        settings=plan.pibb,
    )
    tasks = SolvedTasks(
        start=plan.starts,
        goal=plan.goals,
        theta=result.theta,
        final_position=result.final_position,
        final_configuration=result.final_configuration,
        cost=result.cost,
        distance=result.final_distance,
        success=result.final_distance < task.radius,
        updates=result.updates,
    )
    hindsight = None
    if plan.hindsight:
        rng = np.random.default_rng(hindsight_seed)
        noise = rng.standard_normal((len(plan.goals), plan.hindsight, *task.theta_shape))
        samples = result.theta[:, None] + np.sqrt(plan.pibb.initial_covariance) * noise
        reached = task.evaluate(samples)["final_position"]
        hindsight = HindsightRollouts(
            points=reached.reshape(-1, arm.dim),
            starts=np.repeat(plan.starts, plan.hindsight, axis=0),
            thetas=samples.reshape(-1, *task.theta_shape),
        )
    return SolvedChunk(plan.chunk, tasks, hindsight, time.perf_counter() - started)


def warm_solver() -> int:
    """Ray warm-up task: import the solver in a fresh worker; returns its process id."""
    import os

    import rtla.babbling.solver  # noqa: F401

    return os.getpid()

"""Plan the chunks of a babbling run and solve them, round by round, into the store.

Rounds are ``round_chunks`` consecutive chunks for an adaptive strategy (all chunks in
one round otherwise). Before each round after the first, an adaptive strategy is
updated with the nearest-neighbour model of every earlier round; the round's missing
chunks are then planned (:func:`plan_chunk`), solved on the backend in any order and
written as they finish. The plans depend only on the configuration and the store's
earlier rounds, so any backend, number of workers or resume gives the same store (a
plan also says how many MuJoCo threads its worker may use, which changes no result).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from rtla.babbling.config import BabbleConfig, chunk_seeds
from rtla.babbling.models import BabbledExamples, fit_nearest
from rtla.babbling.simulator import worker_threads
from rtla.babbling.solver import ChunkPlan, solve_chunk
from rtla.babbling.strategies import GoalStrategy
from rtla.parallel import SerialBackend, default_workers
from rtla.store import BabbleStore

#: Called after each written chunk with (tasks done, tasks total).
BabbleProgress = Callable[[int, int], None]


def plan_chunk(
    config: BabbleConfig, strategy: GoalStrategy, chunk: int, threads: int | None = None
) -> ChunkPlan:
    """The work item of ``chunk``: the strategy's proposal from the chunk's selection seed
    (``threads``: MuJoCo threads of the worker, which change no result)."""
    rng = np.random.default_rng(chunk_seeds(config.seed, chunk)[0])
    proposal = strategy.propose(config.chunk_tasks(chunk), rng)
    return ChunkPlan(
        arm=strategy.arm.spec,
        reach=config.reach(),
        pibb=config.pibb(),
        seed=config.seed,
        chunk=chunk,
        goals=proposal.goals,
        starts=proposal.starts,
        hindsight=config.hindsight,
        initial_thetas=proposal.initial_thetas,
        simulator=config.simulator,
        simulator_threads=threads,
    )


def rounds(config: BabbleConfig, adaptive: bool) -> Iterator[range]:
    """The chunk indices of each round, in order."""
    size = config.round_chunks if adaptive else config.n_chunks
    for first in range(0, config.n_chunks, size):
        yield range(first, min(first + size, config.n_chunks))


def useful_workers(config: BabbleConfig, strategy: GoalStrategy, store: BabbleStore) -> int:
    """The most chunks the store lacks in any one round (at least 1): more workers than
    that would have nothing to do."""
    done = store.completed_chunks()
    missing = (sum(c not in done for c in chunks) for chunks in rounds(config, strategy.adaptive))
    return max([1, *missing])


def babble_chunks(
    config: BabbleConfig,
    strategy: GoalStrategy,
    store: BabbleStore,
    executor: SerialBackend,
    progress: BabbleProgress | None = None,
) -> None:
    """Solve every chunk the store lacks on ``executor`` and write each as it finishes."""
    done = store.completed_chunks()
    count = store.n_tasks()
    if progress is not None:
        progress(count, config.goals)
    settings = config.reach()
    label = f"{config.seed}:{{}}"
    threads = worker_threads(executor.name, executor.workers, default_workers())
    for chunks in rounds(config, strategy.adaptive):
        if strategy.adaptive and chunks.start > 0:
            examples = BabbledExamples.from_store(store, chunks.start)
            model = fit_nearest(strategy.arm, settings, examples)
            if model is not None:
                strategy.update(model)
        missing = [c for c in chunks if c not in done]
        if not missing:
            continue
        # Planned lazily: a worker starts on a chunk while the next ones are planned (the
        # strategy changes only between rounds, so the plans are the same).
        plans = (plan_chunk(config, strategy, c, threads) for c in missing)
        for solved in executor.map_unordered(solve_chunk, plans):
            store.write_chunk(solved, config.strategy, label.format(solved.chunk))
            count += len(solved.tasks)
            if progress is not None:
                progress(count, config.goals)

"""A babbling run from end to end: open the store, babble into it, fit and save the model.

:func:`run_babble` is the sequence of small steps :func:`open_store` (create, or resume
after checking the options), :func:`rtla.babbling.plan.babble_chunks` (plan, solve and
store the missing chunks), :func:`record_learning_curve`, :func:`rtla.babbling.models.fit_model`
and :func:`save_run_model` (the model files with the run's summary).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rtla.arms import arm_from_spec
from rtla.arms.base import Arm
from rtla.babbling.config import BabbleConfig
from rtla.babbling.curve import learning_curve
from rtla.babbling.models import (
    DEFAULT_MODEL,
    BabbledExamples,
    TrainProgress,
    babbled_tasks_role,
    babbled_validation,
    fit_model,
    model_kinds,
)
from rtla.babbling.plan import BabbleProgress, babble_chunks, useful_workers
from rtla.babbling.simulator import DEFAULT_SIMULATOR
from rtla.babbling.solver import warm_solver
from rtla.babbling.strategies import make_strategy
from rtla.errors import ConfigurationError
from rtla.parallel import default_workers, make_backend
from rtla.store import STORE_NAME, BabbleStore, SolvedTasks, StoreLock, store_started

if TYPE_CHECKING:
    from rtla.rtm.base import ReachTaskModel

#: The training checkpoint of a model that trains itself, in the run's folder (while
#: it trains, and after an interruption).
CHECKPOINT_NAME = "training_checkpoint.npz"


def run_description(config: BabbleConfig, arm: Arm) -> dict[str, Any]:
    """The store's ``run`` meta: the configuration plus the array shapes."""
    return {
        **config.to_dict(),
        "n_joints": arm.n_joints,
        "dim": arm.dim,
        "n_basis": config.reach().n_basis,
    }


def open_store(config: BabbleConfig, path: Path, resume: bool) -> BabbleStore:
    """A new store at ``path``, or with ``resume`` the existing one if it was started with
    the same options (ConfigurationError naming those that differ)."""
    run = run_description(config, arm_from_spec(config.arm))
    if not (resume and store_started(path)):  # a run killed before it began starts anew
        return BabbleStore.create(path, run)
    store = BabbleStore.open(path)
    stored = {"simulator": DEFAULT_SIMULATOR, **store.run}  # stores before the simulator
    if stored != run:
        store.close()
        if stored["simulator"] != run["simulator"]:
            raise ConfigurationError(
                f"--resume: {path} was babbled with --simulator {stored['simulator']}, "
                f"not {run['simulator']}; give the same --simulator as the interrupted run"
            )
        different = sorted(k for k in set(run) | set(stored) if run.get(k) != stored.get(k))
        raise ConfigurationError(
            f"--resume: {path} was started with different settings ({', '.join(different)}); "
            "give the same options as the interrupted run"
        )
    return store


def record_learning_curve(config: BabbleConfig, store: BabbleStore) -> list[dict[str, Any]]:
    """Compute the learning curve and write it to the store's ``rounds`` table."""
    curve = learning_curve(config, store)
    for record in curve:
        store.write_round(record["round"], record)
    return curve


def babble_summary(
    config: BabbleConfig,
    tasks: SolvedTasks,
    examples: BabbledExamples,
    model_kind: str,
    resumed_tasks: int,
) -> dict[str, Any]:
    """What the run produced (the JSON report and the model's ``training_data``)."""
    role = babbled_tasks_role(model_kind)
    return {
        "arm": arm_from_spec(config.arm).spec,
        "strategy": config.strategy,
        "simulator": config.simulator,
        "seed": config.seed,
        "vary_start": config.vary_start,
        "start_range": list(config.start_range),
        "n_tasks": len(tasks),
        "n_examples": len(examples),
        "hindsight_per_task": config.hindsight,
        "babble_success_rate": float(np.mean(tasks.success)),
        "babble_median_distance_m": float(np.median(tasks.distance)),
        "babble_mean_cost": float(np.mean(tasks.cost)),
        "mean_updates": float(np.mean(tasks.updates)),
        "resumed_tasks": int(resumed_tasks),
        "chunks": config.n_chunks,
        "chunk_size": config.chunk_size,
        "store": STORE_NAME,
        "model": model_kind,
        "model_fitted_to_babbled_tasks": role == "training",
        "babbled_tasks_used_for": role,
    }


def save_run_model(
    model: ReachTaskModel,
    out: Path,
    config: BabbleConfig,
    summary: dict[str, Any],
    curve: list[dict[str, Any]],
) -> None:
    """Write ``model.npz`` / ``model.json`` with the run's settings, summary and curve."""
    from rtla.rtm.io import save_model

    metadata = {
        "pibb_settings": config.pibb().to_dict(),
        "training_data": summary,
        "babble_config": config.to_dict(),
        "learning_curve": curve,
    }
    save_model(model, out, metadata)


def run_babble(
    config: BabbleConfig,
    out: str | Path,
    *,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    resume: bool = False,
    progress: BabbleProgress | None = None,
    model_kind: str = DEFAULT_MODEL,
    train_steps: int | None = None,
    train_progress: TrainProgress | None = None,
    train_options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Run (or resume) a babbling run into ``out`` and write the reach task model.

    ``out`` receives ``babble.sqlite`` (the store) and ``model.npz`` / ``model.json``.
    Returns a JSON-able summary. The run holds the store's lock
    (:class:`rtla.store.StoreLock`) until its model is saved: a second run on ``out``
    is refused. Only as many workers start as there are chunks to solve at once; a
    model that trains itself checkpoints its training into ``out``
    (:data:`CHECKPOINT_NAME`, removed once the model is saved), so a resumed run
    continues the training where it stopped. With ``config.simulator == "mujoco"``
    every roll-out (the tasks, the hindsight, the learning curve and the validation)
    runs in MuJoCo, one simulator per worker process.

    Parameters
    ----------
    model_kind
        The model written at the end (:func:`rtla.babbling.models.model_kinds`):
        ``"amortised"`` (default) trains itself through the closed-form task cost on
        freshly sampled goals and never reads the babbled tasks (they are its
        validation set only); ``"nearest"`` and ``"local_linear"`` are fitted to the
        babbled examples. The store does not depend on it, so ``--resume`` may change it.
    train_steps
        Gradient steps of a model that trains itself (its default when None).
    train_progress
        Called during such training with (step, steps, record).
    train_options
        Further settings of a model that trains itself (``{"trainer": "torch"}``:
        :class:`rtla.rtm.amortised.AmortisedSettings`).
    """
    kinds = model_kinds()
    if model_kind not in kinds:
        raise ConfigurationError(
            f"model_kind must be one of {', '.join(kinds)}; got {model_kind!r}"
        )
    started = time.perf_counter()
    out = Path(out)
    arm = arm_from_spec(config.arm)
    rollout = config.rollout()  # this process's simulator; fails early without MuJoCo
    strategy = make_strategy(config, arm)
    with StoreLock(out / STORE_NAME):  # one run at a time in ``out``, until its model is saved
        with open_store(config, out / STORE_NAME, resume) as store:
            resumed_tasks = store.n_tasks()
            useful = useful_workers(config, strategy, store)
            workers = min(default_workers() if workers is None else workers, useful)
            with make_backend(backend, workers, address, warm_up=warm_solver) as executor:
                babble_chunks(config, strategy, store, executor, progress)
                worker_count = executor.workers
            curve = record_learning_curve(config, store)
            tasks = store.solved_tasks()
            examples = BabbledExamples.from_store(store)
            solve_time = sum(store.chunk_times().values())
        model = fit_model(
            model_kind,
            arm,
            config.reach(),
            examples,
            config,
            train_steps=train_steps,
            progress=train_progress,
            rollout=rollout,
            checkpoint=out / CHECKPOINT_NAME,
            train_options=train_options,
        )
        summary = babble_summary(config, tasks, examples, model.kind, resumed_tasks)
        summary.update(babbled_validation(model, tasks, rollout))
        save_run_model(model, out, config, summary, curve)
        (out / CHECKPOINT_NAME).unlink(missing_ok=True)  # the model is saved: not needed
    return {
        **summary,
        "backend": backend,
        "workers": worker_count,
        "model_dir": str(out),
        "learning_curve": curve,
        "solve_time_s": solve_time,
        "wall_time_s": time.perf_counter() - started,
    }

"""Reach task models of a babbling run, chosen only through the model registry.

Every kind registered in :data:`rtla.rtm.MODEL_KINDS` can be written by ``rtla babble``.
How a kind learns is read from its ``fit``, not from its name:

* a model whose ``fit`` takes examples ``(points, starts, thetas)`` (``nearest``,
  ``local_linear``) is fitted to the babbled examples (:class:`BabbledExamples`: every
  task's final mean with the point it reached, then the hindsight roll-outs);
* any other model (``amortised``) trains itself through the task cost from a seed on
  goals it samples itself; it never reads the babbled tasks, which serve only as its
  validation set (:func:`babbled_validation`).

Models are imported only when used (the command line stays fast to start).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from rtla.arms.base import Arm
from rtla.errors import ConfigurationError
from rtla.store import BabbleStore, SolvedTasks
from rtla.task import ReachSettings

if TYPE_CHECKING:
    from rtla.babbling.config import BabbleConfig
    from rtla.rtm.base import ReachTaskModel
    from rtla.rtm.nearest import NearestNeighbourRTM

#: The model ``rtla babble`` writes by default.
DEFAULT_MODEL = "amortised"

#: Called during training of a model that trains itself, with (step, steps, record).
TrainProgress = Callable[[int, int, dict[str, float]], None]


@dataclass(frozen=True)
class BabbledExamples:
    """Training examples of a babbling store: ``thetas`` ``(M, B, N)`` from ``starts``
    ``(M, N)`` reach ``points`` ``(M, p)``; the first ``n_tasks`` rows are the tasks'
    final means, the rest hindsight roll-outs."""

    points: np.ndarray
    starts: np.ndarray
    thetas: np.ndarray
    n_tasks: int

    def __len__(self) -> int:
        return len(self.points)

    @classmethod
    def from_store(cls, store: BabbleStore, before_chunk: int | None = None) -> BabbledExamples:
        """The examples of every chunk (of chunks ``< before_chunk`` if given)."""
        tasks = store.solved_tasks(before_chunk)
        extra = store.hindsight_rollouts(before_chunk)
        return cls(
            points=np.concatenate([tasks.final_position, extra.points]),
            starts=np.concatenate([tasks.start, extra.starts]),
            thetas=np.concatenate([tasks.theta, extra.thetas]),
            n_tasks=len(tasks),
        )

    @classmethod
    def coerce(cls, examples: BabbledExamples | Mapping[str, Any]) -> BabbledExamples:
        """``examples`` itself, or built from the dict form of :meth:`to_dict`."""
        if isinstance(examples, cls):
            return examples
        assert not isinstance(examples, BabbledExamples)  # the dict form
        return cls(
            points=np.asarray(examples["points"]),
            starts=np.asarray(examples["starts"]),
            thetas=np.asarray(examples["thetas"]),
            n_tasks=int(examples.get("n_tasks", len(examples["points"]))),
        )

    def to_dict(self) -> dict[str, np.ndarray]:
        """Dict form: ``points``, ``starts``, ``thetas`` and ``n_tasks`` (0-d array)."""
        return {
            "points": self.points,
            "starts": self.starts,
            "thetas": self.thetas,
            "n_tasks": np.array(self.n_tasks),
        }


def examples_from_store(
    store: BabbleStore, before_chunk: int | None = None
) -> dict[str, np.ndarray]:
    """:meth:`BabbledExamples.from_store` in dict form (for existing callers)."""
    return BabbledExamples.from_store(store, before_chunk).to_dict()


def model_kinds() -> tuple[str, ...]:
    """The kinds ``rtla babble --model`` accepts: every registered model, the default first."""
    from rtla.rtm import MODEL_KINDS

    return (DEFAULT_MODEL, *sorted(set(MODEL_KINDS) - {DEFAULT_MODEL}))


def learns_from_examples(kind: str) -> bool:
    """Whether model ``kind`` is fitted to babbled examples (its ``fit`` takes ``points``,
    ``starts`` and ``thetas``); otherwise it trains itself through the task cost."""
    from rtla.rtm import model_class

    parameters = inspect.signature(cast(Any, model_class(kind)).fit).parameters
    return all(name in parameters for name in ("points", "starts", "thetas"))


def babbled_tasks_role(kind: str) -> str:
    """What the babbled tasks are for model ``kind``: ``"training"`` or ``"validation"``."""
    return "training" if learns_from_examples(kind) else "validation"


def fit_nearest(
    arm: Arm, settings: ReachSettings, examples: BabbledExamples | Mapping[str, Any]
) -> NearestNeighbourRTM | None:
    """A nearest-neighbour model of ``examples`` (None when there are none): the model
    that steers adaptive strategies and scores the learning curve."""
    from rtla.rtm.nearest import NearestNeighbourRTM

    examples = BabbledExamples.coerce(examples)
    if len(examples) == 0:
        return None
    return NearestNeighbourRTM(arm, settings).fit(examples.points, examples.starts, examples.thetas)


def fit_model(
    kind: str,
    arm: Arm,
    settings: ReachSettings,
    examples: BabbledExamples | Mapping[str, Any],
    config: BabbleConfig,
    *,
    train_steps: int | None = None,
    progress: TrainProgress | None = None,
    rollout: Any = None,
    checkpoint: Any = None,
    train_options: Mapping[str, Any] | None = None,
) -> ReachTaskModel:
    """The reach task model ``kind`` (:func:`model_kinds`) for a babbling run.

    A model fitted to examples reads ``examples``; a model that trains itself never
    does: it gets the run's start mode and range (and ``train_steps`` and any further
    ``train_options``, e.g. ``{"trainer": "torch"}``) and its seed.
    In a dynamic babble (``rollout``: the simulator) a model that trains itself on the
    kinematic closed form is then wrapped in a :class:`rtla.rtm.ServoCorrectedRTM`
    whose correction of the servo lag is learnt from roll-outs of that simulator.
    ``checkpoint`` (a file path) is given to a ``fit`` that takes one: the training
    checkpoints itself there and continues from it when it exists.
    """
    from rtla.rtm import model_class

    cls = cast(Any, model_class(kind))  # fit's signature differs by kind
    if learns_from_examples(kind):
        if train_options:
            raise ConfigurationError(
                f"training options {', '.join(sorted(train_options))} apply to a model that "
                f"trains itself (amortised), not to {kind}"
            )
        examples = BabbledExamples.coerce(examples)
        if len(examples) == 0:
            raise ConfigurationError("no babbled examples to fit a model to")
        return cls(arm, settings).fit(examples.points, examples.starts, examples.thetas)
    low, high = config.start_range
    training: dict[str, Any] = {
        "start_mode": "varying" if config.vary_start else "fixed",
        "start_range": max(abs(low), abs(high)),
    }
    if train_steps is not None:
        training["steps"] = train_steps
    training.update(train_options or {})
    options: dict[str, Any] = {"seed": config.seed, "progress": progress}
    if checkpoint is not None and "checkpoint" in inspect.signature(cls.fit).parameters:
        options["checkpoint"] = checkpoint
    model = cls(arm, settings, **training).fit(**options)
    if rollout is None:
        return model
    from rtla.rtm.servo import ServoCorrectedRTM
    from rtla.sampling import sample_starts

    def starts(count: int, rng: np.random.Generator) -> np.ndarray:
        return sample_starts(arm, count, rng, config.start_range)

    return ServoCorrectedRTM(arm, settings, base=model).fit(
        rollout, start_sampler=starts if config.vary_start else None, seed=config.seed
    )


def babbled_validation(
    model: ReachTaskModel, tasks: SolvedTasks, rollout: Any = None
) -> dict[str, float]:
    """One-shot success of ``model`` on the babbled goals (for a model not fitted to them,
    a validation set; for one fitted to them, its training error), executed by
    ``rollout`` (the closed form by default; a dynamic babble's simulator)."""
    if len(tasks) == 0:
        return {}
    task = model.task(tasks.goal, tasks.start, rollout=rollout)
    outcome = task.evaluate(model.predict(tasks.goal, tasks.start))
    return {
        "model_success_on_babbled_goals": float(np.mean(outcome["distance"] < task.radius)),
        "model_median_distance_on_babbled_goals_m": float(np.median(outcome["distance"])),
    }

"""Training the amortised model by gradient descent through the closed-form task cost.

    minimise  E_{goal, start} [ min_h J(theta_h(goal, start); goal, start) ]

on freshly sampled goals (and starts) every step. Three schedules shape the loss: the
reach weight ``k_T`` grows log-linearly from ``reach_weight_initial`` to its final value
over ``anneal_fraction`` of training (a large ``k_T`` from the start makes the landscape
stiff and trains badly); a soft min over heads anneals into a hard min over
``soft_fraction`` (so the heads specialise on branches); and the learning rate follows a
one-cycle schedule (:func:`rtla.rtm.amortised.network.one_cycle_learning_rate`).
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import os
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np

from rtla.arms.base import Arm
from rtla.errors import ConfigurationError
from rtla.rtm.amortised.checkpoint import TrainingCheckpoint
from rtla.rtm.amortised.checkpoint import interval as checkpoint_interval
from rtla.rtm.amortised.costs import posture_cost, theta_cost
from rtla.rtm.amortised.network import MLP, Adam, one_cycle_learning_rate
from rtla.rtm.amortised.settings import AmortisedSettings
from rtla.sampling import sample_annulus, sample_goals, sample_starts

if TYPE_CHECKING:
    from rtla.rtm.amortised.model import AmortisedRTM

#: Called every ``eval_every`` steps with (step, total steps, record dict).
TrainProgress = Callable[[int, int, dict[str, float]], None]

#: Goals drawn once for an arm whose reachable set is not an annulus (FK of uniform
#: configurations, density-corrected), from which every training batch samples: one
#: FK pool instead of one per step.
GOAL_POOL = 200_000


class TaskSampler:
    """Training goals and starts for an arm (:mod:`rtla.sampling`): fresh goals uniform
    over the reachable annulus, or draws from a pool of FK goals when the reachable
    set is not an annulus (:meth:`rtla.Arm.reachable_annulus`); starts uniform in
    ``[-spread, spread]`` per joint, within the arm's position limits."""

    def __init__(self, arm: Arm, rng: np.random.Generator) -> None:
        self.arm = arm
        #: ``(inner, outer)`` radii of the reachable annulus, or None (then a goal pool).
        self.annulus = arm.reachable_annulus()
        self.pool = None if self.annulus is not None else sample_goals(arm, GOAL_POOL, rng)

    def goals(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """``count`` goals ``(count, p)`` (the draws of :func:`rtla.sampling.sample_goals`)."""
        if self.annulus is not None:
            return sample_annulus(count, *self.annulus, rng)
        assert self.pool is not None
        return self.pool[rng.integers(0, self.pool.shape[0], count)]

    def starts(self, count: int, spread: float, rng: np.random.Generator) -> np.ndarray:
        """``count`` starts ``(count, N)``."""
        return sample_starts(self.arm, count, rng, (-spread, spread))


class Schedules:
    """The reach weight, head temperature and learning rate at a fraction of training."""

    def __init__(self, settings: AmortisedSettings, task_reach_weight: float) -> None:
        self.settings = settings
        self.final_weight = task_reach_weight * settings.reach_weight_boost
        self.initial_weight = min(settings.reach_weight_initial, self.final_weight)
        self.log_ratio = math.log(self.final_weight / self.initial_weight)

    def reach_weight(self, fraction: float) -> float:
        """``k_T``: log-linear from the initial to the final weight over ``anneal_fraction``."""
        anneal = self.settings.anneal_fraction
        if anneal > 0:
            weight = self.initial_weight * math.exp(self.log_ratio * min(1.0, fraction / anneal))
        else:
            weight = self.final_weight
        return min(weight, self.final_weight)

    def temperature(self, fraction: float) -> float:
        """Soft-min temperature: linear from ``soft_temperature`` to 0 over ``soft_fraction``."""
        settings = self.settings
        if settings.soft_fraction <= 0:
            return 0.0
        return settings.soft_temperature * max(0.0, 1.0 - fraction / settings.soft_fraction)

    def learning_rate(self, fraction: float) -> float:
        """The one-cycle learning rate."""
        settings = self.settings
        return one_cycle_learning_rate(
            fraction, settings.learning_rate, settings.warmup_fraction, settings.final_lr_fraction
        )


def head_weights(cost: np.ndarray, tau: float, keep_alive: float) -> np.ndarray:
    """Loss weight of every head ``(batch, H)``: ``softmax(-(J_h - min J) / tau)``, or a
    hard min for ``tau`` ~ 0, plus ``keep_alive / H``, averaged over the batch (the head
    weights are not differentiated)."""
    batch, heads = cost.shape
    if tau > 1e-6:
        weights = np.exp(-(cost - cost.min(axis=1, keepdims=True)) / tau)
        weights /= weights.sum(axis=1, keepdims=True)
    else:
        weights = np.zeros_like(cost)
        weights[np.arange(batch), np.argmin(cost, axis=1)] = 1.0
    weights += keep_alive / heads
    weights *= 1.0 / batch
    return weights


class Validation:
    """Scores the model on held-out goals while it trains (its learning curve); wall
    times count from ``started`` (a :func:`time.perf_counter` reading)."""

    def __init__(
        self,
        model: AmortisedRTM,
        goals: np.ndarray,
        starts: np.ndarray,
        progress: TrainProgress | None,
        started: float,
    ) -> None:
        self.model = model
        self.goals, self.starts = goals, np.ascontiguousarray(starts)
        self.progress = progress
        self.radius = model.settings.convergence_radius(model.arm)
        self.started = started
        self.history: dict[str, list[float]] = {
            "step": [],
            "reach_weight": [],
            "success": [],
            "median_error_m": [],
            "wall_time_s": [],
        }

    def record(self, step: int, weight: float) -> None:
        """Score the held-out goals after ``step`` steps (nothing without goals)."""
        if self.goals.shape[0] == 0:
            return
        model = self.model
        thetas = model.predict(self.goals, self.starts)
        final = self.starts + np.einsum("b,gbn->gn", model.closed_form.h, thetas)
        error = np.linalg.norm(model.arm.forward(final) - self.goals, axis=-1)
        entry = {
            "step": step,
            "reach_weight": weight,
            "success": float(np.mean(error < self.radius)),
            "median_error_m": float(np.median(error)),
            "wall_time_s": time.perf_counter() - self.started,
        }
        for key, value in entry.items():
            self.history[key].append(float(value))
        if self.progress is not None:
            self.progress(step, model.training.steps, entry)


def _starts(
    model: AmortisedRTM, sampler: TaskSampler, count: int, rng: np.random.Generator
) -> np.ndarray:
    """Starts of ``count`` training (or validation) tasks."""
    if model.training.start_mode == "varying":
        return sampler.starts(count, model.training.start_range, rng)
    return np.broadcast_to(model.fixed_start, (count, model.arm.n_joints))


def training_gradient(
    model: AmortisedRTM, goals: np.ndarray, starts: np.ndarray, weight: float, tau: float
) -> list[np.ndarray]:
    """The gradient of one training step: the head-weighted closed-form cost of a batch
    of tasks with respect to every weight array of ``model.net``, in the precision of
    the network's weights (float32 in training; float64 for checks against autodiff)."""
    settings = model.training
    net = model.net
    assert net is not None
    dtype = net.weights[0].dtype.type
    batch = goals.shape[0]
    out, cache = model.head_outputs(goals, starts, keep=True)
    g32 = goals.astype(dtype)[:, None]
    s32 = starts.astype(dtype)[:, None]
    cost_fn = posture_cost if settings.output == "posture" else theta_cost
    cost, grad, _ = cost_fn(
        model.closed_form, out.astype(dtype, copy=False), s32, g32, dtype(weight), True
    )
    assert grad is not None
    weights = head_weights(cost, tau, settings.keep_alive)
    grad *= weights.reshape(*weights.shape, *([1] * (grad.ndim - 2)))
    if settings.output == "theta":
        grad *= model.theta_scale
    return net.backward(grad.reshape(batch, -1).astype(dtype, copy=False), cache)


class Stepper(Protocol):
    """One trainer's gradient steps on ``model.net`` (whose weights it updates in place)."""

    def step(
        self,
        goals: np.ndarray,
        starts: np.ndarray,
        weight: float,
        tau: float,
        learning_rate: float,
    ) -> None:
        """One optimiser step on the head-weighted cost of one batch of tasks."""

    def finish(self) -> None:
        """Leave the final weights in ``model.net`` (float32 numpy arrays)."""


class NumpyStepper:
    """The hand-derived trainer: :func:`training_gradient` and the numpy :class:`Adam`."""

    def __init__(self, model: AmortisedRTM) -> None:
        assert model.net is not None
        self.model = model
        self.optimiser = Adam(model.net.weights)

    def step(
        self,
        goals: np.ndarray,
        starts: np.ndarray,
        weight: float,
        tau: float,
        learning_rate: float,
    ) -> None:
        """One Adam step on the head-weighted closed-form cost of one batch of tasks."""
        assert self.model.net is not None
        grads = training_gradient(self.model, goals, starts, weight, tau)
        self.optimiser.step(self.model.net.weights, grads, learning_rate)

    def finish(self) -> None:
        """Nothing to do: the weights are updated in place."""


#: Every trainer (:attr:`AmortisedSettings.trainer`): the module and class of its
#: stepper (imported only when chosen) and the package it needs with the extra that
#: installs it (None: the core's own numpy).
TRAINERS: dict[str, tuple[str, str, tuple[str, str] | None]] = {
    "numpy": (__name__, "NumpyStepper", None),
    "torch": ("rtla.rtm.amortised.autodiff.trainer", "TorchStepper", ("torch", "autodiff")),
}


def _installed(package: str) -> bool:
    try:
        return importlib.util.find_spec(package) is not None
    except (ImportError, ValueError):  # a package blocked in sys.modules
        return False


def require_trainer(name: str) -> None:
    """Raise :class:`rtla.errors.ConfigurationError` (one line naming the extra) when
    the package trainer ``name`` needs is not installed; imports nothing."""
    if name not in TRAINERS:
        raise ConfigurationError(f"trainer must be one of {', '.join(TRAINERS)}; got {name!r}")
    needs = TRAINERS[name][2]
    if needs is not None and not _installed(needs[0]):
        raise ConfigurationError(
            f"the {name} trainer needs {needs[0]}, which is not installed: "
            f"pip install 'rtla[{needs[1]}]' (or use trainer numpy)"
        )


def make_stepper(model: AmortisedRTM) -> Stepper:
    """The stepper of ``model.training.trainer`` for ``model`` (its network initialised)."""
    name = model.training.trainer
    require_trainer(name)
    module, cls, _ = TRAINERS[name]
    return cast(Stepper, getattr(importlib.import_module(module), cls)(model))


def train(
    model: AmortisedRTM,
    seed: int | np.random.Generator | None = 0,
    progress: TrainProgress | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
) -> None:
    """Train ``model`` (a fresh network) by gradient descent through the closed-form cost.

    Sets ``model.net``, ``model.history`` and ``model.training_time_s``.

    Parameters
    ----------
    model
        The model to train (its ``training`` settings give the network and budget).
    seed
        Seed (or generator) of initialisation and sampling.
    progress
        Called every ``eval_every`` steps with (step, steps, record).
    checkpoint
        A file for checkpoints (:mod:`rtla.rtm.amortised.checkpoint`): written every
        10 % of the steps; a checkpoint of this same training found there is continued
        from, with the same result as an uninterrupted training. The numpy trainer's
        only (the torch trainer keeps its optimiser state in torch: not checkpointed).
    """
    settings = model.training
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    if settings.trainer != "numpy":
        checkpoint = None
    saver = None if checkpoint is None else TrainingCheckpoint(checkpoint, _fingerprint(model, rng))
    started = time.perf_counter()
    sizes = [model.n_inputs, *[settings.hidden] * settings.layers, model.n_outputs]
    model.net = MLP.initialise(sizes, rng, output_scale=0.5)
    stepper = make_stepper(model)
    validation_rng = np.random.default_rng(rng.integers(2**63))
    sampler = TaskSampler(model.arm, rng)
    count = settings.validation_goals
    validation_goals = sampler.goals(count, validation_rng)
    validation_starts = _starts(model, sampler, count, validation_rng)
    validation = Validation(model, validation_goals, validation_starts, progress, started)
    schedules = Schedules(settings, model.settings.reach_weight)
    first, spent = 0, 0.0
    optimiser = getattr(stepper, "optimiser", None)
    if saver is not None and optimiser is not None:  # continue an interrupted training
        first, spent = saver.restore(model.net, optimiser, rng, validation.history)
    every = checkpoint_interval(settings.steps)
    weight = schedules.reach_weight(first / settings.steps) if first else schedules.initial_weight
    for step in range(first, settings.steps):
        fraction = step / settings.steps
        weight = schedules.reach_weight(fraction)
        goals = sampler.goals(settings.batch, rng)
        starts = _starts(model, sampler, settings.batch, rng)
        stepper.step(
            goals,
            starts,
            weight,
            schedules.temperature(fraction),
            schedules.learning_rate(fraction),
        )
        if (step + 1) % settings.eval_every == 0 or step == 0:
            validation.record(step + 1, weight)
        if saver is not None and optimiser is not None:
            if (step + 1) % every == 0 and step + 1 < settings.steps:
                elapsed = spent + time.perf_counter() - started
                saver.save(step + 1, model.net, optimiser, rng, validation.history, elapsed)
    stepper.finish()
    if count and validation.history["step"][-1] != settings.steps:
        validation.record(settings.steps, weight)
    model.history = validation.history
    model.training_time_s = spent + time.perf_counter() - started


def _fingerprint(model: AmortisedRTM, rng: np.random.Generator) -> dict[str, Any]:
    """What identifies a training: settings, arm, task settings, the generator's state."""
    return {
        "arm": model.arm.spec,
        "training": model.training.to_dict(),
        "reach": model.settings.to_dict(),
        "fixed_start": np.asarray(model.fixed_start, dtype=float).tolist(),
        "rng": rng.bit_generator.state,
    }


__all__ = [
    "GOAL_POOL",
    "TRAINERS",
    "NumpyStepper",
    "Stepper",
    "TaskSampler",
    "TrainProgress",
    "make_stepper",
    "require_trainer",
    "train",
    "training_gradient",
]

"""The settings of the amortised reach task model: network, training budget, schedules."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from rtla._validate import choice, integer, positive
from rtla.errors import ConfigurationError

#: Where training starts come from: one fixed start, or uniform in a range.
START_MODES = ("fixed", "varying")
#: What the network predicts: final postures (theta in closed form) or theta itself.
OUTPUTS = ("posture", "theta")
#: Aim corrections of a model file written before :attr:`AmortisedSettings.aim_corrections`
#: existed (it predicts as it always did).
LEGACY_AIM_CORRECTIONS = 0
#: Settings that only shape the query, not the training (a trained network serves any).
QUERY_SETTINGS = ("aim_corrections",)
#: Who differentiates the training cost: the hand-derived numpy gradients, or PyTorch's
#: autograd (the ``autodiff`` extra; inference stays numpy either way).
TRAINERS = ("numpy", "torch")


@dataclass(frozen=True)
class AmortisedSettings:
    """How the amortised model is built and trained.

    Parameters
    ----------
    hidden, layers
        Width and number of hidden layers of the MLP (SiLU activations).
    heads
        Number of candidate outputs; the cheapest (closed-form cost) is used.
    output
        ``"posture"`` (predict final postures; theta is the minimum-effort profile
        for the actual start) or ``"theta"`` (predict the B x N parameters; for a cost
        without a joint-limit term: no position limits, or ``limit_weight=0``).
    steps, batch
        Gradient steps and freshly sampled tasks per step.
    learning_rate, warmup_fraction, final_lr_fraction
        Adam with a one-cycle schedule: linear warm-up to ``learning_rate`` over
        ``warmup_fraction`` of the steps, then cosine decay to
        ``final_lr_fraction * learning_rate``.
    reach_weight_initial, anneal_fraction
        ``k_T`` grows log-linearly from ``reach_weight_initial`` to its final value
        (see ``reach_weight_boost``) over the first ``anneal_fraction`` of the steps.
    reach_weight_boost
        Train towards ``reach_weight_boost`` times the task's ``k_T`` (1: the task's
        own). A larger ``k_T`` trades a negligible amount of the task's cost (a reach
        error of 1 mm costs 0.01 at k_T = 1e4) for precision; heads are still chosen,
        and the model evaluated, with the task's own cost.
    soft_fraction, soft_temperature
        The loss weights heads by ``softmax(-(J_h - min J) / tau)``; tau decays
        linearly from ``soft_temperature`` to 0 (hard min) over ``soft_fraction``.
    keep_alive
        Weight of the mean over all heads added to the loss (keeps losing heads
        trainable).
    start_mode, start_range
        ``"fixed"``: every task starts at ``fixed_start`` (the arm's default when
        None); ``"varying"``: starts uniform in ``[-start_range, start_range]^N``
        (within the arm's position limits, :func:`rtla.sampling.sample_starts`).
    validation_goals, eval_every
        Size of the held-out set scored during training, and how often (the
        learning curve in :attr:`AmortisedRTM.history`).
    trainer
        Who computes the training gradients: ``"numpy"`` (hand-derived, no extra
        dependency) or ``"torch"`` (PyTorch autograd through the same cost, plus the
        velocity/acceleration/jerk-limit and rest terms the task charges; needs the
        ``autodiff`` extra). Same network, file format and numpy inference either way.
    aim_corrections
        Query time only (training is the same): after the roll-out check has picked a
        head, the forward kinematics of its posture measures the miss, and the network
        is asked again, for the same head, for the goal shifted against the miss
        accumulated so far ("aiming off", no inverse kinematics and no Jacobian); the
        new answer is kept for a goal where its forward kinematics ends closer to the
        goal than the answer so far. 0 gives the network's answer as it is; model files saved
        before this setting existed load with 0 (:data:`LEGACY_AIM_CORRECTIONS`).
    """

    hidden: int = 128
    layers: int = 4
    heads: int = 8
    output: str = "posture"
    steps: int = 6000
    batch: int = 1024
    learning_rate: float = 2e-3
    warmup_fraction: float = 0.05
    final_lr_fraction: float = 0.01
    reach_weight_initial: float = 10.0
    reach_weight_boost: float = 10.0
    anneal_fraction: float = 0.6
    soft_fraction: float = 0.5
    soft_temperature: float = 0.3
    keep_alive: float = 1e-3
    start_mode: str = "fixed"
    start_range: float = math.pi / 2
    fixed_start: tuple[float, ...] | None = None
    validation_goals: int = 1000
    eval_every: int = 250
    trainer: str = "numpy"
    aim_corrections: int = 2

    def __post_init__(self) -> None:
        integer(self.hidden, "hidden", minimum=1)
        integer(self.layers, "layers", minimum=1)
        integer(self.heads, "heads", minimum=1)
        choice(self.output, "output", OUTPUTS)
        integer(self.steps, "steps", minimum=1)
        integer(self.batch, "batch", minimum=1)
        positive(self.learning_rate, "learning_rate")
        positive(self.reach_weight_initial, "reach_weight_initial")
        positive(self.reach_weight_boost, "reach_weight_boost")
        choice(self.start_mode, "start_mode", START_MODES)
        positive(self.start_range, "start_range")
        positive(self.soft_temperature, "soft_temperature", allow_zero=True)
        positive(self.keep_alive, "keep_alive", allow_zero=True)
        integer(self.validation_goals, "validation_goals", minimum=0)
        integer(self.eval_every, "eval_every", minimum=1)
        choice(self.trainer, "trainer", TRAINERS)
        integer(self.aim_corrections, "aim_corrections", minimum=0)
        for name in ("warmup_fraction", "final_lr_fraction", "anneal_fraction", "soft_fraction"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ConfigurationError(f"{name} must be in [0, 1], got {value}")
        if self.fixed_start is not None:
            object.__setattr__(self, "fixed_start", tuple(float(v) for v in self.fixed_start))

    @classmethod
    def from_kwargs(cls, **settings: Any) -> AmortisedSettings:
        """Build from keyword arguments, naming any unknown one."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(settings) - known)
        if unknown:
            raise ConfigurationError(
                f"unknown amortised-model setting(s) {', '.join(unknown)}; "
                f"known: {', '.join(sorted(known))}"
            )
        return cls(**settings)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (for JSON metadata)."""
        data = asdict(self)
        data["fixed_start"] = None if self.fixed_start is None else list(self.fixed_start)
        return data


__all__ = [
    "LEGACY_AIM_CORRECTIONS",
    "OUTPUTS",
    "QUERY_SETTINGS",
    "START_MODES",
    "TRAINERS",
    "AmortisedSettings",
]

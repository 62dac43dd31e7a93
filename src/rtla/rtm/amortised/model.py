"""The amortised reach task model: features, heads, prediction and the model file.

The network maps goal (and, with varying starts, start) features to ``heads`` candidate
outputs: final postures (``output="posture"``; theta is the minimum-effort profile for
the actual start) or the B x N parameters (``output="theta"``). At query time a
roll-out check -- the closed-form cost of every head, no inverse kinematics -- picks
the cheapest. Training is :func:`rtla.rtm.amortised.training.train`.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from rtla.arms.base import Arm
from rtla.errors import ConfigurationError
from rtla.rtm.amortised.costs import ClosedForm, posture_cost, theta_cost
from rtla.rtm.amortised.network import MLP
from rtla.rtm.amortised.selection import kept_clear, selection_cost
from rtla.rtm.amortised.settings import LEGACY_AIM_CORRECTIONS, AmortisedSettings
from rtla.rtm.amortised.training import TrainProgress, train
from rtla.rtm.base import ReachTaskModel, register_model
from rtla.task import ReachSettings

#: Goals per block in batched prediction (keeps the intermediate arrays in cache).
PREDICT_CHUNK = 2048


@register_model
class AmortisedRTM(ReachTaskModel):
    """Reach task model trained through the closed-form task cost.

    Parameters
    ----------
    arm
        Any arm (planar or spatial); ``output="theta"`` needs a cost without a
        joint-limit term (no position limits, or ``limit_weight=0``).
    settings
        The :class:`rtla.ReachSettings` (basis, cost weights, R_c) to train for.
    training
        :class:`AmortisedSettings`; or give its fields as keywords.
    **kwargs
        Fields of :class:`AmortisedSettings` (``heads``, ``steps``, ``start_mode``...).

    Examples
    --------
    >>> import rtla
    >>> arm = rtla.arm_from_spec("planar:0.5,0.3,0.2")
    >>> model = AmortisedRTM(arm, steps=50, hidden=16, batch=64, validation_goals=0).fit(seed=0)
    >>> model.predict([[0.3, 0.4], [-0.5, 0.1]]).shape
    (2, 5, 3)
    """

    kind = "amortised"

    def __init__(
        self,
        arm: Arm,
        settings: ReachSettings | None = None,
        training: AmortisedSettings | None = None,
        **kwargs: Any,
    ) -> None:
        if training is not None and kwargs:
            raise ConfigurationError("give either training= or keyword settings, not both")
        super().__init__(arm, settings)
        self.training = (
            training if training is not None else AmortisedSettings.from_kwargs(**kwargs)
        )
        fixed = self.training.fixed_start
        if fixed is not None and len(fixed) != arm.n_joints:
            raise ConfigurationError(
                f"fixed_start must have {arm.n_joints} values, got {len(fixed)}"
            )
        self.fixed_start = (
            np.asarray(fixed, dtype=float) if fixed is not None else arm.default_start()
        )
        #: The closed-form pieces of the cost the model is trained on and selects heads by.
        self.closed_form = ClosedForm(arm, self.settings)
        self._reach = arm.reach  # scales the goal features (a chain computes it per call)
        if self.training.output == "theta" and self.closed_form.limits is not None:
            raise ConfigurationError(
                f"{arm.spec} has position limits: the amortised model needs "
                "output='posture' (the theta output has no joint-limit term)"
            )
        #: The network (None until fitted or loaded).
        self.net: MLP | None = None
        #: Learning curve: equal-length lists ``step``, ``reach_weight``, ``success``,
        #: ``median_error_m``, ``wall_time_s`` (scored on held-out goals while training).
        self.history: dict[str, list[float]] = {}
        self.training_time_s = 0.0

    @property
    def is_fitted(self) -> bool:
        """Whether the network has weights."""
        return self.net is not None

    # ----------------------------------------------------------------- features
    @property
    def n_inputs(self) -> int:
        """Size of the feature vector."""
        n = self.arm.n_joints
        return 2 * self.arm.dim + 1 + (3 * n if self.training.start_mode == "varying" else 0)

    @property
    def n_outputs(self) -> int:
        """Network outputs: heads x N (postures) or heads x B x N (thetas)."""
        per_head = self.arm.n_joints * (
            1 if self.training.output == "posture" else self.closed_form.b
        )
        return self.training.heads * per_head

    def features(self, goals: np.ndarray, starts: np.ndarray) -> np.ndarray:
        """The network's input for goals ``(G, p)`` and starts ``(G, N)``: scaled goal,
        radius and direction (and, with varying starts, sin, cos and scaled start), float32."""
        scaled = goals / self._reach
        radius = np.sqrt((scaled * scaled).sum(axis=-1, keepdims=True))
        direction = scaled / np.maximum(radius, 1e-9)
        parts = [scaled, 2.0 * radius - 1.0, direction]
        if self.training.start_mode == "varying":
            parts += [np.sin(starts), np.cos(starts), starts / self.training.start_range]
        return np.concatenate(parts, axis=-1).astype(np.float32)

    def head_outputs(
        self, goals: np.ndarray, starts: np.ndarray, keep: bool = False
    ) -> tuple[np.ndarray, list]:
        """Raw head outputs for goals ``(G, p)`` and the starts the network sees
        ``(G, N)``: postures ``(G, H, N)`` or thetas ``(G, H, B, N)`` (float32), and the
        network's caches for backpropagation when ``keep`` (else an empty list)."""
        assert self.net is not None
        features = self.features(goals, starts)
        if keep:
            out, cache = self.net.forward(features, keep=True)
        else:
            out, cache = self.net.infer(features), []
        heads = out.reshape(goals.shape[0], *self.head_shape)
        if self.training.output == "posture":
            return heads, cache
        # theta units: ``scale * out`` moves a joint by about ``out`` rad
        return self.theta_scale * heads, cache

    @property
    def head_shape(self) -> tuple[int, ...]:
        """Shape of one goal's raw network output: ``(H, N)`` postures or ``(H, B, N)``
        thetas (before :attr:`theta_scale`)."""
        n = self.arm.n_joints
        if self.training.output == "posture":
            return (self.training.heads, n)
        return (self.training.heads, self.closed_form.b, n)

    @property
    def theta_scale(self) -> np.float32:
        """Scale of the theta output: ``scale * out`` moves a joint by about ``out`` rad."""
        return np.float32(1.0 / self.closed_form.h.sum())

    # --------------------------------------------------------------- prediction
    def predict_candidates(self, goals: Any, starts: Any = None) -> dict[str, np.ndarray]:
        """Every head's theta and its closed-form cost (the roll-out check).

        Returns
        -------
        dict
            ``thetas`` ``(G, H, B, N)``, ``cost`` ``(G, H)`` (eq. 3 with the model's
            weights) and ``distance`` ``(G, H)`` in metres.
        """
        if not self.is_fitted:
            raise ConfigurationError("AmortisedRTM must be fitted before predicting")
        goals, starts, _ = self.prepare(goals, starts)
        return self._candidates(goals, np.ascontiguousarray(starts))

    def _model_starts(self, starts: np.ndarray) -> np.ndarray:
        """The starts the network sees: the fixed start ``(1, N)``, or the actual ones."""
        if self.training.start_mode == "fixed":
            return self.fixed_start[None]
        return starts

    def _candidates(
        self, goals: np.ndarray, starts: np.ndarray, thetas: bool = True
    ) -> dict[str, np.ndarray]:
        heads, _ = self.head_outputs(goals, self._model_starts(starts))
        return self._cost_heads(heads, goals, starts, thetas)

    def _executable(self, heads: np.ndarray, starts: np.ndarray) -> np.ndarray:
        """Raw head outputs ``(G, H, ...)`` as what is executed from ``starts``: final
        postures ``(G, H, N)``, or thetas ``(G, H, B, N)`` (for a fixed-start model plus
        the minimum-effort move from the fixed start to the actual one), float64."""
        executable = heads.astype(float)
        if self.training.output == "theta" and self.training.start_mode == "fixed":
            # same final postures from the actual start: add the minimum-effort move
            shift = self.closed_form.thetas_from_postures(self._model_starts(starts), starts)
            executable += shift[:, None]
        return executable

    def _cost_heads(
        self, heads: np.ndarray, goals: np.ndarray, starts: np.ndarray, thetas: bool = True
    ) -> dict[str, np.ndarray]:
        """Closed-form cost and distance (to ``goals``) of raw head outputs ``(G, H, ...)``
        executed from ``starts``; the postures and where they reach (posture output) and
        the thetas (when asked)."""
        closed = self.closed_form
        weight = self.settings.reach_weight
        executable = self._executable(heads, starts)
        out: dict[str, np.ndarray] = {}
        if self.training.output == "posture":
            # the heads' forward kinematics, kept: the aim corrections start from it
            reached = self.arm.forward(executable.reshape(-1, self.arm.n_joints))
            reached = reached.reshape(*executable.shape[:-1], self.arm.dim)
            cost, _, distance = posture_cost(
                closed, executable, starts[:, None], goals[:, None], weight, False, reached
            )
            out["postures"], out["reached"] = executable, reached
            if thetas:
                out["thetas"] = closed.thetas_from_postures(executable, starts[:, None])
        else:
            cost, _, distance = theta_cost(
                closed, executable, starts[:, None], goals[:, None], weight, False
            )
            out["thetas"] = executable
        out.update(cost=cost, distance=distance)
        return out

    def _predict(self, goals: np.ndarray, starts: np.ndarray) -> np.ndarray:
        """The cheapest head's theta for every goal, ``(G, B, N)`` (in cache-sized chunks),
        after :attr:`AmortisedSettings.aim_corrections` aim corrections; with the task's
        self-collision term (k_S > 0) charged on each head's path
        (:mod:`rtla.rtm.amortised.selection`)."""
        out = np.empty((goals.shape[0], *self.theta_shape))
        for begin in range(0, goals.shape[0], PREDICT_CHUNK):
            end = begin + PREDICT_CHUNK
            chunk_goals, chunk_starts = goals[begin:end], starts[begin:end]
            candidates = self._candidates(chunk_goals, chunk_starts, thetas=False)
            best = np.argmin(selection_cost(self, candidates, chunk_starts), axis=1)
            key = "postures" if "postures" in candidates else "thetas"
            rows = np.arange(best.size)
            chosen = candidates[key][rows, best]
            if self.training.aim_corrections:
                reached = candidates["reached"][rows, best] if "reached" in candidates else None
                aimed = self._aim(chunk_goals, chunk_starts, best, chosen, reached)
                chosen = kept_clear(self, chunk_goals, chunk_starts, chosen, aimed)
            if key == "postures":
                out[begin:end] = self.closed_form.thetas_from_postures(chosen, chunk_starts)
            else:
                out[begin:end] = chosen
        return out

    def _aim(
        self,
        goals: np.ndarray,
        starts: np.ndarray,
        head: np.ndarray,
        chosen: np.ndarray,
        reached: np.ndarray | None = None,
    ) -> np.ndarray:
        """:attr:`AmortisedSettings.aim_corrections` aim corrections of the answers
        ``chosen`` (postures ``(G, N)`` or thetas ``(G, B, N)``) of heads ``head``
        ``(G,)``: the same head asked for the goal shifted against the miss accumulated
        so far, its answer kept where it ends closer to the goal. ``reached``: where
        ``chosen`` ends ``(G, p)``, when known."""
        rows = np.arange(head.size)
        model_starts = self._model_starts(starts)
        chosen = chosen.copy()  # updated in place below; the caller's array is left alone
        if reached is None:
            reached = self._reached(chosen, starts)
        miss = reached - goals
        distance = np.sqrt((miss * miss).sum(axis=-1))
        target = goals
        for _ in range(self.training.aim_corrections):
            target = target - miss
            heads, _ = self.head_outputs(target, model_starts)
            again = self._executable(heads[rows, head][:, None], starts)[:, 0]
            again_miss = self._reached(again, starts)
            again_miss -= goals
            again_distance = np.sqrt((again_miss * again_miss).sum(axis=-1))
            closer = again_distance < distance
            np.copyto(chosen, again, where=_column(closer, chosen.ndim))
            np.copyto(miss, again_miss, where=closer[:, None])
            np.copyto(distance, again_distance, where=closer)
        return chosen

    def _reached(self, chosen: np.ndarray, starts: np.ndarray) -> np.ndarray:
        """Where the chosen postures ``(G, N)`` or thetas ``(G, B, N)`` end, ``(G, p)``."""
        if self.training.output == "posture":
            return self.arm.forward(chosen)
        return self.arm.forward(starts + np.einsum("b,gbn->gn", self.closed_form.h, chosen))

    # ------------------------------------------------------------------- saving
    def config(self) -> dict[str, Any]:
        """Hyper-parameters, learning curve and training time (JSON-able)."""
        return {
            "training": self.training.to_dict(),
            "history": self.history,
            "training_time_s": self.training_time_s,
        }

    def arrays(self) -> dict[str, np.ndarray]:
        """The weight arrays, named ``w0, b0, w1, b1, ...`` (float32)."""
        if self.net is None:
            return {}
        out = {}
        for i in range(len(self.net.weights) // 2):
            out[f"w{i}"] = self.net.weights[2 * i]
            out[f"b{i}"] = self.net.weights[2 * i + 1]
        return out

    @classmethod
    def from_config(
        cls,
        config: dict[str, Any],
        arrays: dict[str, np.ndarray],
        arm: Arm,
        settings: ReachSettings,
    ) -> AmortisedRTM:
        """Rebuild from :meth:`config` and :meth:`arrays`."""
        training = {"aim_corrections": LEGACY_AIM_CORRECTIONS, **config["training"]}
        model = cls(arm, settings, AmortisedSettings.from_kwargs(**training))
        pairs = sum(1 for key in arrays if key.startswith("w"))
        if pairs:
            weights = []
            for i in range(pairs):
                weights += [np.asarray(arrays[f"w{i}"]), np.asarray(arrays[f"b{i}"])]
            sizes = [weights[0].shape[0], *[w.shape[1] for w in weights[::2]]]
            if sizes[0] != model.n_inputs or sizes[-1] != model.n_outputs:
                raise ConfigurationError(
                    f"amortised model arrays have {sizes[0]} inputs / {sizes[-1]} outputs, "
                    f"the settings need {model.n_inputs} / {model.n_outputs}"
                )
            model.net = MLP([w.astype(np.float32) for w in weights])
        model.history = {k: list(v) for k, v in (config.get("history") or {}).items()}
        model.training_time_s = float(config.get("training_time_s", 0.0))
        return model

    # ----------------------------------------------------------------- training
    def fit(
        self,
        seed: int | np.random.Generator | None = 0,
        progress: TrainProgress | None = None,
        checkpoint: str | os.PathLike[str] | None = None,
    ) -> AmortisedRTM:
        """Train by gradient descent through the closed-form cost; returns ``self``.

        Parameters
        ----------
        seed
            Seed of initialisation and sampling.
        progress
            Called every ``eval_every`` steps with (step, steps, record).
        checkpoint
            A checkpoint file: written every 10 % of the steps, continued from when it
            holds a checkpoint of this same training (:mod:`rtla.rtm.amortised.checkpoint`).
        """
        train(self, seed, progress, checkpoint)
        return self


def _column(mask: np.ndarray, ndim: int) -> np.ndarray:
    """``(G,)`` mask shaped to broadcast over ``(G, ...)`` arrays of ``ndim`` dimensions."""
    return mask.reshape(-1, *([1] * (ndim - 1)))


__all__ = ["PREDICT_CHUNK", "AmortisedRTM"]

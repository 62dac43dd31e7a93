"""The amortised model's query-time choice with the task's self-collision term.

With ``collision_weight`` (k_S) > 0 in the model's :class:`rtla.ReachSettings` and an arm
with collision geometry, the roll-out check that picks a head charges the task's own
self-collision term (:func:`rtla.collision.collision_cost_term`: the capsule proxy,
its margin, every policy step) on each head's whole path, beside the closed-form cost
it already uses; and an aim correction is kept only where it does not raise that
total. With k_S = 0 (every model file written before) nothing here runs, and the
model predicts exactly as before.

Both work on the model's kinematic closed form, so a head's path is a few matrix
products: for a final posture ``q_T`` executed as the minimum-effort profile ``v``,
``q_k = q_0 + (P v)_k (q_T - q_0)`` with the position matrix ``P`` (``(M + 1, B)``);
for a theta output, ``q_k = q_0 + P_k theta``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from rtla.rtm.amortised.costs import posture_cost, theta_cost

if TYPE_CHECKING:
    from rtla.rtm.amortised.model import AmortisedRTM


def collision_term(model: AmortisedRTM) -> Callable[[np.ndarray], np.ndarray] | None:
    """The task's self-collision cost of joint paths ``(..., M + 1, N) -> (...)`` for
    the model's k_S, or ``None`` when k_S = 0 or the arm has no collision geometry."""
    weight = model.settings.collision_weight
    if weight == 0:
        return None
    from rtla.collision.terms import collision_cost_term

    return collision_cost_term(model.arm, weight=weight)


def answer_paths(model: AmortisedRTM, answers: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """The joint paths ``(G, H, M + 1, N)`` of executable answers from ``starts``
    ``(G, N)``: final postures ``(G, H, N)`` or thetas ``(G, H, B, N)``."""
    closed = model.closed_form
    positions = closed.rollout.position_matrix  # (M + 1, B)
    origin = starts[:, None, None, :]
    if model.training.output == "posture":
        fraction = positions @ closed.profile  # (M + 1,): 0 at the start, 1 at T
        return origin + fraction[:, None] * (answers - starts[:, None])[:, :, None, :]
    return origin + np.einsum("kb,ghbn->ghkn", positions, answers)


def selection_cost(
    model: AmortisedRTM, candidates: dict[str, np.ndarray], starts: np.ndarray
) -> np.ndarray:
    """The cost ``(G, H)`` the heads are chosen by: the candidates' closed-form
    ``cost``, plus with k_S > 0 the self-collision term of each head's path."""
    term = collision_term(model)
    if term is None:
        return candidates["cost"]
    answers = candidates["postures" if "postures" in candidates else "thetas"]
    return candidates["cost"] + term(answer_paths(model, answers, starts))


def kept_clear(
    model: AmortisedRTM,
    goals: np.ndarray,
    starts: np.ndarray,
    chosen: np.ndarray,
    aimed: np.ndarray,
) -> np.ndarray:
    """The aim-corrected answers ``aimed`` where they cost no more than the chosen
    ones ``chosen`` (postures ``(G, N)`` or thetas ``(G, B, N)``) with the
    self-collision term charged, else the chosen ones; ``aimed`` when k_S = 0."""
    term = collision_term(model)
    if term is None:
        return aimed
    both = np.stack([chosen, aimed], axis=1)  # (G, 2, ...), already executable
    closed_form_cost = posture_cost if model.training.output == "posture" else theta_cost
    cost, _, _ = closed_form_cost(
        model.closed_form,
        both,
        starts[:, None],
        goals[:, None],
        model.settings.reach_weight,
        False,
    )
    cost = cost + term(answer_paths(model, both, starts))
    keep = cost[:, 1] <= cost[:, 0]
    return np.where(keep.reshape(-1, *([1] * (chosen.ndim - 1))), aimed, chosen)


__all__ = ["answer_paths", "collision_term", "kept_clear", "selection_cost"]

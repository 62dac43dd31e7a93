"""The amortised model's query path: the cost that picks a head, the network's inference
and the aim corrections, each against a plain computation of the same quantity."""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest

import rtla
from rtla.arms.base import JointLimits
from rtla.rtm.amortised import AmortisedRTM
from rtla.rtm.amortised.costs import ClosedForm, posture_cost
from rtla.rtm.amortised.network import MLP
from rtla.sampling import sample_goals, sample_starts

PANDA = rtla.arm_from_spec("panda")
LIMITED = rtla.arm_from_spec("planar:0.5,0.3,0.2").with_limits(
    JointLimits.build(3, position=[[-1.0, 1.0]] * 3)
)


def _plain_cost(closed: ClosedForm, postures, starts, goals, weight: float) -> np.ndarray:
    """Eq. 3 of minimum-effort reaches ending in ``postures``, term by term."""
    reach = np.sum((closed.arm.forward(postures) - goals) ** 2, axis=-1)
    comfort = np.max(np.abs(postures), axis=-1)
    effort = ((postures - starts) ** 2) @ closed.move_cost
    low, high = closed.limits[:, 0], closed.limits[:, 1]
    excursion = np.maximum(postures - high, 0.0) + np.maximum(low - postures, 0.0)
    limit = np.sum(excursion**2, axis=-1)
    return weight * reach + closed.comfort_weight * comfort + effort + closed.limit_weight * limit


@pytest.mark.parametrize("arm", [PANDA, LIMITED], ids=["panda", "planar-limited"])
def test_the_query_cost_is_the_training_cost(arm) -> None:
    rng = np.random.default_rng(4)
    closed = ClosedForm(arm, rtla.ReachSettings())
    low, high = closed.limits[:, 0], closed.limits[:, 1]
    # postures around the limits: some heads inside, some outside, in several joints
    postures = rng.uniform(1.15 * low, 1.15 * high, (40, 6, arm.n_joints))
    postures[:5] = np.clip(postures[:5], low, high)  # goals whose heads are all inside
    postures[5, :, 0] = -postures[5, :, 1]  # ties of the largest |q|
    starts = np.broadcast_to(arm.default_start(), (40, 1, arm.n_joints))
    goals = sample_goals(arm, 40, rng)[:, None]
    cost, _, distance = posture_cost(closed, postures, starts, goals, 1e4, False)
    with_gradient, _, _ = posture_cost(closed, postures, starts, goals, 1e4, True)
    # the training cost (every term on every head; the position from the arm's forward
    # kinematics with its Jacobian, which round differently)
    np.testing.assert_allclose(cost, with_gradient, rtol=1e-14)
    np.testing.assert_allclose(cost, _plain_cost(closed, postures, starts, goals, 1e4), rtol=1e-12)
    # the end-effector positions given by the caller give the same cost and distance
    reached = arm.forward(postures)
    given = posture_cost(closed, postures, starts, goals, 1e4, False, reached)
    np.testing.assert_array_equal(given[0], cost)
    np.testing.assert_array_equal(given[2], distance)
    np.testing.assert_allclose(distance, np.linalg.norm(reached - goals, axis=-1), rtol=1e-12)


def _silu(a: np.ndarray) -> np.ndarray:
    return a / (1.0 + np.exp(-a))


@pytest.mark.parametrize("rows", [1, 7, 300])
def test_inference_is_the_forward_pass_in_one_or_many_chunks(rows: int) -> None:
    rng = np.random.default_rng(8)
    net = MLP.initialise([5, 32, 32, 12], rng, output_scale=1.0)
    x = rng.normal(size=(rows, 5)).astype(np.float32)
    a = x.astype(np.float64)  # the same network in float64, written out
    for i in range(0, len(net.weights), 2):
        a = a @ net.weights[i].astype(np.float64) + net.weights[i + 1]
        a = _silu(a) if i < len(net.weights) - 2 else a
    one_chunk, chunked = net.infer(x), net.infer(x, chunk=3)
    assert one_chunk.dtype == chunked.dtype == np.float32
    assert one_chunk.shape == chunked.shape == (rows, 12)
    np.testing.assert_allclose(one_chunk, a, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(chunked, a, rtol=1e-4, atol=1e-5)
    # a large negative pre-activation overflows exp(-z): silu is -0, without a warning
    net.weights[1][:] = -1e4
    with np.errstate(over="raise"):
        assert np.all(np.isfinite(net.infer(x)))


@pytest.fixture(scope="module", params=["posture", "theta"])
def model(request) -> AmortisedRTM:
    arm = PANDA if request.param == "posture" else rtla.arm_from_spec("human")
    return AmortisedRTM(
        arm, hidden=32, layers=2, heads=4, steps=60, batch=64, validation_goals=0,
        output=request.param,
    ).fit(seed=5)  # fmt: skip


def _plain_prediction(model: AmortisedRTM, goals, starts, corrections: int) -> np.ndarray:
    """The cheapest head by the task's own cost, then ``corrections`` times the same
    head asked for the goal shifted against the miss so far, kept where it ends closer."""
    task = model.task(goals, starts, allow_unreachable=True)
    rows = np.arange(len(goals))
    candidates = model.predict_candidates(goals, starts)
    head = np.argmin(candidates["cost"], axis=1)
    chosen = candidates["thetas"][rows, head]
    distance = task.distance(chosen)
    miss = task.final_position(chosen) - goals
    target = goals
    for _ in range(corrections):
        target = target - miss
        again = model.predict_candidates(target, starts)["thetas"][rows, head]
        again_distance = task.distance(again)
        closer = again_distance < distance
        chosen = np.where(closer[:, None, None], again, chosen)
        miss = np.where(closer[:, None], task.final_position(again) - goals, miss)
        distance = np.where(closer, again_distance, distance)
    return chosen


@pytest.mark.parametrize("corrections", [0, 1, 2])
def test_a_query_is_the_cheapest_head_aimed(model: AmortisedRTM, corrections: int) -> None:
    rng = np.random.default_rng(9)
    goals = sample_goals(model.arm, 50, rng)
    starts = sample_starts(model.arm, 50, rng, (-0.5, 0.5))
    aimed = copy.copy(model)
    aimed.training = replace(model.training, aim_corrections=corrections)
    expected = _plain_prediction(aimed, goals, starts, corrections)
    np.testing.assert_allclose(aimed.predict(goals, starts), expected, rtol=1e-9, atol=1e-12)
    # one goal at a time: the same answers up to the network's float32 rounding
    singles = np.stack([aimed.predict(g, s) for g, s in zip(goals[:5], starts[:5], strict=True)])
    np.testing.assert_allclose(singles, expected[:5], rtol=1e-4, atol=1e-5)

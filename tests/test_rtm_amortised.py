"""Tests of the reach task model trained on the task cost (rtla.rtm.amortised)."""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rtla
from rtla.arms.base import Arm, JointLimits
from rtla.errors import ConfigurationError
from rtla.rollout.kinematic import ClosedFormRollout
from rtla.rtm import gauss_newton_polish, load_model, save_model
from rtla.rtm.amortised import AmortisedRTM, AmortisedSettings
from rtla.rtm.amortised.costs import ClosedForm as _Closed
from rtla.rtm.amortised.costs import posture_cost as _posture_cost
from rtla.rtm.amortised.costs import theta_cost as _theta_cost
from rtla.rtm.amortised.network import MLP as _MLP
from rtla.rtm.amortised.training import TaskSampler
from rtla.sampling import sample_goals, sample_starts

ARM3 = rtla.arm_from_spec("planar:0.5,0.3,0.2")
HUMAN = rtla.arm_from_spec("human")
SETTINGS = rtla.ReachSettings()


def _unreachable_ok() -> rtla.ReachSettings:
    return rtla.ReachSettings(allow_unreachable=True)


@pytest.fixture(scope="module")
def trained() -> AmortisedRTM:
    """A small fixed-start model for the 3-DOF arm (a few seconds of training)."""
    return AmortisedRTM(
        ARM3,
        hidden=64,
        layers=3,
        heads=4,
        steps=800,
        batch=256,
        validation_goals=200,
        eval_every=200,
    ).fit(seed=1)


@pytest.fixture(scope="module")
def trained_varying() -> AmortisedRTM:
    return AmortisedRTM(
        ARM3,
        hidden=32,
        layers=2,
        heads=2,
        steps=50,
        batch=64,
        start_mode="varying",
        output="theta",
        validation_goals=0,
    ).fit(seed=2)


# ------------------------------------------------------------ the closed-form cost
@pytest.mark.parametrize("arm", [ARM3, HUMAN])
def test_posture_cost_equals_task_cost_of_minimum_effort_theta(arm) -> None:
    rng = np.random.default_rng(0)
    closed = _Closed(arm, SETTINGS)
    postures = rng.uniform(-2, 2, (7, 3, arm.n_joints))
    starts = rng.uniform(-1, 1, (7, 1, arm.n_joints))
    goals = rng.uniform(-0.7, 0.7, (7, 1, 2))
    cost, _, distance = _posture_cost(closed, postures, starts, goals, 1e4, False)
    thetas = closed.thetas_from_postures(postures, starts)
    task = rtla.ReachTask(arm, goals[:, 0], starts[:, 0], settings=_unreachable_ok())
    # independent: the task's stepped reference roll-out and its own cost terms
    np.testing.assert_allclose(cost, task.reference_cost(thetas), rtol=1e-10)
    np.testing.assert_allclose(distance, task.distance(thetas), rtol=1e-10)
    np.testing.assert_allclose(task.final_configuration(thetas), postures, atol=1e-12)


def test_minimum_effort_profile_is_cheapest_for_its_final_posture() -> None:
    rng = np.random.default_rng(1)
    closed = _Closed(ARM3, SETTINGS)
    task = rtla.ReachTask(ARM3, (0.3, 0.4), settings=SETTINGS)
    theta = closed.thetas_from_postures(np.array([0.4, 0.9, -0.3]), np.zeros(3))
    base = task.evaluate(theta)
    h = closed.h
    for _ in range(20):
        delta = rng.normal(size=(5, 3))
        delta -= np.outer(h, h @ delta) / (h @ h)  # keep q(T): delta^T h = 0
        other = task.evaluate(theta + 0.5 * delta)
        np.testing.assert_allclose(
            other["final_configuration"], base["final_configuration"], atol=1e-12
        )
        assert other["acceleration"] > base["acceleration"]


def _finite_difference(function, x: np.ndarray, step: float = 1e-6) -> np.ndarray:
    grad = np.zeros_like(x)
    for index in np.ndindex(x.shape):
        up, down = x.copy(), x.copy()
        up[index] += step
        down[index] -= step
        grad[index] = (function(up).sum() - function(down).sum()) / (2 * step)
    return grad


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), weight=st.sampled_from([10.0, 1e3, 1e4]))
def test_posture_gradient_matches_finite_differences(seed: int, weight: float) -> None:
    rng = np.random.default_rng(seed)
    closed = _Closed(HUMAN, SETTINGS)
    postures = rng.uniform(-2, 2, (4, 2, 6))
    starts = rng.uniform(-1, 1, (4, 1, 6))
    goals = sample_goals(HUMAN, 4, rng)[:, None]
    magnitude = np.sort(np.abs(postures), axis=-1)
    if np.min(magnitude[..., -1] - magnitude[..., -2]) < 1e-3:
        return  # too close to a tie of the max: the subgradient jumps there
    _, grad, _ = _posture_cost(closed, postures, starts, goals, weight, True)

    def cost(p):
        return _posture_cost(closed, p, starts, goals, weight, False)[0]

    expected = _finite_difference(cost, postures)
    np.testing.assert_allclose(grad, expected, rtol=1e-5, atol=1e-5 * weight)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_theta_gradient_matches_finite_differences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    closed = _Closed(ARM3, SETTINGS)
    thetas = rng.normal(0, 5, (3, 2, 5, 3))
    starts = rng.uniform(-1, 1, (3, 1, 3))
    goals = sample_goals(ARM3, 3, rng)[:, None]
    finals = starts + np.einsum("b,ghbn->ghn", closed.h, thetas)
    magnitude = np.sort(np.abs(finals), axis=-1)
    if np.min(magnitude[..., -1] - magnitude[..., -2]) < 1e-3:
        return
    cost, grad, _ = _theta_cost(closed, thetas, starts, goals, 1e3, True)
    task = rtla.ReachTask(
        ARM3, goals[:, 0], starts[:, 0], settings=rtla.ReachSettings(reach_weight=1e3)
    )
    np.testing.assert_allclose(cost, task.cost(thetas), rtol=1e-10)

    def function(t):
        return _theta_cost(closed, t, starts, goals, 1e3, False)[0]

    np.testing.assert_allclose(grad, _finite_difference(function, thetas), rtol=1e-5, atol=1e-3)


def test_mlp_backward_matches_finite_differences() -> None:
    rng = np.random.default_rng(3)
    net = _MLP.initialise([3, 5, 4, 2], rng, output_scale=1.0)
    net.weights = [w.astype(np.float64) for w in net.weights]
    x = rng.normal(size=(6, 3))
    target = rng.normal(size=(6, 2))
    out, cache = net.forward(x, keep=True)
    grads = net.backward(2 * (out - target), cache)
    for index, weight in enumerate(net.weights):

        def loss(w, index=index):
            saved = net.weights[index]
            net.weights[index] = w
            value = np.sum((net.forward(x)[0] - target) ** 2)
            net.weights[index] = saved
            return np.array(value)

        np.testing.assert_allclose(grads[index], _finite_difference(loss, weight), atol=1e-6)


# ----------------------------------------------------------------- the model
def test_training_generalises_to_held_out_goals(trained: AmortisedRTM) -> None:
    goals = sample_goals(ARM3, 500, np.random.default_rng(123))
    task = trained.task(goals)
    thetas = trained.predict(goals)
    success = task.success(thetas).mean()
    # trivial baselines: one theta for every goal (the best of many random ones),
    # and the untrained network
    constant = np.random.default_rng(5).normal(0, 8, (1, 200, 5, 3))
    best_constant = task.success(np.broadcast_to(constant, (500, 200, 5, 3))).mean(0).max()
    assert success > 0.9
    assert success > best_constant + 0.5
    assert np.median(task.distance(thetas)) < 0.5 * task.radius
    # the learning curve was recorded and improved
    assert trained.history["success"][-1] > trained.history["success"][0]


def _aiming(model: AmortisedRTM, corrections: int) -> AmortisedRTM:
    """The same network, predicting with ``corrections`` aim corrections."""
    aimed = copy.copy(model)
    aimed.training = replace(model.training, aim_corrections=corrections)
    return aimed


def test_prediction_is_the_cheapest_head(trained: AmortisedRTM) -> None:
    goals = sample_goals(ARM3, 50, np.random.default_rng(7))
    candidates = trained.predict_candidates(goals)
    assert candidates["thetas"].shape == (50, 4, 5, 3)
    task = trained.task(goals)
    np.testing.assert_allclose(candidates["cost"], task.cost(candidates["thetas"]), rtol=1e-9)
    best = candidates["thetas"][np.arange(50), np.argmin(candidates["cost"], axis=1)]
    predicted = _aiming(trained, 0).predict(goals)
    # the selection runs in float32: the chosen head is the cheapest up to rounding
    cheapest = candidates["cost"].min(axis=1)
    np.testing.assert_allclose(task.cost(predicted), cheapest, rtol=1e-5)
    same = np.all(predicted == best, axis=(1, 2))
    assert same.mean() > 0.9
    np.testing.assert_allclose(predicted[same], best[same], rtol=1e-6)


@pytest.mark.parametrize("which", ["trained", "trained_varying", "trained_panda"])
def test_an_aim_correction_asks_the_same_head_for_the_goal_shifted_by_its_miss(
    which, request
) -> None:
    model = request.getfixturevalue(which)
    arm = model.arm
    rng = np.random.default_rng(11)
    goals = sample_goals(arm, 60, rng)
    starts = sample_starts(arm, 60, rng, (-1.0, 1.0))
    task = model.task(goals, starts, allow_unreachable=True)
    rows = np.arange(60)
    # independently: the raw cheapest head, its miss by the task's roll-out, the same
    # head's answer for the shifted goal, kept where it ends closer to the real goal
    raw = model.predict_candidates(goals, starts)
    head = np.argmin(raw["cost"], axis=1)
    first = raw["thetas"][rows, head]
    miss = task.final_position(first) - goals
    shifted = model.predict_candidates(goals - miss, starts)["thetas"][rows, head]
    closer = task.distance(shifted) < task.distance(first)
    expected = np.where(closer[:, None, None], shifted, first)
    aimed = _aiming(model, 1).predict(goals, starts)
    np.testing.assert_allclose(aimed, expected, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(_aiming(model, 0).predict(goals, starts), first, atol=1e-9)
    # never further than the raw answer; twice is at least as close as once
    twice = _aiming(model, 2).predict(goals, starts)
    assert np.all(task.distance(aimed) <= task.distance(first))
    assert np.all(task.distance(twice) <= task.distance(aimed))


def test_aiming_makes_a_trained_model_more_precise(trained_panda: AmortisedRTM) -> None:
    goals = sample_goals(PANDA, 300, np.random.default_rng(12))
    task = trained_panda.task(goals, allow_unreachable=True)
    raw = np.asarray(task.distance(_aiming(trained_panda, 0).predict(goals)))
    aimed = np.asarray(task.distance(trained_panda.predict(goals)))
    assert trained_panda.training.aim_corrections == AmortisedSettings().aim_corrections == 2
    assert np.median(aimed) < 0.5 * np.median(raw)


def test_fixed_start_model_reaches_the_same_point_from_any_start(trained: AmortisedRTM) -> None:
    rng = np.random.default_rng(8)
    goals = sample_goals(ARM3, 30, rng)
    starts = rng.uniform(-1.5, 1.5, (30, 3))
    from_default = trained.predict(goals)
    from_starts = trained.predict(goals, starts)
    default_task = trained.task(goals)
    start_task = trained.task(goals, starts)
    # the roll-out from the given start ends in the same final posture
    np.testing.assert_allclose(
        start_task.final_configuration(from_starts),
        default_task.final_configuration(from_default),
        atol=1e-9,
    )
    # and the final configuration is start + theta^T h (the closed form, checked stepped)
    stepped = rtla.SteppedRollout(start_task.basis).final_configuration(from_starts, starts)
    np.testing.assert_allclose(stepped, start_task.final_configuration(from_starts), atol=1e-10)


def test_varying_start_theta_output_follows_the_start(trained_varying: AmortisedRTM) -> None:
    rng = np.random.default_rng(9)
    goals = sample_goals(ARM3, 20, rng)
    starts = rng.uniform(-1.5, 1.5, (20, 3))
    thetas = _aiming(trained_varying, 0).predict(goals, starts)
    candidates = trained_varying.predict_candidates(goals, starts)
    task = trained_varying.task(goals, starts)
    chosen = np.argmin(candidates["cost"], axis=1)
    np.testing.assert_allclose(
        task.distance(thetas), candidates["distance"][np.arange(20), chosen], rtol=1e-9
    )


@pytest.mark.parametrize("which", ["trained", "trained_varying"])
def test_save_load_round_trip_gives_identical_predictions(which, request, tmp_path) -> None:
    model = request.getfixturevalue(which)
    rng = np.random.default_rng(10)
    goals = sample_goals(ARM3, 40, rng)
    starts = rng.uniform(-1.5, 1.5, (40, 3))
    save_model(model, tmp_path / "model")
    loaded = load_model(tmp_path / "model")
    assert isinstance(loaded, AmortisedRTM)
    assert loaded.training == model.training
    assert loaded.history == model.history
    np.testing.assert_array_equal(loaded.predict(goals, starts), model.predict(goals, starts))
    single = loaded.predict(goals[0], starts[0])
    np.testing.assert_array_equal(single, model.predict(goals[:1], starts[:1])[0])


def test_settings_are_validated() -> None:
    with pytest.raises(ConfigurationError, match="unknown amortised"):
        AmortisedSettings.from_kwargs(hiden=3)
    with pytest.raises(ConfigurationError, match="start_mode"):
        AmortisedSettings(start_mode="sometimes")
    with pytest.raises(ConfigurationError, match="anneal_fraction"):
        AmortisedSettings(anneal_fraction=2.0)
    with pytest.raises(ConfigurationError, match="fixed_start"):
        AmortisedRTM(ARM3, fixed_start=(0.0, 1.0))
    with pytest.raises(ConfigurationError, match="fitted"):
        AmortisedRTM(ARM3).predict([0.3, 0.3])


def test_mismatched_arrays_are_refused(trained: AmortisedRTM) -> None:
    config = trained.config()
    config["training"] = {**config["training"], "heads": 5}
    with pytest.raises(ConfigurationError, match="outputs"):
        AmortisedRTM.from_config(config, trained.arrays(), ARM3, SETTINGS)


def test_gauss_newton_polish_is_optional_and_precise(trained: AmortisedRTM) -> None:
    rng = np.random.default_rng(11)
    goals = sample_goals(ARM3, 100, rng) * 0.98
    starts = rng.uniform(-1, 1, (100, 3))
    task = trained.task(goals, starts)
    thetas = trained.predict(goals, starts)
    polished = gauss_newton_polish(task, thetas, steps=5)
    assert np.all(task.distance(polished) < 1e-6)
    # only the final posture moved, along the minimum-effort profile
    delta = polished - thetas
    profile = trained.closed_form.profile
    np.testing.assert_allclose(delta, profile[:, None] * (delta[:, :1] / profile[0]), atol=1e-12)


# ------------------------------------------------------------------ spatial arms
PANDA = rtla.arm_from_spec("panda")


def _inside_limits(arm, rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    low, high = arm.sampling_range().T
    return rng.uniform(low, high, (*shape, arm.n_joints))


def test_spatial_posture_cost_equals_the_task_cost_of_minimum_effort_theta() -> None:
    rng = np.random.default_rng(5)
    closed = _Closed(PANDA, SETTINGS)
    starts = _inside_limits(PANDA, rng, (6, 1))
    postures = _inside_limits(PANDA, rng, (6, 3))
    postures[:, 0, 3] = 0.2  # outside joint 4's limits: the limit term must agree too
    goals = PANDA.forward(_inside_limits(PANDA, rng, (6,)))[:, None]
    cost, _, distance = _posture_cost(closed, postures, starts, goals, 1e4, False)
    thetas = closed.thetas_from_postures(postures, starts)
    task = rtla.ReachTask(PANDA, goals[:, 0], starts[:, 0], settings=_unreachable_ok())
    # independent: the stepped reference roll-out, its limit term over the whole movement
    np.testing.assert_allclose(cost, task.reference_cost(thetas), rtol=1e-9)
    np.testing.assert_allclose(distance, task.distance(thetas), rtol=1e-10)
    assert np.all(task.evaluate(thetas)["limits"][:, 0] > 0)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_spatial_posture_gradient_matches_finite_differences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    closed = _Closed(PANDA, SETTINGS)
    postures = _inside_limits(PANDA, rng, (3, 2)) + rng.normal(0, 0.3, (3, 2, 7))
    starts = _inside_limits(PANDA, rng, (3, 1))
    goals = PANDA.forward(_inside_limits(PANDA, rng, (3,)))[:, None]
    magnitude = np.sort(np.abs(postures), axis=-1)
    if np.min(magnitude[..., -1] - magnitude[..., -2]) < 1e-3:
        return  # too close to a tie of the max: the subgradient jumps there
    low, high = PANDA.joint_limits.T
    if np.min(np.minimum(np.abs(postures - low), np.abs(postures - high))) < 1e-4:
        return  # on a limit: the limit term's second derivative jumps there
    _, grad, _ = _posture_cost(closed, postures, starts, goals, 1e3, True)

    def cost(p):
        return _posture_cost(closed, p, starts, goals, 1e3, False)[0]

    np.testing.assert_allclose(grad, _finite_difference(cost, postures), rtol=1e-5, atol=1e-2)


@pytest.fixture(scope="module")
def trained_panda() -> AmortisedRTM:
    """A small fixed-start Panda model (about 13 s: goal pool and 1,600 steps)."""
    return AmortisedRTM(
        PANDA, hidden=64, layers=3, heads=4, steps=1600, batch=256, validation_goals=200,
        eval_every=400,
    ).fit(seed=3)  # fmt: skip


def test_spatial_training_generalises_to_held_out_goals(trained_panda: AmortisedRTM) -> None:
    history = trained_panda.history
    assert history["success"][-1] > history["success"][0]
    rng = np.random.default_rng(11)
    goals = PANDA.forward(_inside_limits(PANDA, rng, (300,)))
    thetas = trained_panda.predict(goals)
    task = rtla.ReachTask(PANDA, goals, settings=_unreachable_ok())
    distance = task.distance(thetas)
    # an untrained guess (no motion) is ~0.3 m off; the model is within centimetres
    assert np.median(distance) < 0.015
    assert np.mean(distance < task.radius) > 0.6


def test_spatial_model_round_trips_and_refuses_theta_output(trained_panda, tmp_path) -> None:
    save_model(trained_panda, tmp_path / "panda")
    loaded = load_model(tmp_path / "panda")
    goals = PANDA.forward(_inside_limits(PANDA, np.random.default_rng(12), (20,)))
    np.testing.assert_array_equal(loaded.predict(goals), trained_panda.predict(goals))
    with pytest.raises(ConfigurationError, match="output='posture'"):
        AmortisedRTM(PANDA, output="theta")


def test_spatial_arm_without_position_limits_may_use_theta_output() -> None:
    free = PANDA.with_limits(JointLimits.unlimited(PANDA.n_joints))
    model = AmortisedRTM(free, output="theta", hidden=8, layers=1, heads=1, steps=2, batch=8)
    model.fit(seed=0)
    assert model.predict(free.forward(np.zeros(7))).shape == (5, 7)
    limited = ARM3.with_limits(JointLimits.build(3, position=[[-2.0, 2.0]] * 3))
    with pytest.raises(ConfigurationError, match="output='posture'"):
        AmortisedRTM(limited, output="theta")


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_spatial_theta_gradient_matches_finite_differences(seed: int) -> None:
    free = PANDA.with_limits(JointLimits.unlimited(PANDA.n_joints))
    rng = np.random.default_rng(seed)
    closed = _Closed(free, SETTINGS)
    thetas = rng.normal(0, 2, (2, 2, 5, 7))
    starts = rng.uniform(-1, 1, (2, 1, 7))
    goals = free.forward(rng.uniform(-1, 1, (2, 7)))[:, None]
    finals = starts + np.einsum("b,ghbn->ghn", closed.h, thetas)
    magnitude = np.sort(np.abs(finals), axis=-1)
    if np.min(magnitude[..., -1] - magnitude[..., -2]) < 1e-3:
        return
    cost, grad, _ = _theta_cost(closed, thetas, starts, goals, 1e3, True)
    task = rtla.ReachTask(
        free, goals[:, 0], starts[:, 0], settings=rtla.ReachSettings(reach_weight=1e3)
    )
    np.testing.assert_allclose(cost, task.cost(thetas), rtol=1e-10)

    def function(t):
        return _theta_cost(closed, t, starts, goals, 1e3, False)[0]

    np.testing.assert_allclose(grad, _finite_difference(function, thetas), rtol=1e-5, atol=1e-3)


def test_posture_cost_of_a_planar_arm_with_limits_has_the_limit_term() -> None:
    limited = ARM3.with_limits(JointLimits.build(3, position=[[-1.0, 1.0]] * 3))
    rng = np.random.default_rng(6)
    closed = _Closed(limited, SETTINGS)
    starts = rng.uniform(-1, 1, (5, 1, 3))
    postures = rng.uniform(-1.5, 1.5, (5, 2, 3))
    goals = sample_goals(ARM3, 5, rng)[:, None]
    cost, _, _ = _posture_cost(closed, postures, starts, goals, 1e4, False)
    task = rtla.ReachTask(limited, goals[:, 0], starts[:, 0], settings=_unreachable_ok())
    thetas = closed.thetas_from_postures(postures, starts)
    np.testing.assert_allclose(cost, task.reference_cost(thetas), rtol=1e-9)
    assert np.any(task.evaluate(thetas)["limits"] > 0)


def test_gauss_newton_polish_works_on_a_spatial_arm() -> None:
    rng = np.random.default_rng(13)
    configurations = _inside_limits(PANDA, rng, (20,))
    goals = PANDA.forward(configurations)
    starts = np.broadcast_to(PANDA.default_start(), (20, 7))
    task = rtla.ReachTask(PANDA, goals, starts, settings=_unreachable_ok())
    closed = _Closed(PANDA, SETTINGS)
    # a guess centimetres off: the goals' own configurations, every joint moved 0.05 rad
    guess = closed.thetas_from_postures(configurations + rng.choice([-0.05, 0.05], (20, 7)), starts)
    assert np.all(task.distance(guess) > 1e-3)
    polished = gauss_newton_polish(task, guess, steps=5)
    assert np.all(task.distance(polished) < 1e-6)
    delta = polished - guess  # only the final posture moved, along the minimum-effort profile
    along = closed.profile[:, None] * (delta[:, :1] / closed.profile[0])
    np.testing.assert_allclose(delta, along, atol=1e-12)


class _WrappedArm(Arm):
    """An arm type the model has never heard of: a planar arm behind the interface."""

    def __init__(self, inner: Arm) -> None:
        self.inner = inner
        self.n_joints, self.dim = inner.n_joints, inner.dim

    spec = property(lambda self: self.inner.spec)
    reach = property(lambda self: self.inner.reach)

    def reachable_annulus(self):
        return self.inner.reachable_annulus()

    def distance_outside(self, goal):
        return self.inner.distance_outside(goal)

    def default_start(self):
        return self.inner.default_start()

    def forward(self, q):
        return self.inner.forward(q)

    def joint_positions(self, q):
        return self.inner.joint_positions(q)

    def forward_and_jacobian(self, q):
        return self.inner.forward_and_jacobian(q)


@pytest.mark.parametrize("output", ["posture", "theta"])
def test_the_model_only_uses_the_arm_interface(output: str) -> None:
    options = dict(hidden=16, layers=2, heads=2, steps=40, batch=32, validation_goals=20)
    options.update(output=output, start_mode="varying", eval_every=20)
    wrapped = _WrappedArm(ARM3)
    own = AmortisedRTM(ARM3, **options).fit(seed=3)
    other = AmortisedRTM(wrapped, **options).fit(seed=3)
    for mine, theirs in zip(own.net.weights, other.net.weights, strict=True):
        np.testing.assert_array_equal(mine, theirs)
    goals = sample_goals(ARM3, 30, np.random.default_rng(4))
    np.testing.assert_array_equal(own.predict(goals), other.predict(goals))


def test_training_goals_and_starts_are_the_draws_of_rtla_sampling() -> None:
    mine, theirs = np.random.default_rng(3), np.random.default_rng(3)
    sampler = TaskSampler(HUMAN, mine)
    for _ in range(3):
        np.testing.assert_array_equal(sampler.goals(50, mine), sample_goals(HUMAN, 50, theirs))
        np.testing.assert_array_equal(
            sampler.starts(50, 1.0, mine), sample_starts(HUMAN, 50, theirs, (-1.0, 1.0))
        )


# ------------------------------------------------- model files of earlier versions
DATA = Path(__file__).parent / "data" / "amortised_v1"


@pytest.mark.parametrize("name", ["planar_posture_fixed", "planar_theta_varying"])
def test_model_files_of_the_single_module_code_predict_as_it_did(name: str) -> None:
    # written (and predicted) by rtla.rtm.amortised before it became a package (7454b78)
    expected = np.load(DATA / "expected_predictions.npz")
    model = load_model(DATA / name)
    assert isinstance(model, AmortisedRTM)
    goals, starts = expected["goals"], expected["starts"]
    # float32 inference: the same arithmetic, but BLAS kernels differ between CPUs in the
    # last bits, so "as it did" is float32 rounding, not bit identity
    same = {"rtol": 2e-5, "atol": 1e-5}
    np.testing.assert_allclose(model.predict(goals), expected[f"{name}_default_start"], **same)
    np.testing.assert_allclose(model.predict(goals, starts), expected[f"{name}_starts"], **same)


def _silu(a: np.ndarray) -> np.ndarray:
    return a / (1.0 + np.exp(-a))


def test_a_hand_written_model_file_in_the_first_layout_loads(tmp_path) -> None:
    """``model.npz`` holds w0, b0, w1, b1 (float32); ``model.json``'s config holds
    ``training`` (the AmortisedSettings fields), ``history`` and ``training_time_s``."""
    rng = np.random.default_rng(21)
    heads, hidden, n = 3, 8, 3
    weights = {
        "w0": rng.normal(0, 1, (5, hidden)).astype(np.float32),
        "b0": rng.normal(0, 0.1, hidden).astype(np.float32),
        "w1": rng.normal(0, 0.5, (hidden, heads * n)).astype(np.float32),
        "b1": rng.normal(0, 0.1, heads * n).astype(np.float32),
    }
    training = {**AmortisedSettings().to_dict(), "hidden": hidden, "layers": 1, "heads": heads}
    del training["aim_corrections"]  # the first layout predates it: loads as 0 (no aiming)
    history = {"step": [1.0, 2.0], "success": [0.1, 0.2]}
    document = {
        "format": "rtla-model",
        "format_version": 1,
        "kind": "amortised",
        "arm": ARM3.spec,
        "reach_settings": SETTINGS.to_dict(),
        "config": {"training": training, "history": history, "training_time_s": 1.5},
        "arrays": {k: {"shape": list(v.shape), "dtype": "float32"} for k, v in weights.items()},
        "package_version": "0.1.0",
        "created": "2026-12-01T00:00:00+00:00",
    }
    (tmp_path / "model.json").write_text(json.dumps(document))
    np.savez(tmp_path / "model.npz", **weights)
    model = load_model(tmp_path)
    assert model.history == history and model.training_time_s == 1.5
    for key, value in model.arrays().items():
        np.testing.assert_array_equal(value, weights[key])
    # independent: features, the network, minimum-effort thetas and the task's own cost
    goals = sample_goals(ARM3, 40, np.random.default_rng(22))
    scaled = goals / ARM3.reach
    radius = np.linalg.norm(scaled, axis=-1, keepdims=True)
    features = np.concatenate([scaled, 2 * radius - 1, scaled / radius], -1)
    hidden_layer = _silu(features @ weights["w0"].astype(float) + weights["b0"])
    postures = (hidden_layer @ weights["w1"].astype(float) + weights["b1"]).reshape(40, heads, n)
    profile = ClosedFormRollout(SETTINGS.basis()).minimum_effort_profile
    thetas = postures[..., None, :] * profile[:, None]  # from the default start q = 0
    best = np.argmin(rtla.ReachTask(ARM3, goals, settings=SETTINGS).cost(thetas), axis=1)
    expected = thetas[np.arange(40), best]
    np.testing.assert_allclose(model.predict(goals), expected, rtol=1e-5, atol=1e-5)

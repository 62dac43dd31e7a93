"""PI^BB restarts run as one batch, and the decaying eigenvalue floor."""

from __future__ import annotations

import numpy as np
import pytest

import rtla
from rtla.errors import ConfigurationError
from rtla.pibb import PIBB
from rtla.pibb_settings import AUTO_RESTARTS
from rtla.restarts import best_candidates, restart_means

UR5 = rtla.arm_from_spec("ur5")
#: FK of UR5 configurations uniform within its limits that PI^BB from the elbow-up
#: ready pose tends to miss (elbow pressed against its +pi limit).
UR5_GOALS = np.array(
    [
        [-0.2369, 0.1276, -0.2014],
        [-0.2561, 0.2095, -0.0889],
        [-0.5378, 0.5536, -0.2994],
        [-0.4061, -0.4346, 0.0604],
        [-0.6115, -0.0276, -0.5614],
        [-0.5774, 0.1322, 0.1749],
    ]
)


def _ur5_task(goals: np.ndarray = UR5_GOALS) -> rtla.ReachTask:
    return rtla.ReachTask(UR5, goals, allow_unreachable=True)


def test_restart_means_are_minimum_effort_moves_towards_postures_in_range():
    task = _ur5_task()
    first = np.random.default_rng(3).normal(size=(6, *task.theta_shape))
    means = restart_means(task, first, 3, 0.5, np.random.default_rng(0)).reshape(6, 4, 5, 6)
    np.testing.assert_array_equal(means[:, 0], first)  # candidate 0 is the given mean
    # q(T) of candidate c > 0, by the integrator stepped by hand, minus candidate 0's
    dt, steps = task.settings.dt, task.basis.n_steps
    qdd = np.einsum("kb,gcbn->gckn", task.basis.matrix, means)
    qd = np.zeros((*means.shape[:2], 6))
    q = np.zeros_like(qd)
    for k in range(1, steps + 1):
        qd = qd + dt * qdd[:, :, k]
        q = q + dt * qd
    moves = q[:, 1:] - q[:, :1]
    start = UR5.default_start()
    postures = start + moves / 0.5  # the drawn postures: uniform within the limits
    low, high = UR5.sampling_range().T
    assert np.all((postures >= low - 1e-9) & (postures <= high + 1e-9))
    assert np.unique(postures.round(9)).size == postures.size  # all different
    # and each is the least-effort theta for its move (the profile times the move)
    profile = rtla.ClosedFormRollout(task.basis).minimum_effort_profile
    offsets = means[:, 1:] - means[:, :1]
    np.testing.assert_allclose(offsets, moves[:, :, None, :] * profile[:, None], atol=1e-9)


def test_best_candidates_is_the_lowest_cost_of_each_task():
    cost = np.random.default_rng(1).normal(size=12)
    rows = best_candidates(cost, 2)
    by_hand = [3 * g + min(range(3), key=lambda c, g=g: cost[3 * g + c]) for g in range(4)]
    assert rows.tolist() == by_hand


def test_best_candidates_prefers_those_that_succeeded():
    cost = np.array([1.0, 2.0, 3.0, 1.0, 2.0, 3.0, 1.0, 2.0, 3.0])
    succeeded = np.array([False, False, True, False, True, True, False, False, False])
    # task 0: only its dearest succeeded; task 1: the cheaper of two; task 2: none did
    assert best_candidates(cost, 2, succeeded).tolist() == [2, 4, 6]


def test_restarts_reach_goals_a_single_start_misses():
    task = _ur5_task()
    single = rtla.solve(task, seed=0, restarts=0)
    assert not single.success[3]  # the elbow-limit local minimum
    result = rtla.solve(task, seed=0)  # default: restarts with position limits
    assert result.success.all()
    assert UR5.within_limits(task.rollout.trajectory(result.theta, task.start).q).all()
    # what is reported is the outcome of the returned theta
    outcome = task.evaluate(result.theta)
    np.testing.assert_allclose(result.cost, outcome["cost"], rtol=1e-12)
    np.testing.assert_allclose(result.final_distance, outcome["distance"], rtol=1e-12)


def test_restarts_count_every_candidates_rollouts():
    task = _ur5_task(UR5_GOALS[:2])
    settings = rtla.PIBBSettings(updates=7, restarts=2)
    result = rtla.solve(task, seed=0, settings=settings)
    per_candidate = settings.rollouts * settings.updates + 1
    assert result.history["rollouts"][-1].tolist() == [3 * per_candidate] * 2
    assert result.history["cost"].shape == (8, 2)
    np.testing.assert_allclose(result.history["cost"][-1], result.cost, rtol=1e-12)


def test_restarts_keep_the_best_of_the_same_candidates_run_alone():
    task = _ur5_task(UR5_GOALS[:3])
    result = rtla.solve(task, seed=5, updates=10, restarts=2, restart_collapse=None)
    rng = np.random.default_rng(5)
    means = restart_means(task, np.zeros((3, *task.theta_shape)), 2, 0.5, rng)
    alone = rtla.solve(
        task.subset(np.repeat(np.arange(3), 3)), rng, initial_theta=means, updates=10, restarts=0
    )
    q = task.subset(np.repeat(np.arange(3), 3)).rollout.trajectory(alone.theta, task.start).q
    good = (alone.success & UR5.within_limits(q).all(axis=-1)).reshape(3, 3)
    cost = alone.cost.reshape(3, 3)
    chosen = [
        min((c for c in range(3) if good[g, c] or not good[g].any()), key=lambda c, g=g: cost[g, c])
        for g in range(3)
    ]
    np.testing.assert_allclose(result.cost, cost[np.arange(3), chosen], rtol=1e-12)
    np.testing.assert_allclose(result.theta, alone.theta[3 * np.arange(3) + chosen])


def test_automatic_restarts_only_from_scratch_with_position_limits():
    settings = rtla.PIBBSettings()
    assert settings.restarts_for(position_limits=True, from_scratch=True) == AUTO_RESTARTS
    assert settings.restarts_for(position_limits=False, from_scratch=True) == 0
    assert settings.restarts_for(position_limits=True, from_scratch=False) == 0
    assert rtla.PIBBSettings(restarts=2).restarts_for(position_limits=False, from_scratch=False)
    # a planar arm without limits: the default is exactly the plain search
    task = rtla.ReachTask(rtla.arm_from_spec("human"), goal=[(0.0, 0.5), (0.3, 0.3)])
    plain, default = rtla.solve(task, seed=2, restarts=0), rtla.solve(task, seed=2)
    np.testing.assert_array_equal(plain.theta, default.theta)
    # a warm start on the UR5: no restarts either
    ur5 = _ur5_task(UR5_GOALS[:1])
    warm = rtla.solve(ur5, seed=0, updates=3, initial_theta=np.zeros(ur5.theta_shape))
    assert warm.history["rollouts"][-1] == 3 * 20 + 1


def test_single_task_with_restarts_has_scalar_fields():
    task = rtla.ReachTask(UR5, UR5_GOALS[3], allow_unreachable=True)
    result = rtla.solve(task, seed=0)
    assert result.success is True and isinstance(result.final_distance, float)
    assert result.theta.shape == task.theta_shape


@pytest.mark.parametrize("structure", ["diagonal", "per_joint"])
def test_final_min_eigenvalue_decays_the_floor_log_linearly(structure):
    # covariance "decay" by 1e-6 puts every eigenvalue on the floor after each update
    settings = rtla.PIBBSettings(
        updates=8,
        covariance="decay",
        decay=1e-6,
        structure=structure,
        min_eigenvalue=0.1,
        min_relative_eigenvalue=0.0,
        final_min_eigenvalue=1e-3,
    )
    optimiser = PIBB(np.zeros((2, 5, 3)), settings=settings, seed=0)
    for update in range(1, 9):
        samples = optimiser.ask()
        optimiser.tell((samples**2).sum(axis=(-1, -2)))
        expected = 0.1 * (1e-3 / 0.1) ** (update / 8)
        np.testing.assert_allclose(optimiser.exploration(), expected, rtol=1e-9)


def test_without_final_min_eigenvalue_the_floor_stays():
    settings = rtla.PIBBSettings(updates=5, covariance="decay", decay=1e-6)
    optimiser = PIBB(np.zeros((5, 2)), settings=settings, seed=0)
    for _ in range(5):
        optimiser.tell(optimiser.ask().sum(axis=(-1, -2)) ** 2)
    np.testing.assert_allclose(optimiser.exploration(), settings.min_eigenvalue)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"restarts": -1}, "restarts"),
        ({"restarts": 1.5}, "restarts"),
        ({"restart_spread": 0.0}, "restart_spread"),
        ({"restart_spread": 1.5}, "restart_spread"),
        ({"final_min_eigenvalue": 0.0}, "final_min_eigenvalue"),
        ({"final_min_eigenvalue": 20.0}, "final_min_eigenvalue"),
    ],
)
def test_bad_restart_and_floor_settings(kwargs, match):
    with pytest.raises(ConfigurationError, match=match):
        rtla.PIBBSettings(**kwargs)


def test_collapsed_restarts_equal_a_hand_written_loop_that_copies_the_best_halfway():
    """After half the updates every candidate of a goal continues from the mean and
    covariance of the goal's lowest-cost candidate; re-done here with PIBB by hand."""
    task = _ur5_task(UR5_GOALS[:3])
    result = rtla.solve(task, seed=5, updates=10, restarts=2)  # default: collapse at 0.5
    rng = np.random.default_rng(5)
    means = restart_means(task, np.zeros((3, *task.theta_shape)), 2, 0.5, rng)
    expanded = task.subset(np.repeat(np.arange(3), 3))
    optimiser = PIBB(means, seed=rng, settings=rtla.PIBBSettings(updates=10, restarts=0))
    for update in range(10):
        samples = optimiser.ask()
        costs = np.stack([expanded.evaluate(samples[:, k])["cost"] for k in range(20)], 1)
        optimiser.tell(costs)
        if update == 4:  # the mean (sample 0) of every candidate, then copy the best's
            best = 3 * np.arange(3) + np.argmin(costs[:, 0].reshape(3, 3), axis=1)
            mean, covariance = optimiser.mean[best], optimiser.covariance[best]
            after = PIBB(np.repeat(mean, 3, axis=0), seed=rng, settings=optimiser.settings,
                         covariance=np.repeat(covariance, 3, axis=0))  # fmt: skip
            after.updates_done[:] = optimiser.updates_done
            optimiser = after
    final = expanded.evaluate(optimiser.mean)
    good = ((final["distance"] < task.radius) & (final["limits"] == 0)).reshape(3, 3)
    cost = final["cost"].reshape(3, 3)
    chosen = [
        min((c for c in range(3) if good[g, c] or not good[g].any()), key=lambda c, g=g: cost[g, c])
        for g in range(3)
    ]
    np.testing.assert_allclose(result.theta, optimiser.mean[3 * np.arange(3) + chosen], rtol=1e-12)
    np.testing.assert_allclose(result.cost, cost[np.arange(3), chosen], rtol=1e-12)


def test_continue_from_copies_means_and_covariances_and_checks_its_input():
    rng = np.random.default_rng(0)
    optimiser = PIBB(rng.normal(size=(4, 5, 3)), seed=1, structure="full")
    optimiser.ask()
    optimiser.tell(rng.normal(size=(4, optimiser.settings.rollouts)))  # tasks now differ
    before_mean, before_cov = optimiser.mean.copy(), optimiser.covariance.copy()
    optimiser.continue_from(np.array([2, 2, 0, 3]))
    np.testing.assert_array_equal(optimiser.mean, before_mean[[2, 2, 0, 3]])
    np.testing.assert_array_equal(optimiser.covariance, before_cov[[2, 2, 0, 3]])
    with pytest.raises(ConfigurationError, match="one task per task"):
        optimiser.continue_from(np.array([0, 1]))

"""solve(): convergence, history, stopping rules, batches, initial values."""

from __future__ import annotations

import numpy as np
import pytest

import rtla
from conftest import loop_forward, loop_rollout
from rtla.sampling import sample_goals

HUMAN = rtla.arm_from_spec("human")
THREE = rtla.arm_from_spec("planar:0.5,0.3,0.2")


def independent_distance(arm, goal, theta, start=None):
    """Distance at T of ``theta`` by hand-stepping and a hand FK loop."""
    start = np.zeros(arm.n_joints) if start is None else start
    q, _, _ = loop_rollout(theta, start, 5, 0.5, 1 / 50)
    return float(np.linalg.norm(loop_forward(arm.link_lengths, q[-1]) - np.asarray(goal)))


@pytest.mark.parametrize(("arm", "goal"), [(THREE, (0.4, 0.5)), (HUMAN, (0.0, 0.5))])
def test_converges_on_a_reachable_goal(arm, goal):
    task = rtla.ReachTask(arm, goal)
    result = rtla.solve(task, seed=0)
    assert result.success
    assert result.convergence_radius == pytest.approx(0.01 * arm.reach)
    assert result.final_distance < result.convergence_radius
    q = result.final_configuration
    assert np.linalg.norm(loop_forward(arm.link_lengths, q) - goal) == pytest.approx(
        result.final_distance, abs=1e-12
    )
    assert independent_distance(arm, goal, result.theta) == pytest.approx(
        result.final_distance, rel=1e-9, abs=1e-12
    )
    np.testing.assert_allclose(result.final_position, loop_forward(arm.link_lengths, q), atol=1e-12)
    assert result.cost == pytest.approx(float(task.cost(result.theta)))
    assert result.updates == 100
    # the costs went down a lot, and the distance record ends at the result
    assert result.history["cost"][-1] < 0.01 * result.history["cost"][0]
    assert result.history["distance_m"][-1] == pytest.approx(result.final_distance)
    assert result.wall_time_s > 0


def test_history_keys_and_shapes():
    task = rtla.ReachTask(THREE, (0.2, 0.6))
    k, updates = 7, 12
    result = rtla.solve(task, seed=1, rollouts=k, updates=updates)
    history = result.history
    assert set(history) == {"cost", "distance_m", "exploration", "rollouts"}
    records = updates + 1
    assert history["cost"].shape == (records,)
    assert history["distance_m"].shape == (records,)
    assert history["exploration"].shape == (records, 3)
    np.testing.assert_array_equal(history["rollouts"][:-1], k * np.arange(1, records))
    assert history["rollouts"][-1] == k * updates + 1  # the final mean is evaluated once more
    np.testing.assert_allclose(  # the initial covariance
        history["exploration"][0], rtla.PIBBSettings().initial_covariance
    )
    zero = np.zeros(task.theta_shape)
    assert history["cost"][0] == pytest.approx(float(task.cost(zero)))
    assert history["distance_m"][0] == pytest.approx(float(task.distance(zero)))
    assert history["cost"][-1] == pytest.approx(result.cost)


def test_rollouts_count_the_extra_mean_without_include_mean():
    task = rtla.ReachTask(THREE, (0.2, 0.6))
    result = rtla.solve(task, seed=1, rollouts=5, updates=4, include_mean=False)
    np.testing.assert_array_equal(result.history["rollouts"], [6, 12, 18, 24, 25])


def test_exploration_history_matches_the_optimiser():
    # replay the same seeded run with PIBB + task.cost by hand
    task = rtla.ReachTask(THREE, (0.2, 0.6))
    result = rtla.solve(task, seed=3, rollouts=6, updates=5)
    optimiser = rtla.PIBB(np.zeros(task.theta_shape), seed=3, rollouts=6, updates=5)
    for update in range(5):
        np.testing.assert_allclose(result.history["exploration"][update], optimiser.exploration())
        samples = optimiser.ask()
        costs = task.cost(samples)
        assert result.history["cost"][update] == pytest.approx(costs[0])  # the mean
        optimiser.tell(costs)
    np.testing.assert_allclose(result.theta, optimiser.mean)


def test_stop_on_success_stops_at_the_first_success():
    task = rtla.ReachTask(HUMAN, (0.0, 0.5))
    result = rtla.solve(task, seed=0, stop_on_success=True)
    assert result.success
    assert result.updates < 100
    distance = result.history["distance_m"]
    assert len(distance) == result.updates + 1
    assert np.all(distance[:-1] >= task.radius)
    assert distance[-1] < task.radius
    assert independent_distance(HUMAN, (0.0, 0.5), result.theta) < task.radius


def test_plateau_stops():
    task = rtla.ReachTask(THREE, (0.4, 0.5))
    plateau, tolerance = 5, 0.05
    result = rtla.solve(task, seed=2, plateau_updates=plateau, plateau_tolerance=tolerance)
    assert result.updates < 100
    cost = result.history["cost"]
    stop = result.updates
    improved = lambda u: cost[u - plateau] - cost[u] > tolerance * abs(cost[u - plateau])  # noqa: E731
    assert not improved(stop)
    assert all(improved(u) for u in range(plateau, stop))


def test_batched_solve_of_several_goals():
    goals = np.array([[0.0, 0.5], [0.6, 0.3], [-0.4, -0.4], [0.3, -0.7]])
    task = rtla.ReachTask(HUMAN, goals)
    result = rtla.solve(task, seed=4, stop_on_success=True)
    assert result.theta.shape == (4, 5, 6)
    assert result.final_configuration.shape == (4, 6)
    assert result.updates.shape == result.success.shape == (4,)
    assert np.all(result.success)
    single = [rtla.solve(rtla.ReachTask(HUMAN, g), seed=4, stop_on_success=True) for g in goals]
    assert [bool(s) for s in result.success] == [r.success for r in single]
    records = result.history["distance_m"]
    assert records.shape == (result.updates.max() + 1, 4)
    assert result.history["exploration"].shape == (result.updates.max() + 1, 4, 6)
    for g, goal in enumerate(goals):
        stop = result.updates[g]
        assert independent_distance(HUMAN, goal, result.theta[g]) == pytest.approx(
            result.final_distance[g], rel=1e-9
        )
        assert records[stop, g] == pytest.approx(result.final_distance[g])
        assert np.all(records[:stop, g] >= task.radius)  # stopped at its first success
        assert np.all(np.isnan(records[stop + 1 :, g]))  # and nothing recorded after


def test_batch_with_starts_and_initial_theta_broadcast():
    goals = np.array([[0.0, 0.5], [0.5, 0.0]])
    starts = np.array([[0.3, 0.0, 0.0], [0.0, -0.3, 0.2]])
    task = rtla.ReachTask(THREE, goals, starts)
    initial = np.full((5, 3), 0.5)
    result = rtla.solve(task, seed=0, updates=0, initial_theta=initial)
    np.testing.assert_array_equal(result.theta, np.broadcast_to(initial, (2, 5, 3)))
    np.testing.assert_allclose(result.cost, task.cost(np.broadcast_to(initial, (2, 5, 3))))


def test_initial_theta_is_respected():
    task = rtla.ReachTask(THREE, (0.4, 0.5))
    initial = np.random.default_rng(5).normal(size=(5, 3))
    result = rtla.solve(task, seed=0, updates=0, initial_theta=initial)
    np.testing.assert_array_equal(result.theta, initial)
    assert result.updates == 0
    assert result.history["cost"][0] == pytest.approx(float(task.cost(initial)))
    assert result.history["rollouts"].tolist() == [1]
    # a solution given as the start is accepted at once
    solved = rtla.solve(task, seed=0, stop_on_success=True)
    again = rtla.solve(task, seed=9, stop_on_success=True, initial_theta=solved.theta)
    assert again.updates == 0
    assert again.success
    np.testing.assert_array_equal(again.theta, solved.theta)


def test_initial_covariance():
    task = rtla.ReachTask(THREE, (0.4, 0.5))
    blocks = np.full((1, 3, 5), 2.0)
    result = rtla.solve(task, seed=0, updates=1, initial_covariance=blocks)
    np.testing.assert_allclose(result.history["exploration"][0], 2.0)
    scalar = rtla.solve(task, seed=0, updates=1, initial_covariance=2.0)
    np.testing.assert_allclose(scalar.history["exploration"][0], 2.0)


def test_same_seed_same_result_and_settings_object():
    task = rtla.ReachTask(THREE, (0.4, 0.5))
    a = rtla.solve(task, seed=7, updates=20)
    b = rtla.solve(task, seed=7, settings=rtla.PIBBSettings(updates=20))
    np.testing.assert_array_equal(a.theta, b.theta)
    for key in a.history:
        np.testing.assert_array_equal(a.history[key], b.history[key])
    c = rtla.solve(task, seed=8, updates=20)
    assert not np.array_equal(a.theta, c.theta)


def test_progress_callback():
    calls = []
    rtla.solve(
        rtla.ReachTask(THREE, (0.4, 0.5)), seed=0, updates=3, progress=lambda *a: calls.append(a)
    )
    assert calls == [(0, 1), (1, 1), (2, 1), (3, 0)]


def test_bad_arguments():
    task = rtla.ReachTask(THREE, (0.4, 0.5))
    with pytest.raises(ValueError, match="rollouts"):
        rtla.solve(task, rollouts=1)
    with pytest.raises(ValueError, match="eliteness"):
        rtla.solve(task, eliteness=-1)
    with pytest.raises(ValueError, match="speed"):
        rtla.solve(task, speed=3)
    with pytest.raises(ValueError, match="not both"):
        rtla.solve(task, settings=rtla.PIBBSettings(), updates=3)
    grid = rtla.ReachTask(THREE, np.zeros((2, 2, 2)) + 0.3)
    with pytest.raises(ValueError, match="1-D batch"):
        rtla.solve(grid)


@pytest.mark.parametrize(
    "spec, goals",
    [("human", [[0.0, 0.5], [0.3, -0.2], [-0.4, 0.1]]), ("planar:0.5,0.3,0.2", [[0.2, 0.6]])],
)
def test_solve_is_the_plain_ask_tell_loop_bit_for_bit(spec, goals):
    """rtla.solve's bookkeeping (views while every task runs, the brief evaluation) gives
    exactly the theta of a plain PIBB ask/evaluate/tell loop with the same seed."""
    arm = rtla.arm_from_spec(spec)
    task = rtla.ReachTask(arm, goal=np.array(goals))
    settings = rtla.PIBBSettings(updates=25)
    result = rtla.solve(task, seed=4, settings=settings)
    optimiser = rtla.PIBB(np.zeros((len(goals), *task.theta_shape)), settings=settings, seed=4)
    costs = []
    for _ in range(settings.updates):
        outcome = task.evaluate(optimiser.ask())
        costs.append(outcome["cost"][:, 0])
        optimiser.tell(outcome["cost"])
    assert np.array_equal(result.theta, optimiser.mean)
    assert np.array_equal(result.history["cost"][:-1], np.array(costs))
    final = task.evaluate(optimiser.mean)
    assert np.array_equal(result.cost, final["cost"])
    assert np.array_equal(result.final_configuration, final["final_configuration"])
    assert np.array_equal(result.final_position, final["final_position"])


def test_stopped_tasks_keep_the_mean_they_stopped_with():
    """With early stopping every task's theta is the mean at its last record and the
    reported distance is that mean's."""
    arm = rtla.arm_from_spec("human")
    goals = sample_goals(arm, 12, np.random.default_rng(0))
    task = rtla.ReachTask(arm, goal=goals)
    result = rtla.solve(task, seed=1, stop_on_success=True, updates=60)
    assert np.unique(result.updates).size > 1  # tasks stopped at different updates
    assert np.allclose(result.final_distance, task.distance(result.theta), rtol=1e-12, atol=0)
    last = result.history["distance_m"][result.updates, np.arange(12)]
    assert np.array_equal(last, result.final_distance)

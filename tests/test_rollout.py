"""Roll-outs: the closed form agrees with a hand-stepped semi-implicit Euler integration."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import rtla
from conftest import THOROUGH, lengths_strategy, loop_cost, loop_rollout
from rtla import ClosedFormRollout, RBFBasis, SteppedRollout

RTOL = 1e-9


def close(actual, expected, scale=1.0):
    """Agreement to 1e-9 relative (absolute 1e-9 of the problem's scale near zero)."""
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * scale)


@st.composite
def problems(draw):
    lengths = draw(lengths_strategy)
    n = len(lengths)
    n_basis = draw(st.integers(1, 7))
    duration = draw(st.floats(0.1, 2.0))
    steps = draw(st.integers(1, 60))
    dt = duration / steps * draw(st.floats(0.8, 1.2))  # not always a divisor of T
    dt = min(dt, duration)
    width = draw(st.one_of(st.none(), st.floats(0.02, 1.0)))
    scale = draw(st.sampled_from([0.1, 1.0, 30.0]))
    seed = draw(st.integers(0, 2**32 - 1))
    samples = draw(st.integers(1, 3))
    rng = np.random.default_rng(seed)
    thetas = rng.normal(scale=scale, size=(samples, n_basis, n))
    start = rng.uniform(-3, 3, size=n)
    goal = rng.uniform(-1, 1, size=2) * sum(lengths) * 0.7
    return lengths, n_basis, duration, dt, width, thetas, start, goal


@THOROUGH
@given(problems())
def test_closed_form_matches_hand_stepping(problem):
    lengths, n_basis, duration, dt, width, thetas, start, goal = problem
    basis = RBFBasis(n_basis, duration, dt, width)
    closed, stepped = ClosedFormRollout(basis), SteppedRollout(basis)
    arm = rtla.PlanarArm(lengths)
    task = rtla.ReachTask(
        arm,
        goal,
        start,
        n_basis=n_basis,
        duration=duration,
        dt=dt,
        width=width,
        allow_unreachable=True,  # the goal of a random arm may lie in its inner hole
    )
    scale = 1.0 + np.abs(start).max() + np.abs(thetas).max() * duration**2
    expected_q = np.array(
        [loop_rollout(t, start, n_basis, duration, dt, width)[0][-1] for t in thetas]
    )
    close(closed.final_configuration(thetas, start), expected_q, scale)
    close(stepped.final_configuration(thetas, start), expected_q, scale)
    close(task.final_configuration(thetas), expected_q, scale)
    close(task.evaluate(thetas)["final_configuration"], expected_q, scale)

    expected_cost = np.array(
        [loop_cost(lengths, goal, t, start, n_basis, duration, dt, width) for t in thetas]
    )
    cost_scale = 1.0 + np.abs(expected_cost).max()
    close(task.cost(thetas), expected_cost, cost_scale)
    close(task.reference_cost(thetas), expected_cost, cost_scale)


@THOROUGH
@given(problems())
def test_trajectories_of_both_rollouts_agree_with_hand_stepping(problem):
    lengths, n_basis, duration, dt, width, thetas, start, _ = problem
    basis = RBFBasis(n_basis, duration, dt, width)
    a = ClosedFormRollout(basis).trajectory(thetas, start)
    b = SteppedRollout(basis).trajectory(thetas, start)
    q, qd, qdd = loop_rollout(thetas[0], start, n_basis, duration, dt, width)
    scale = 1.0 + np.abs(start).max() + np.abs(thetas).max() * max(duration, duration**2)
    for trajectory in (a, b):
        assert trajectory.q.shape == (thetas.shape[0], basis.n_steps + 1, len(lengths))
        np.testing.assert_allclose(trajectory.t, basis.times)
        close(trajectory.q[0], q, scale)
        close(trajectory.qd[0], qd, scale)
        close(trajectory.qdd[0], qdd, scale)
        np.testing.assert_array_equal(trajectory.final_configuration, trajectory.q[:, -1])
        np.testing.assert_allclose(
            trajectory.q[:, 0], np.broadcast_to(start, (len(thetas), len(start)))
        )
        np.testing.assert_array_equal(trajectory.qd[:, 0], 0.0)
    for name in ("q", "qd", "qdd"):
        close(getattr(a, name), getattr(b, name), scale)


def test_acceleration_quadratic_form_matches_stepping():
    basis = RBFBasis(5, 0.5, 0.02)
    thetas = np.random.default_rng(3).normal(scale=5, size=(4, 2, 5, 3))
    weights = np.array([0.5, 0.3, 0.2])
    closed = ClosedFormRollout(basis).weighted_square_acceleration(thetas, weights)
    stepped = SteppedRollout(basis).weighted_square_acceleration(thetas, weights)
    qdd = basis.accelerations(thetas)[..., 1:, :]
    by_hand = basis.step * (qdd**2 * weights).sum(axis=(-1, -2))
    assert closed.shape == (4, 2)
    close(closed, by_hand, by_hand.max())
    close(stepped, by_hand, by_hand.max())


def test_final_configuration_is_linear_in_theta():
    # q(T) = q0 + theta^T h with h = dt^2 sum_j (M - j + 1) g(t_j)
    basis = RBFBasis(3, 0.5, 0.1)  # M = 5
    g, dt = basis.matrix, basis.step
    h = dt**2 * sum((5 - j + 1) * g[j] for j in range(1, 6))
    np.testing.assert_allclose(ClosedFormRollout(basis).final_vector, h, rtol=1e-12)
    theta = np.array([[1.0], [2.0], [-1.0]])
    q = ClosedFormRollout(basis).final_configuration(theta, np.array([0.3]))
    np.testing.assert_allclose(q, 0.3 + theta[:, 0] @ h)


def test_rollouts_batch_with_broadcast_starts():
    basis = RBFBasis(4, 0.5, 0.05)
    rng = np.random.default_rng(5)
    thetas = rng.normal(size=(3, 2, 4, 2))
    starts = rng.normal(size=(3, 1, 2))
    closed = ClosedFormRollout(basis).final_configuration(thetas, starts)
    stepped = SteppedRollout(basis).final_configuration(thetas, starts)
    assert closed.shape == (3, 2, 2)
    close(closed, stepped)
    for i in range(3):
        for s in range(2):
            expected = loop_rollout(thetas[i, s], starts[i, 0], 4, 0.5, 0.05)[0][-1]
            close(closed[i, s], expected)

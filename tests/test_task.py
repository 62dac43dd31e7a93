"""ReachTask: batching, subsets, validation of goals, starts and settings."""

from __future__ import annotations

import numpy as np
import pytest

import rtla
from conftest import loop_cost, loop_forward, loop_rollout

ARM = rtla.PlanarArm([0.5, 0.3, 0.2])


def test_single_task_batches_over_sample_axes():
    task = rtla.ReachTask(ARM, (0.2, 0.6), start=[0.1, 0.2, -0.3])
    thetas = np.random.default_rng(0).normal(scale=10, size=(2, 3, 5, 3))
    out = task.evaluate(thetas)
    assert task.task_shape == ()
    assert out["cost"].shape == (2, 3)
    assert out["final_configuration"].shape == (2, 3, 3)
    assert out["final_position"].shape == (2, 3, 2)
    for index in np.ndindex(2, 3):
        expected = loop_cost(ARM.link_lengths, (0.2, 0.6), thetas[index], [0.1, 0.2, -0.3])
        assert out["cost"][index] == pytest.approx(expected, rel=1e-9)
    assert task.cost(thetas[0, 0]).shape == ()


def test_batched_goals_and_starts_equal_separate_tasks():
    rng = np.random.default_rng(1)
    goals = np.array([[0.2, 0.6], [-0.5, 0.1], [0.0, -0.9], [0.7, 0.0]])
    starts = rng.uniform(-1, 1, size=(4, 3))
    task = rtla.ReachTask(ARM, goals, starts)
    assert task.task_shape == (4,)
    thetas = rng.normal(scale=10, size=(4, 6, 5, 3))
    out = task.evaluate(thetas)
    assert out["cost"].shape == (4, 6)
    for g in range(4):
        single = rtla.ReachTask(ARM, goals[g], starts[g])
        np.testing.assert_allclose(out["cost"][g], single.cost(thetas[g]), rtol=1e-12)
        np.testing.assert_allclose(
            task.final_configuration(thetas)[g], single.final_configuration(thetas[g]), rtol=1e-12
        )
    # one theta per task (no sample axis)
    np.testing.assert_allclose(task.cost(thetas[:, 0]), out["cost"][:, 0], rtol=1e-12)


def test_goal_batch_with_one_start_and_start_batch_with_one_goal():
    goals = np.array([[0.2, 0.6], [-0.5, 0.1]])
    starts = np.array([[0.0, 1.0, 0.0], [0.5, 0.0, -0.5]])
    theta = np.random.default_rng(2).normal(size=(2, 5, 3))
    by_goal = rtla.ReachTask(ARM, goals, start=[0.1, 0.1, 0.1])
    by_start = rtla.ReachTask(ARM, (0.3, 0.3), start=starts)
    assert by_goal.task_shape == by_start.task_shape == (2,)
    for g in range(2):
        assert by_goal.cost(theta)[g] == pytest.approx(
            float(rtla.ReachTask(ARM, goals[g], [0.1, 0.1, 0.1]).cost(theta[g]))
        )
        assert by_start.cost(theta)[g] == pytest.approx(
            float(rtla.ReachTask(ARM, (0.3, 0.3), starts[g]).cost(theta[g]))
        )


def test_two_dimensional_task_batch():
    goals = np.random.default_rng(3).uniform(-0.5, 0.5, size=(2, 3, 2))
    task = rtla.ReachTask(ARM, goals)
    thetas = np.random.default_rng(4).normal(size=(2, 3, 4, 5, 3))
    cost = task.cost(thetas)
    assert cost.shape == (2, 3, 4)
    assert cost[1, 2, 3] == pytest.approx(
        float(rtla.ReachTask(ARM, goals[1, 2]).cost(thetas[1, 2, 3]))
    )


def test_subset_selects_tasks():
    rng = np.random.default_rng(5)
    goals = rng.uniform(-0.6, 0.6, size=(5, 2))
    starts = rng.uniform(-1, 1, size=(5, 3))
    task = rtla.ReachTask(ARM, goals, starts, reach_weight=50.0)
    index = np.array([3, 0])
    sub = task.subset(index)
    assert sub.task_shape == (2,)
    np.testing.assert_array_equal(sub.goal, goals[index])
    np.testing.assert_array_equal(sub.start, starts[index])
    thetas = rng.normal(size=(2, 4, 5, 3))
    for i, g in enumerate(index):
        expected = rtla.ReachTask(ARM, goals[g], starts[g], reach_weight=50.0).cost(thetas[i])
        np.testing.assert_allclose(sub.cost(thetas)[i], expected, rtol=1e-12)
    # the parent is untouched
    assert task.task_shape == (5,)
    assert task.subset(np.array([True, False, False, False, True])).task_shape == (2,)
    # a subset of a goal batch with a shared start
    shared = rtla.ReachTask(ARM, goals).subset(np.array([4]))
    np.testing.assert_array_equal(shared.start, np.zeros((1, 3)))


def test_final_position_distance_and_success():
    task = rtla.ReachTask(ARM, (0.0, 1.0))
    theta = np.zeros((5, 3))
    np.testing.assert_allclose(task.final_position(theta), [1.0, 0.0])
    assert float(task.distance(theta)) == pytest.approx(np.sqrt(2))
    assert not bool(task.success(theta))
    assert task.radius == pytest.approx(0.01)
    assert rtla.ReachTask(ARM, (0.0, 1.0), radius=2.0).success(theta)
    near = rtla.ReachTask(ARM, (0.995, 0.0))
    assert bool(near.success(theta))
    thetas = np.random.default_rng(6).normal(scale=30, size=(3, 5, 3))
    q = task.final_configuration(thetas)
    expected = np.array([loop_forward(ARM.link_lengths, row) for row in q])
    np.testing.assert_allclose(task.final_position(thetas), expected, atol=1e-12)
    np.testing.assert_allclose(task.evaluate(thetas)["final_position"], expected, atol=1e-12)


def test_trajectory_and_shape_properties():
    task = rtla.ReachTask(ARM, (0.2, 0.2), n_basis=4, duration=1.0, dt=0.1)
    assert task.n_basis == 4
    assert task.n_joints == 3
    assert task.theta_shape == (4, 3)
    theta = np.random.default_rng(7).normal(size=(4, 3))
    trajectory = task.trajectory(theta)
    assert trajectory.q.shape == (11, 3)
    np.testing.assert_allclose(trajectory.final_configuration, task.final_configuration(theta))


def test_unreachable_goal_raises_with_the_distance():
    with pytest.raises(ValueError, match=r"0\.5 m outside") as info:
        rtla.ReachTask(ARM, (1.5, 0.0))
    assert "allow_unreachable" in str(info.value)
    annulus = rtla.PlanarArm([3.0, 1.0])  # reachable for 2 <= r <= 4
    with pytest.raises(ValueError, match=r"1\.5 m outside"):
        rtla.ReachTask(annulus, (0.0, 0.5))
    with pytest.raises(ValueError, match=r"2 m outside"):  # the worst goal of a batch
        rtla.ReachTask(ARM, [[0.1, 0.0], [3.0, 0.0], [1.2, 0.0]])
    task = rtla.ReachTask(ARM, (1.5, 0.0), allow_unreachable=True)
    assert np.isfinite(task.cost(np.zeros((5, 3))))
    assert float(task.distance(np.zeros((5, 3)))) == pytest.approx(0.5)


def test_goal_on_the_boundary_is_reachable():
    rtla.ReachTask(ARM, (1.0, 0.0))
    rtla.ReachTask(rtla.PlanarArm([3.0, 1.0]), (0.0, 2.0))


def test_unknown_settings_are_named():
    with pytest.raises(ValueError, match="bogus, n_basiss") as info:
        rtla.ReachTask(ARM, (0.2, 0.2), n_basiss=3, bogus=1)
    assert "n_basis" in str(info.value)  # the known names are listed
    with pytest.raises(ValueError, match="not both"):
        rtla.ReachTask(ARM, (0.2, 0.2), settings=rtla.ReachSettings(), n_basis=3)


@pytest.mark.parametrize(
    ("goal", "start", "match"),
    [
        ((0.1, 0.2, 0.3), None, "goal must have 2"),
        ((0.1,), None, "goal must have 2"),
        ((np.nan, 0.2), None, "goal must be finite"),
        ((np.inf, 0.2), None, "goal must be finite"),
        ("abc", None, "goal must be numeric"),
        ((0.1, 0.2), (0.0, 0.0), "start must have 3"),
        ((0.1, 0.2), (0.0, 0.0, 0.0, 0.0), "start must have 3"),
        ((0.1, 0.2), (0.0, np.nan, 0.0), "start must be finite"),
        ((0.1, 0.2), ("x", 0, 0), "start must be numeric"),
        ([[0.1, 0.2], [0.2, 0.1]], [[0, 0, 0]] * 3, "do not match"),
    ],
)
def test_bad_goals_and_starts(goal, start, match):
    with pytest.raises(ValueError, match=match):
        rtla.ReachTask(ARM, goal, start)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_basis": 0}, "n_basis"),
        ({"duration": 0.0}, "duration"),
        ({"dt": 0.0}, "dt"),
        ({"dt": 1.0}, "dt"),
        ({"radius": 0.0}, "radius"),
        ({"radius": -1.0}, "radius"),
    ],
)
def test_bad_reach_settings(kwargs, field):
    with pytest.raises(ValueError, match=field):
        rtla.ReachTask(ARM, (0.2, 0.2), **kwargs)


def test_bad_theta_shapes():
    task = rtla.ReachTask(ARM, [[0.1, 0.2], [0.3, 0.1]])
    with pytest.raises(ValueError, match=r"\(B, N\)"):
        task.cost(np.zeros((2, 4, 3)))
    with pytest.raises(ValueError, match="task shape"):
        task.cost(np.zeros((3, 5, 3)))


def test_settings_round_trip():
    settings = rtla.ReachSettings(n_basis=3, radius=0.05)
    again = rtla.ReachSettings(**settings.to_dict())
    assert again == settings
    task = rtla.ReachTask(ARM, (0.2, 0.2), settings=settings)
    assert task.n_basis == 3
    assert task.radius == 0.05


class _OtherArm(rtla.PlanarArm):
    """A subclass: evaluate() must treat it as any arm (its own forward_columns)."""


@pytest.mark.parametrize("block", [1, 7, 8192])
def test_evaluation_in_blocks_matches_the_reference(monkeypatch, block):
    monkeypatch.setattr(rtla.closed_form_cost, "BLOCK", block)
    rng = np.random.default_rng(8)
    goals = rng.uniform(-0.6, 0.6, size=(3, 2))
    starts = rng.uniform(-1, 1, size=(3, 3))
    thetas = rng.normal(scale=15, size=(3, 5, 5, 3))  # 15 samples: several blocks
    reference = rtla.ReachTask(ARM, goals, starts).reference_cost(thetas)
    joint_major = np.ascontiguousarray(thetas.swapaxes(-1, -2)).swapaxes(-1, -2)  # PI^BB layout
    assert not joint_major.flags.c_contiguous
    for arm, layout in [(ARM, thetas), (ARM, joint_major), (_OtherArm(ARM.link_lengths), thetas)]:
        task = rtla.ReachTask(arm, goals, starts)
        out = task.evaluate(layout)
        np.testing.assert_allclose(out["cost"], reference, rtol=1e-9)
        for g in range(3):
            for k in range(5):
                q = loop_rollout_final(thetas[g, k], starts[g])
                np.testing.assert_allclose(out["final_configuration"][g, k], q, atol=1e-9)
                np.testing.assert_allclose(
                    out["final_position"][g, k], loop_forward(ARM.link_lengths, q), atol=1e-9
                )


def loop_rollout_final(theta, start):
    return loop_rollout(theta, start, 5, 0.5, 1 / 50)[0][-1]


def test_one_theta_gives_python_float_compatible_scalars():
    task = rtla.ReachTask(ARM, (0.4, 0.5))
    out = task.evaluate(np.zeros((5, 3)))
    for key in ("cost", "reach", "comfort", "acceleration", "distance"):
        assert isinstance(out[key], float), key  # np.float64: JSON-serialisable as is
    assert out["final_configuration"].shape == (3,)
    assert isinstance(task.cost(np.zeros((5, 3))), float)


@pytest.mark.parametrize(
    "module",
    ["rtla.arms.planar", "rtla.arms.presets", "rtla.task", "rtla.pibb", "rtla.solve"],
)
def test_docstring_examples_of_the_core(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0
    assert result.failed == 0


def test_evaluate_brief_has_the_values_of_evaluate():
    arm = rtla.arm_from_spec("human")
    task = rtla.ReachTask(arm, goal=[[0.1, 0.5], [0.4, -0.3]])
    thetas = np.random.default_rng(3).normal(0.0, 2.0, (2, 7, *task.theta_shape))
    full, brief = task.evaluate(thetas), task.evaluate_brief(thetas)
    for key in ("cost", "distance", "final_configuration", "final_position"):
        assert np.array_equal(brief[key], full[key])


def test_evaluate_brief_defers_to_a_subclass_evaluate():
    class Doubled(rtla.ReachTask):
        def evaluate(self, thetas):
            outcome = dict(super().evaluate(thetas))
            outcome["cost"] = 2.0 * outcome["cost"]
            return outcome

    task = Doubled(rtla.arm_from_spec("human"), goal=(0.0, 0.5))
    thetas = np.random.default_rng(0).normal(size=(5, *task.theta_shape))
    plain = rtla.ReachTask(rtla.arm_from_spec("human"), goal=(0.0, 0.5))
    assert np.allclose(task.evaluate_brief(thetas)["cost"], 2.0 * plain.cost(thetas))


@pytest.mark.parametrize(
    "spec, settings, start",
    [
        ("human", {}, None),  # a start of zeros: nothing added
        ("human", {}, "per task"),
        ("planar:0.5,0.3,0.2", {"comfort_weight": 2.5}, "shared"),
        ("planar:0.5,0.3,0.2", {"rest_weight": 1.0}, "per task"),
        ("panda", {"allow_unreachable": True}, None),  # position limits along the path
    ],
)
def test_brief_evaluator_is_evaluate_bit_for_bit(spec, settings, start):
    """The evaluator rtla.solve builds once per set of tasks (start and goal laid out as
    rows) gives exactly evaluate()'s values, for PI^BB's joint-major samples and for
    plain (B, N) thetas."""
    arm = rtla.arm_from_spec(spec)
    rng = np.random.default_rng(7)
    goals = arm.forward(rng.uniform(-0.5, 0.5, (3, arm.n_joints)))
    starts = {
        None: None,
        "per task": rng.uniform(-0.3, 0.3, (3, arm.n_joints)),
        "shared": rng.uniform(-0.3, 0.3, arm.n_joints),
    }[start]
    task = rtla.ReachTask(arm, goal=goals, start=starts, **settings)
    evaluate = task.brief_evaluator((11,))
    joint_major = rng.normal(0.0, 1.0, (3, 11, arm.n_joints, task.n_basis)).swapaxes(-1, -2)
    plain = np.ascontiguousarray(joint_major)
    for thetas in (joint_major, plain):
        full, brief = task.evaluate(thetas), evaluate(thetas)
        for key in ("cost", "distance", "final_configuration", "final_position"):
            assert np.array_equal(brief[key], full[key]), key
    with pytest.raises(ValueError, match="shape"):
        evaluate(plain[:, :5])

"""The amortised model's choice with the task's self-collision term (selection.py)."""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest

import rtla
from rtla.rollout.kinematic import ClosedFormRollout
from rtla.rtm.amortised import AmortisedRTM
from rtla.rtm.amortised.selection import answer_paths, kept_clear, selection_cost
from rtla.sampling import sample_goals

pytest.importorskip("pinocchio")
pytest.importorskip("example_robot_data")

#: The hand folded down onto the base (joint 2 forward, elbow folded): it collides.
FOLDED = np.array([0.4, 1.5, 0.2, -2.1, 0.3, 0.7, 0.2])
K_S = 1e4


@pytest.fixture(scope="module")
def panda_model() -> AmortisedRTM:
    """A briefly trained Panda model: its heads are still diverse, some collide."""
    arm = rtla.arm_from_spec("panda")
    return AmortisedRTM(
        arm, hidden=32, layers=2, heads=8, steps=60, batch=64, validation_goals=0
    ).fit(seed=0)


def _with(model: AmortisedRTM, collision_weight: float, aim: int) -> AmortisedRTM:
    """The same network with k_S ``collision_weight`` and ``aim`` aim corrections."""
    other = copy.copy(model)
    other.settings = replace(model.settings, collision_weight=collision_weight)
    other.training = replace(model.training, aim_corrections=aim)
    return other


def _goals(model: AmortisedRTM, n: int = 60) -> np.ndarray:
    return sample_goals(model.arm, n, np.random.default_rng(3))


def test_answer_paths_are_the_closed_form_roll_outs(panda_model) -> None:
    goals = _goals(panda_model, 20)
    starts = np.broadcast_to(panda_model.arm.default_start(), (20, 7)).copy()
    starts[5:] += np.random.default_rng(0).normal(0.0, 0.1, (15, 7))
    candidates = panda_model.predict_candidates(goals, starts)
    rollout = ClosedFormRollout(panda_model.settings.basis())
    expected = rollout.trajectory(candidates["thetas"], starts[:, None]).q
    paths = answer_paths(panda_model, candidates["postures"], starts)
    np.testing.assert_allclose(paths, expected, rtol=0, atol=1e-12)


def test_theta_output_paths_are_the_closed_form_roll_outs() -> None:
    arm = rtla.arm_from_spec("planar:0.5,0.3,0.2")
    model = AmortisedRTM(arm, hidden=16, heads=2, steps=20, batch=32, output="theta")
    model.fit(seed=1)
    goals = sample_goals(arm, 10, np.random.default_rng(2))
    starts = np.random.default_rng(4).normal(0.0, 0.3, (10, 3))
    thetas = model.predict_candidates(goals, starts)["thetas"]
    expected = ClosedFormRollout(model.settings.basis()).trajectory(thetas, starts[:, None]).q
    np.testing.assert_allclose(answer_paths(model, thetas, starts), expected, atol=1e-12)


def test_without_the_term_the_choice_is_the_closed_form_cost(panda_model) -> None:
    candidates = panda_model.predict_candidates(_goals(panda_model))
    starts = np.broadcast_to(panda_model.arm.default_start(), (60, 7))
    assert selection_cost(panda_model, candidates, starts) is candidates["cost"]
    chosen, aimed = candidates["postures"][:, 0], candidates["postures"][:, 1]
    assert kept_clear(panda_model, _goals(panda_model), starts, chosen, aimed) is aimed


def test_with_the_term_the_choice_is_the_cheapest_head_of_the_task_cost(panda_model) -> None:
    goals = _goals(panda_model)
    charged = _with(panda_model, K_S, aim=0)
    thetas = charged.predict_candidates(goals)["thetas"]  # (G, H, B, N)
    task = charged.task(goals)  # the task's own cost, self-collision term included
    assert task.path_cost is not None
    cost = task.cost(thetas)  # (G, H)
    predicted = charged.predict(goals)
    np.testing.assert_allclose(task.cost(predicted), cost.min(axis=1), rtol=1e-5)
    # the term changes some choices, and never to a path that collides more
    plain = _with(panda_model, 0.0, aim=0).predict(goals)
    changed = np.any(predicted != plain, axis=(1, 2))
    assert changed.any()
    trajectory = ClosedFormRollout(task.basis)
    penetration = task.path_cost(trajectory.trajectory(predicted, task.start).q)
    before = task.path_cost(trajectory.trajectory(plain, task.start).q)
    assert np.all(penetration[changed] < before[changed])


def test_an_aim_correction_into_collision_is_not_kept(panda_model) -> None:
    arm = panda_model.arm
    ready = arm.default_start()
    goals = np.tile(arm.forward(FOLDED), (2, 1))  # the folded hand, on the base
    starts = np.broadcast_to(ready, (2, 7))

    def on_the_way(fraction: float) -> np.ndarray:
        return ready + fraction * (FOLDED - ready)

    # goal 1: the aim reaches the goal exactly, through the base; goal 2: it gets
    # closer and stays clear
    chosen = np.stack([on_the_way(0.8), on_the_way(0.5)])
    aimed = np.stack([FOLDED, on_the_way(0.8)])
    kept = kept_clear(_with(panda_model, K_S, aim=2), goals, starts, chosen, aimed)
    np.testing.assert_array_equal(kept, np.stack([chosen[0], aimed[1]]))
    # the independent verdict: the task's own cost with the term, of both minimum-effort moves
    task = rtla.ReachTask(arm, goals, starts, collision_weight=K_S)
    profile = ClosedFormRollout(task.basis).minimum_effort_profile
    cost = {
        name: task.cost((postures - starts)[:, None, :] * profile[:, None])
        for name, postures in (("chosen", chosen), ("aimed", aimed))
    }
    np.testing.assert_array_equal(cost["aimed"] <= cost["chosen"], [False, True])
    assert (
        task.distance((aimed - starts)[:, None, :] * profile[:, None])[0] < 1e-9
    )  # the rejected aim was on its goal
    # without the term the aim's answer is kept as it is
    plain = kept_clear(_with(panda_model, 0.0, aim=2), goals, starts, chosen, aimed)
    assert plain is aimed


def test_aimed_prediction_with_the_term_is_no_costlier_than_without_aim(panda_model) -> None:
    goals = _goals(panda_model)
    task = _with(panda_model, K_S, aim=0).task(goals)
    raw = _with(panda_model, K_S, aim=0).predict(goals)
    aimed = _with(panda_model, K_S, aim=2).predict(goals)
    assert np.all(task.cost(aimed) <= task.cost(raw) * (1 + 1e-9))


def test_rtla_predict_collision_weight_charges_the_term(panda_model, tmp_path) -> None:
    import contextlib
    import io
    import json

    from rtla.cli import main
    from rtla.rtm import save_model

    goals = _goals(panda_model)
    charged = _with(panda_model, K_S, aim=2).predict(goals)
    plain = panda_model.predict(goals)
    changed = np.flatnonzero(np.any(charged != plain, axis=(1, 2)))
    assert changed.size
    rows = np.concatenate([changed[:2], [i for i in range(len(goals)) if i not in changed][:2]])
    goals_file = tmp_path / "goals.csv"
    np.savetxt(goals_file, goals[rows], delimiter=",", header="x,y,z", comments="")
    save_model(panda_model, tmp_path / "model")

    def predicted(*extra: str) -> np.ndarray:
        out = io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
            code = main(
                ["predict", str(tmp_path / "model"), "--goals", str(goals_file), *extra, "--json"]
            )
        assert code == 0
        return np.array([p["theta"] for p in json.loads(out.getvalue())["predictions"]])

    # the same goals in the same batch as the library (float32 inference rounds by batch)
    expected = _with(panda_model, K_S, aim=2).predict(goals[rows])
    np.testing.assert_allclose(predicted("--collision-weight", "1e4"), expected, atol=1e-9)
    expected = panda_model.predict(goals[rows])  # the model's own k_S: 0
    np.testing.assert_allclose(predicted(), expected, atol=1e-9)
    assert np.any(np.abs(predicted("--collision-weight", "1e4") - expected) > 1e-3)

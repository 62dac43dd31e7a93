"""Predictive closed-loop re-planning: online identification of the executing arm and
re-plans through its simulator (rtla.rollout.identification, rtla.rollout.predictive)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rtla
from rtla.errors import ConfigurationError
from rtla.rollout.closed_loop import closed_loop_reaches, simulate_plan
from rtla.rollout.identification import ArmParameters, ModelPool, identify
from rtla.rollout.mujoco import MujocoRollout
from rtla.rollout.predictive import PredictiveSettings, physics_states
from rtla.rollout.segments import integrate_segment
from rtla.rtm import load_model

DATA = Path(__file__).parent / "data"
ARM3 = rtla.arm_from_spec("planar:0.5,0.3,0.2")
GOALS = np.array([[0.4, 0.5], [-0.3, 0.6], [0.7, -0.2], [0.2, -0.7], [-0.6, -0.3], [0.5, 0.1]])


@pytest.fixture(scope="module")
def model():
    return load_model(DATA / "servo_corrected_v1" / "planar_3dof")


def _starts(count: int) -> np.ndarray:
    return np.broadcast_to(ARM3.default_start(), (count, 3)).copy()


def test_nominal_is_the_same_roll_out_without_its_perturbation():
    basis = rtla.ReachSettings().basis()
    perturbed = MujocoRollout.for_arm(ARM3, basis, perturbation=3)
    nominal = perturbed.nominal()
    assert nominal.perturbation is None and perturbed.perturbation == 3
    assert nominal.model is perturbed.model
    assert nominal.nominal() is nominal
    thetas = np.random.default_rng(0).normal(scale=2.0, size=(2, basis.n_basis, 3))
    alone = MujocoRollout.for_arm(ARM3, basis)
    np.testing.assert_array_equal(
        nominal.final_configuration(thetas, _starts(2)),
        alone.final_configuration(thetas, _starts(2)),
    )


def test_identification_recovers_the_servo_gains_of_an_arm_that_differs():
    basis = rtla.ReachSettings().basis()
    rollout = MujocoRollout.for_arm(ARM3, basis)
    parameters = ArmParameters(rollout.model, 3, ("gains",))
    assert parameters.count == 6  # position and velocity gain of each joint
    rng = np.random.default_rng(4)
    truth = rng.uniform(-0.2, 0.2, (4, parameters.count))
    true_arms = ModelPool(parameters).models(truth)  # the arms that execute
    starts = _starts(4)
    accelerations = rng.normal(scale=20.0, size=(4, basis.n_steps, 3))
    plan_q, plan_qd = integrate_segment(starts, np.zeros_like(starts), accelerations, basis.step)
    states = physics_states(rollout, starts, np.zeros_like(starts))
    q, qd, _ = simulate_plan(rollout, states, plan_q, plan_qd, models=true_arms)
    steps = np.arange(2, basis.n_steps + 1, 2)  # measured every other step
    measured = np.stack([q[:, steps - 1], qd[:, steps - 1]], axis=2)

    def simulate(models, states, plan_q, plan_qd):
        return simulate_plan(rollout, states, plan_q, plan_qd, models=models)[:2]

    estimate = identify(
        simulate,
        ModelPool(parameters),
        np.zeros_like(truth),
        states,
        plan_q,
        plan_qd,
        steps,
        measured,
        iterations=4,
        ridge=1e-6,
    )
    np.testing.assert_allclose(estimate, truth, atol=0.02)


def test_unknown_parameter_groups_and_bad_settings_are_refused():
    rollout = MujocoRollout.for_arm(ARM3, rtla.ReachSettings().basis())
    with pytest.raises(ConfigurationError, match="identified parameters must be among"):
        ArmParameters(rollout.model, 3, ("friction",))
    # the planar arm has no joint damping: nothing to scale, the group is left out
    assert ArmParameters(rollout.model, 3, ("damping",)).count == 0
    assert ArmParameters(rollout.model, 3, ("gains", "masses")).count == 6 + 3  # 3 links
    for bad in ({"iterations": 0}, {"drift": 2.0}, {"window_s": 0.0}, {"iterations": True}):
        with pytest.raises(ConfigurationError):
            PredictiveSettings(**bad)


def test_re_planned_on_the_arm_that_executes_the_reach_ends_on_its_target(model):
    # nominal arm: the prediction is the execution, so the closed loop lands on the
    # kinematic target however far the (small, inaccurate) model's open loop misses
    basis = model.settings.basis()
    rollout = MujocoRollout.for_arm(ARM3, basis)
    starts = _starts(len(GOALS))
    targets = model.kinematic_target(GOALS, starts)
    open_loop = rollout.final_configuration(model.predict(GOALS, starts), starts)
    run = closed_loop_reaches(model, rollout, GOALS, starts, 0.1)
    closed = np.abs(run.final_configuration - targets).max(axis=-1)
    assert np.all(closed < 1e-3)
    assert np.all(closed <= np.abs(open_loop - targets).max(axis=-1) + 1e-9)


def test_the_closed_loop_beats_the_open_loop_on_perturbed_arms(model):
    basis = model.settings.basis()
    rollout = MujocoRollout.for_arm(ARM3, basis, perturbation=5)
    starts = _starts(len(GOALS))
    targets = model.kinematic_target(GOALS, starts)
    thetas = model.predict(GOALS, starts)
    open_loop = rollout.final_configuration(thetas, starts)
    open_miss = np.linalg.norm(ARM3.forward(open_loop) - ARM3.forward(targets), axis=-1)
    for settings, factor in ((PredictiveSettings(), 0.2), (PredictiveSettings(identify=()), 0.3)):
        run = closed_loop_reaches(model, rollout, GOALS, starts, 0.1, predictive=settings)
        closed = run.final_configuration
        closed_miss = np.linalg.norm(ARM3.forward(closed) - ARM3.forward(targets), axis=-1)
        assert np.median(closed_miss) < factor * np.median(open_miss), settings
        assert closed_miss.max() < open_miss.max()

"""Predictive closed-loop re-planning: online identification of the executing arm and
re-plans through its simulator (rtla.rollout.identification, rtla.rollout.predictive)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rtla
from rtla.errors import ConfigurationError
from rtla.rollout.closed_loop import (
    Reference,
    Samples,
    closed_loop_reaches,
    simulate_plan,
    simulate_steps,
)
from rtla.rollout.controllers import servo_targets
from rtla.rollout.identification import ArmParameters, ModelPool, identify
from rtla.rollout.linear_identification import LinearIdentification
from rtla.rollout.mujoco import MujocoRollout, planar_arm_mjcf
from rtla.rollout.perturbation import PerturbationRanges, perturbed_models
from rtla.rollout.predictive import PredictiveReplanner, PredictiveSettings, physics_states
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
    exact = PredictiveSettings(prediction_steps=None)  # predicted at the arm's time step
    run = closed_loop_reaches(model, rollout, GOALS, starts, 0.1, predictive=exact)
    closed = np.abs(run.final_configuration - targets).max(axis=-1)
    assert np.all(closed < 1e-3)
    assert np.all(closed <= np.abs(open_loop - targets).max(axis=-1) + 1e-9)
    # the default predicts on a coarser time step while much of the reach is left: the
    # last re-plans, at the arm's, land within a small fraction of R_c (10 mm here)
    run = closed_loop_reaches(model, rollout, GOALS, starts, 0.1)
    miss = np.linalg.norm(ARM3.forward(run.final_configuration) - ARM3.forward(targets), axis=-1)
    assert miss.max() < 0.003


def test_the_closed_loop_beats_the_open_loop_on_perturbed_arms(model):
    basis = model.settings.basis()
    rollout = MujocoRollout.for_arm(ARM3, basis, perturbation=5)
    starts = _starts(len(GOALS))
    targets = model.kinematic_target(GOALS, starts)
    thetas = model.predict(GOALS, starts)
    open_loop = rollout.final_configuration(thetas, starts)
    open_miss = np.linalg.norm(ARM3.forward(open_loop) - ARM3.forward(targets), axis=-1)
    variants = (
        (PredictiveSettings(), 0.2),
        (PredictiveSettings(identification="gauss_newton"), 0.2),
        (PredictiveSettings(identify=()), 0.3),
    )
    for settings, factor in variants:
        run = closed_loop_reaches(model, rollout, GOALS, starts, 0.1, predictive=settings)
        closed = run.final_configuration
        closed_miss = np.linalg.norm(ARM3.forward(closed) - ARM3.forward(targets), axis=-1)
        assert np.median(closed_miss) < factor * np.median(open_miss), settings
        assert closed_miss.max() < open_miss.max()


def test_the_linear_identification_recovers_the_gains_and_damping_a_perturbation_drew():
    # an arm with joint damping; the perturbation's own draws of gains and damping are
    # the truth (masses left nominal: their error is not one factor per joint)
    basis = rtla.ReachSettings().basis()
    xml = planar_arm_mjcf(ARM3.link_lengths, timestep=basis.step)
    xml = xml.replace('axis="0 0 1"/>', 'axis="0 0 1" damping="0.05"/>')
    rollout = MujocoRollout(basis, xml, gain_configuration=ARM3.default_start())
    nominal = rollout.model
    arms = perturbed_models(nominal, 4, 11, np.arange(6), PerturbationRanges(mass=(1.0, 1.0)))
    gains = np.stack([m.actuator_gainprm[:6, 0] for m in arms]) / nominal.actuator_gainprm[:6, 0]
    damping = np.stack([m.dof_damping[:3] for m in arms]) / nominal.dof_damping[:3]
    assert np.abs(np.log(gains)).max() > 0.05 and np.abs(np.log(damping)).max() > 0.2
    starts = _starts(4)
    rng = np.random.default_rng(2)
    accelerations = rng.normal(scale=20.0, size=(4, basis.n_steps, 3))
    plan_q, plan_qd = integrate_segment(starts, np.zeros_like(starts), accelerations, basis.step)
    states = physics_states(rollout, starts, np.zeros_like(starts))
    q, qd, _, (targets_q, targets_qd) = simulate_steps(
        rollout, states, plan_q, plan_qd, models=arms
    )
    q = np.concatenate([starts[:, None], q], axis=1)
    qd = np.concatenate([np.zeros_like(starts)[:, None], qd], axis=1)
    h = basis.step / rollout.substeps
    for stride in (1, 7):  # the vectorised inverse dynamics, and mj_inverse sample by sample
        identification = LinearIdentification(
            nominal, 3, 4, ("gains", "damping"), ridge=1e-10, stride=stride
        )
        half = q.shape[1] // 2  # two segments, accumulated
        for part in (slice(0, half + 1), slice(half, None)):
            steps = slice(part.start, None if part.stop is None else part.stop - 1)
            identification.add(
                Samples(h, q[:, part], qd[:, part], targets_q[:, steps], targets_qd[:, steps])
            )
        estimate = identification.log_factors()
        np.testing.assert_allclose(estimate[:, :6], np.log(gains), atol=1e-6)
        np.testing.assert_allclose(estimate[:, 6:], np.log(damping), atol=1e-6)
    # in the order of ArmParameters: the pooled models are the perturbed arms again
    parameters = ArmParameters(nominal, 3, ("gains", "damping"))
    for mine, theirs in zip(ModelPool(parameters).models(estimate), arms, strict=True):
        np.testing.assert_allclose(mine.actuator_gainprm, theirs.actuator_gainprm, rtol=1e-6)
        np.testing.assert_allclose(mine.dof_damping, theirs.dof_damping, rtol=1e-6)
    # the gains alone (2 x 2 systems solved in closed form), on arms whose damping is nominal
    gain_only = perturbed_models(nominal, 4, 11, np.arange(6), PerturbationRanges((1, 1), (1, 1)))
    q, qd, _, (targets_q, targets_qd) = simulate_steps(
        rollout, states, plan_q, plan_qd, models=gain_only
    )
    identification = LinearIdentification(nominal, 3, 4, ("gains",), ridge=1e-10, stride=3)
    identification.add(
        Samples(
            h,
            np.concatenate([starts[:, None], q], axis=1),
            np.concatenate([np.zeros_like(starts)[:, None], qd], axis=1),
            targets_q,
            targets_qd,
        )
    )
    np.testing.assert_allclose(identification.log_factors(), np.log(gains), atol=1e-6)
    # samples near an effort limit (here every one) are left out: nothing moves from 1
    samples = Samples(
        h,
        np.concatenate([starts[:, None], q], axis=1),
        np.concatenate([np.zeros_like(starts)[:, None], qd], axis=1),
        targets_q,
        targets_qd,
    )
    limited = LinearIdentification(nominal, 3, 4, ("gains",), effort=np.full(3, 1e-9))
    limited.add(samples)
    np.testing.assert_array_equal(limited.log_factors(), 0.0)
    with pytest.raises(ConfigurationError, match="gauss_newton"):
        LinearIdentification(nominal, 3, 4, ("masses",))


def test_a_coarse_prediction_ends_at_the_executing_arms_time_step():
    settings = PredictiveSettings(prediction_steps=40)
    basis = rtla.ReachSettings().basis()
    rollout = MujocoRollout.for_arm(ARM3, basis)
    starts = _starts(1)
    zero = np.zeros((1, basis.n_steps, 3))
    replanner = PredictiveReplanner(rollout, starts, starts, zero, settings)
    assert [replanner.prediction_substeps(k) for k in (20, 8, 4, 3)] == [2, 5, 10, 10]
    with pytest.raises(ConfigurationError, match="prediction_steps"):
        PredictiveSettings(prediction_steps=0)
    with pytest.raises(ConfigurationError, match="identification must be"):
        PredictiveSettings(identification="newton")


def test_a_coarse_prediction_with_the_arms_servo_lead_is_closer_to_the_arms_own():
    basis = rtla.ReachSettings().basis()
    rollout = MujocoRollout.for_arm(ARM3, basis)
    starts = _starts(4)
    rng = np.random.default_rng(8)
    accelerations = rng.normal(scale=30.0, size=(4, basis.n_steps, 3))
    now = Reference(starts, np.zeros_like(starts), accelerations[:, 5:])
    states = physics_states(rollout, starts, np.zeros_like(starts))

    def end(**options):
        settings = PredictiveSettings(identify=(), **options)
        replanner = PredictiveReplanner(rollout, starts, starts, accelerations, settings)
        return replanner.predicted_end(states, now, now.accelerations)

    exact = end(prediction_steps=None)  # the arm's own time step: what it does
    lead = np.abs(end(prediction_steps=40) - exact).max()  # 2 substeps instead of 10
    plain = np.abs(end(prediction_steps=40, matched_lead=False) - exact).max()
    assert lead < 0.5 * plain
    # the servo targets at a lead of one physics step are the default ones
    plan = rng.normal(size=(2, 6, 3))
    np.testing.assert_array_equal(servo_targets(plan, 4, 1.0), servo_targets(plan, 4))
    half = servo_targets(plan, 4, 0.5)  # halfway through each physics step
    np.testing.assert_allclose(half[:, 0], plan[:, 0] + (plan[:, 1] - plan[:, 0]) / 8)

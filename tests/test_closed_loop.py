"""Closed-loop execution: segment plans, re-planning from the simulated state, old files."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rtla
from rtla.errors import ConfigurationError
from rtla.rollout.closed_loop import (
    Reference,
    closed_loop_reaches,
    execute_closed_loop,
    replan_steps,
)
from rtla.rollout.mujoco import MujocoRollout
from rtla.rollout.segments import integrate_segment, segment_accelerations
from rtla.rtm import ServoCorrectedRTM, load_model

DATA = Path(__file__).parent / "data"
ARM3 = rtla.arm_from_spec("planar:0.5,0.3,0.2")


# ------------------------------------------------------------------ segment plans
@settings(max_examples=40, deadline=None)
@given(
    steps=st.integers(3, 40),
    seed=st.integers(0, 2**31 - 1),
    dt=st.sampled_from([0.01, 0.02, 0.05]),
)
def test_a_segment_plan_ends_at_its_target_at_rest_with_the_least_jerk(steps, seed, dt):
    rng = np.random.default_rng(seed)
    q, qd, target, a0 = (rng.normal(size=(2, 3)) for _ in range(4))
    plan = segment_accelerations(q, qd, target, steps, dt, a0)
    assert plan.shape == (2, steps, 3)
    # integrated step by step (semi-implicit Euler, as the policy)
    position, velocity = q.copy(), qd.copy()
    for k in range(steps):
        velocity = velocity + dt * plan[:, k]
        position = position + dt * velocity
    np.testing.assert_allclose(position, target, atol=1e-8)
    np.testing.assert_allclose(velocity, 0.0, atol=1e-8)
    np.testing.assert_allclose(plan[:, -1], 0.0, atol=1e-8)
    angles, velocities = integrate_segment(q, qd, plan, dt)
    np.testing.assert_allclose(angles[:, -1], position, atol=1e-12)
    np.testing.assert_allclose(velocities[:, 0], qd)

    def jerk(a: np.ndarray) -> float:
        return float(np.sum(np.diff(np.concatenate([a0[:, None], a], axis=1), axis=1) ** 2))

    # any feasible change (zero end position, velocity and acceleration) costs more
    change = rng.normal(size=(steps,))
    basis = np.stack([dt**2 * np.arange(steps, 0, -1), np.full(steps, dt), np.eye(steps)[-1]])
    change -= basis.T @ np.linalg.lstsq(basis.T, change, rcond=None)[0]
    assert np.allclose(basis @ change, 0.0, atol=1e-12)
    other = plan + 1e-3 * change[None, :, None]
    assert jerk(other) >= jerk(plan) - 1e-12


def test_the_rest_to_rest_profile_moves_by_one_and_ends_at_rest():
    basis = rtla.ReachSettings().basis()
    closed = rtla.ClosedFormRollout(basis)
    moves = np.array([0.3, -0.2, 1.1])
    thetas = closed.thetas_for_moves(moves, closed.rest_to_rest_profile)
    stepped = rtla.SteppedRollout(basis).trajectory(thetas, np.zeros(3))
    np.testing.assert_allclose(stepped.q[-1], moves, atol=1e-12)
    np.testing.assert_allclose(stepped.qd[-1], 0.0, atol=1e-12)
    effort = closed.weighted_square_acceleration(thetas, np.ones(3))
    least = closed.weighted_square_acceleration(closed.thetas_for_moves(moves), np.ones(3))
    assert effort > least  # ending at rest costs effort


def _mode_response(accelerations: np.ndarray, mode: complex, dt: float) -> complex:
    """z(T) of z' = mode z + a(t), a(t) impulses dt a_k at t_k, by stepping z."""
    z = 0j
    for a in accelerations:
        z = np.exp(mode * dt) * z + dt * a
    return z


def test_the_zero_vibration_profile_moves_by_one_and_leaves_its_mode_at_rest():
    basis = rtla.ReachSettings().basis()
    closed = rtla.ClosedFormRollout(basis)
    mode = complex(-2.8, 20.9)  # a lightly damped mode near 3.3 Hz
    profile = closed.zero_vibration_profile(mode)
    moves = np.array([0.3, -0.2, 1.1])
    stepped = rtla.SteppedRollout(basis).trajectory(closed.thetas_for_moves(moves, profile), 0)
    np.testing.assert_allclose(stepped.q[-1], moves, atol=1e-12)
    unit = basis.accelerations(profile[:, None])[1:, 0]  # the profile's accelerations
    scale = np.abs(unit).sum() * basis.step
    assert abs(_mode_response(unit, mode, basis.step)) < 1e-9 * scale
    # insensitive to the mode's frequency: a 10 % error leaves far less than the
    # rest-to-rest profile does
    rest = basis.accelerations(closed.rest_to_rest_profile[:, None])[1:, 0]
    for factor in (0.9, 1.1):
        shaped = abs(_mode_response(unit, mode * factor, basis.step))
        assert shaped < 0.1 * abs(_mode_response(rest, mode * factor, basis.step))


def test_the_slowest_servo_mode_of_a_critically_damped_link_is_its_servo_pole():
    from rtla.rollout.controllers import slowest_servo_mode

    arm = rtla.arm_from_spec("planar:0.5")
    rollout = MujocoRollout.for_arm(arm, rtla.ReachSettings().basis(), servo_frequency=10.0)
    mode = slowest_servo_mode(rollout.model, arm.default_start())
    # one joint, kp = m w^2, kv = 2 m w: a double real pole at -w, nothing oscillates
    np.testing.assert_allclose(mode, -2 * np.pi * 10.0, rtol=1e-4)


@pytest.mark.parametrize(
    ("every", "expected"), [(0.1, (5, 10, 15, 20)), (0.2, (10, 20)), (0.02, tuple(range(1, 23)))]
)
def test_replan_instants(every, expected):
    assert replan_steps(rtla.ReachSettings().basis(), every) == expected


@pytest.mark.parametrize("every", [0.03, 0.0, -0.1, 0.5, 0.48, float("nan"), "x"])
def test_bad_replan_intervals_are_refused(every):
    with pytest.raises(ConfigurationError, match="replan-every"):
        replan_steps(rtla.ReachSettings().basis(), every)


# ------------------------------------------------------------ segment by segment
@pytest.mark.parametrize("perturbation", [None, 3])
def test_segments_without_replanning_equal_one_mujoco_rollout(perturbation):
    settings = rtla.ReachSettings()
    basis = settings.basis()
    rollout = MujocoRollout.for_arm(ARM3, basis, perturbation=perturbation)
    rng = np.random.default_rng(0)
    thetas = rng.normal(scale=20.0, size=(4, basis.n_basis, 3))
    starts = ARM3.default_start() + rng.normal(scale=0.2, size=(4, 3))
    accelerations = basis.accelerations(thetas)[:, 1:]
    observed = []

    class Observer:  # a planner that keeps the plan and reads the control-rate states
        def __call__(self, *_):
            return None

        def observe(self, samples):
            observed.append(samples)

    run = execute_closed_loop(rollout, accelerations, starts, Observer(), 0.1)
    whole = rollout.trajectory(thetas, starts)
    # one segment's samples before each re-plan, at the physics step, on the grid's states
    sub = rollout.substeps
    assert len(observed) == len(run.replan_steps) and len(run.samples) == 5
    for samples, (begin, end) in zip(
        observed, itertools.pairwise((0, *run.replan_steps)), strict=True
    ):
        assert samples.step == basis.step / sub and samples.q.shape[1] == (end - begin) * sub + 1
        np.testing.assert_array_equal(samples.q[:, ::sub], run.q[:, begin : end + 1])
        np.testing.assert_array_equal(samples.qd[:, ::sub], run.qd[:, begin : end + 1])
        np.testing.assert_allclose(
            samples.targets_q[:, sub - 1 :: sub], run.reference[:, begin + 1 : end + 1]
        )
    np.testing.assert_array_equal(run.q, whole.q)
    np.testing.assert_array_equal(run.qd[:, 1:], whole.qd[:, 1:])
    assert run.replan_steps == (5, 10, 15, 20) and len(run.replan_seconds) == 4
    kinematic = rtla.ClosedFormRollout(basis).trajectory(thetas, starts)
    np.testing.assert_allclose(run.reference, kinematic.q, atol=1e-12)


def test_a_replan_restarts_the_reference_at_the_state_it_is_given():
    basis = rtla.ReachSettings().basis()
    rollout = MujocoRollout.for_arm(ARM3, basis)
    starts = np.broadcast_to(ARM3.default_start(), (2, 3)).copy()
    target = starts + np.array([0.4, -0.3, 0.2])
    zero = np.zeros((2, basis.n_steps, 3))

    def planner(q, qd, remaining, now):
        steps = round(remaining / basis.step)
        assert isinstance(now, Reference) and now.accelerations.shape[1] == steps
        return Reference(q, qd, segment_accelerations(q, qd, target, steps, basis.step))

    run = execute_closed_loop(rollout, zero, starts, planner, 0.2)
    np.testing.assert_allclose(run.reference[:, [10, 20]], run.q[:, [10, 20]])
    np.testing.assert_allclose(run.reference[:, -1], target, atol=1e-12)
    assert np.abs(run.q[:, -1] - target).max() < 0.05  # the servos follow, with a lag


# ------------------------------------------------------------ models, old and new
OLD_SERVO = DATA / "servo_corrected_v1"


def test_a_servo_corrected_file_of_before_predicts_as_it_did():
    # written and predicted by the code before closed-loop re-planning (4d60113)
    expected = np.load(OLD_SERVO / "expected_predictions.npz")
    model = load_model(OLD_SERVO / "planar_3dof")
    assert isinstance(model, ServoCorrectedRTM) and model.segments is None
    assert model.profile == "minimum_effort" and model.replan_origin == "predictive"
    np.testing.assert_array_equal(
        model.predict(expected["goals"], expected["starts"]), expected["thetas"]
    )


@pytest.mark.parametrize(
    "path", [OLD_SERVO / "planar_3dof", DATA / "amortised_v1" / "planar_posture_fixed"]
)
def test_replanning_from_rest_with_the_whole_duration_is_the_open_loop_plan(path):
    model = load_model(path)
    basis = model.settings.basis()
    goals = np.array([[0.4, 0.5], [-0.3, 0.6]])
    starts = np.broadcast_to(model.arm.default_start(), (2, 3))
    plan = model.replan(starts, np.zeros((2, 3)), basis.duration, goals)
    np.testing.assert_array_equal(plan, basis.accelerations(model.predict(goals, starts))[:, 1:])
    single = model.replan(starts[0], np.zeros(3), basis.duration, goals[0])
    np.testing.assert_allclose(single, plan[0], rtol=1e-5)  # float32 network: batch vs one
    # moving, or with less time, it ends at the kinematic target at rest
    qd = np.full((2, 3), 0.5)
    moving = model.replan(starts, qd, 0.3, goals, targets=model.kinematic_target(goals, starts))
    angles, velocities = integrate_segment(starts, qd, moving, basis.step)
    np.testing.assert_allclose(angles[:, -1], model.kinematic_target(goals, starts), atol=1e-9)
    np.testing.assert_allclose(velocities[:, -1], 0.0, atol=1e-9)


def test_a_continued_reference_without_a_learnt_offset_is_the_open_loop_reach():
    model = load_model(OLD_SERVO / "planar_3dof")
    model.segments = None
    basis = model.settings.basis()
    rollout = MujocoRollout.for_arm(ARM3, basis, perturbation=5)
    goals = np.array([[0.4, 0.5], [-0.3, 0.6], [0.7, -0.2]])
    starts = np.broadcast_to(ARM3.default_start(), (3, 3)).copy()
    run = closed_loop_reaches(model, rollout, goals, starts, 0.1, origin="reference")
    open_loop = rollout.final_configuration(model.predict(goals, starts), starts)
    np.testing.assert_allclose(run.final_configuration, open_loop, atol=1e-9)


def test_bad_remaining_times_are_refused():
    model = load_model(OLD_SERVO / "planar_3dof")
    for remaining in (0.03, 0.04, 0.6, float("nan")):
        with pytest.raises(ConfigurationError, match="remaining_time"):
            model.replan(ARM3.default_start(), np.zeros(3), remaining, np.array([0.4, 0.5]))


@pytest.mark.parametrize("origin", ["reference", "state"])
def test_learnt_segments_are_saved_and_replan_the_same_after_loading(origin, tmp_path):
    from rtla.rtm import save_model

    model = load_model(OLD_SERVO / "planar_3dof")  # small: hidden 16, 100 steps
    basis = model.settings.basis()
    arms = MujocoRollout.for_arm(ARM3, basis, perturbation=11)
    model.fit_segments(arms, 0.2, origin=origin, rounds=2, samples=30, seed=4)
    assert model.replan_origin == origin and len(model.segments.history) == 2
    save_model(model, tmp_path / "m")
    loaded = load_model(tmp_path / "m")
    assert loaded.segments.origin == origin and loaded.segments.every == 0.2
    goals = np.array([[0.4, 0.5], [-0.3, 0.6]])
    starts = np.broadcast_to(ARM3.default_start(), (2, 3)).copy()
    np.testing.assert_array_equal(loaded.predict(goals, starts), model.predict(goals, starts))
    run = closed_loop_reaches(model, arms, goals, starts, 0.2)
    again = closed_loop_reaches(loaded, arms, goals, starts, 0.2)
    np.testing.assert_array_equal(again.q, run.q)
    # a single goal's re-plan is the batch's first row
    now = run.references[10]
    targets = model.kinematic_target(goals, starts)
    reference = None if origin == "state" else now
    batch = model.replan(
        run.q[:, 10], run.qd[:, 10], 0.3, goals, targets=targets, reference=reference
    )
    one = None if origin == "state" else Reference(now.q[0], now.qd[0], now.accelerations[0])
    single = model.replan(
        run.q[0, 10], run.qd[0, 10], 0.3, goals[0], targets=targets[0], reference=one
    )
    np.testing.assert_allclose(single, batch[0], rtol=1e-5, atol=1e-9)
    origin_q = run.q[:, 10] if origin == "state" else now.q
    origin_qd = run.qd[:, 10] if origin == "state" else now.qd
    angles = integrate_segment(origin_q, origin_qd, batch, basis.step)[0]
    # what was executed until the next re-plan, at step 20
    np.testing.assert_allclose(run.reference[:, 10:20], angles[:, :10], atol=1e-9)

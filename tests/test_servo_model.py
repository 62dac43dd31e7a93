"""The servo-corrected reach task model: a kinematic model plus the learnt servo lag."""

from __future__ import annotations

import numpy as np
import pytest

import rtla
from rtla.errors import ConfigurationError
from rtla.rollout.mujoco import MujocoRollout
from rtla.rtm import AmortisedRTM, ServoCorrectedRTM, load_model, save_model
from rtla.sampling import sample_goals

ARM = rtla.arm_from_spec("human")  # its servo lag is large (about 25 mm median)


@pytest.fixture(scope="module")
def trained():
    settings = rtla.ReachSettings()
    simulator = MujocoRollout.for_arm(ARM, settings.basis())
    base = AmortisedRTM(ARM, settings, steps=600).fit(seed=0)
    model = ServoCorrectedRTM(ARM, settings, base=base, rounds=2, samples=1500, steps=1500).fit(
        simulator, seed=1
    )
    return settings, simulator, base, model


def test_the_correction_makes_the_servo_driven_arm_land(trained):
    settings, simulator, base, model = trained
    goals = sample_goals(ARM, 200, np.random.default_rng(4))
    starts = np.broadcast_to(ARM.default_start(), (200, ARM.n_joints))
    simulated = rtla.ReachTask(ARM, goals, starts, settings=settings, rollout=simulator)
    kinematic = rtla.ReachTask(ARM, goals, starts, settings=settings)
    base_thetas, thetas = base.predict(goals, starts), model.predict(goals, starts)
    lagging = simulated.distance(base_thetas)
    corrected = simulated.distance(thetas)
    # the base lands kinematically but not on the servo-driven arm; the corrected one does
    assert np.median(kinematic.distance(base_thetas)) < 0.005
    assert np.median(corrected) < np.median(lagging) / 4
    assert np.mean(corrected < simulated.radius) > np.mean(lagging < simulated.radius) + 0.3
    # the plan it commands is not the kinematic model's: it is what the servos need
    wanted = model.wanted_moves(goals, starts)
    commanded = kinematic.final_configuration(thetas) - starts
    np.testing.assert_allclose(commanded - wanted, model.correction(starts, wanted), atol=1e-9)
    assert np.median(np.abs(commanded - wanted).max(axis=1)) > 0.01  # rad
    assert [record["round"] for record in model.history] == [1, 2]


def test_saved_servo_model_predicts_the_same(trained, tmp_path):
    _, _, _, model = trained
    save_model(model, tmp_path / "model")
    loaded = load_model(tmp_path / "model")
    assert isinstance(loaded, ServoCorrectedRTM) and loaded.base.kind == "amortised"
    goals = sample_goals(ARM, 20, np.random.default_rng(5))
    np.testing.assert_array_equal(loaded.predict(goals), model.predict(goals))


def test_an_unfitted_correction_refuses_to_predict():
    model = ServoCorrectedRTM(ARM, base=None)
    with pytest.raises(ConfigurationError, match="fitted"):
        model.predict(np.array([[0.3, 0.4]]))
    with pytest.raises(ConfigurationError, match="trained base model"):
        model.fit(MujocoRollout.for_arm(ARM, rtla.ReachSettings().basis()))


def test_a_zero_vibration_model_finds_its_mode_and_saves_it(trained, tmp_path):
    settings, simulator, base, _ = trained
    model = ServoCorrectedRTM(
        ARM, settings, base=base, rounds=1, samples=200, steps=50, profile="zero_vibration"
    ).fit(simulator, seed=2)
    from rtla.rollout.controllers import slowest_servo_mode

    assert model.mode == slowest_servo_mode(simulator.model, ARM.default_start())
    goals = sample_goals(ARM, 5, np.random.default_rng(6))
    thetas = model.predict(goals)
    profile = model.closed.zero_vibration_profile(model.mode * model.mode_scale)
    moves = model.closed.final_configuration(thetas, ARM.default_start()) - ARM.default_start()
    np.testing.assert_allclose(thetas, model.closed.thetas_for_moves(moves, profile), atol=1e-9)
    save_model(model, tmp_path / "zv")
    loaded = load_model(tmp_path / "zv")
    assert loaded.profile == "zero_vibration" and loaded.mode == model.mode
    np.testing.assert_array_equal(loaded.predict(goals), thetas)

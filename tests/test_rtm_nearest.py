"""Nearest-neighbour RTM, model files and refinement."""

from __future__ import annotations

import json

import numpy as np
import pytest

import rtla
from rtla.errors import ConfigurationError
from rtla.rollout import SteppedRollout
from rtla.rtm import (
    MODEL_KINDS,
    NearestNeighbourRTM,
    ReachTaskModel,
    load_model,
    refine,
    register_model,
    save_model,
)
from rtla.rtm.io import MODEL_FORMAT_VERSION
from rtla.sampling import sample_goals

ARM = rtla.arm_from_spec("planar:0.5,0.3,0.2")
SETTINGS = rtla.ReachSettings()


def _examples(m=300, seed=0, vary_start=True):
    rng = np.random.default_rng(seed)
    thetas = rng.normal(0.0, 8.0, (m, SETTINGS.n_basis, 3))
    starts = rng.uniform(-1.5, 1.5, (m, 3)) if vary_start else np.zeros((m, 3))
    final_q = SteppedRollout(SETTINGS.basis()).final_configuration(thetas, starts)
    return ARM.forward(final_q), starts, thetas, final_q


def _stepped_final_q(thetas, starts):
    return SteppedRollout(SETTINGS.basis()).final_configuration(thetas, starts)


def test_recall_of_a_stored_example_reaches_its_point():
    points, starts, thetas, _ = _examples(vary_start=False)
    model = NearestNeighbourRTM(ARM).fit(points, starts, thetas)
    predicted = model.predict(points[:50])
    assert predicted.shape == (50, SETTINGS.n_basis, 3)
    assert np.allclose(predicted, thetas[:50])
    reached = ARM.forward(_stepped_final_q(predicted, np.zeros(3)))
    assert np.abs(reached - points[:50]).max() < 1e-9


def test_neighbour_is_the_brute_force_nearest_example():
    points, starts, thetas, _ = _examples(vary_start=False)
    model = NearestNeighbourRTM(ARM).fit(points, starts, thetas)
    queries = np.random.default_rng(3).uniform(-0.7, 0.7, (200, 2))
    nearest = np.argmin(((queries[:, None] - points[None]) ** 2).sum(-1), axis=1)
    assert np.allclose(model.predict(queries), thetas[nearest])


def test_start_correction_ends_in_the_neighbours_final_configuration():
    points, starts, thetas, final_q = _examples()
    model = NearestNeighbourRTM(ARM).fit(points, starts, thetas)
    rng = np.random.default_rng(4)
    index = rng.integers(0, len(points), 40)
    new_starts = rng.uniform(-1.5, 1.5, (40, 3))
    predicted = model.predict(points[index], new_starts)
    q_end = _stepped_final_q(predicted, new_starts)
    assert np.abs(q_end - final_q[index]).max() < 1e-9
    assert np.abs(ARM.forward(q_end) - points[index]).max() < 1e-9


def test_start_correction_is_the_least_acceleration_shift():
    # Among all shifts delta with delta^T h = d the correction minimises delta^T Gram delta.
    points, starts, thetas, _ = _examples(m=1)
    model = NearestNeighbourRTM(ARM).fit(points, starts, thetas)
    new_start = np.array([0.3, -0.2, 0.5])
    correction = model.predict(points[0], new_start) - thetas[0]
    rollout = rtla.ClosedFormRollout(SETTINGS.basis())
    h, gram = rollout.final_vector, rollout.gram
    assert np.allclose(h @ correction, starts[0] - new_start)
    best = np.einsum("bn,bc,cn->", correction, gram, correction)
    rng = np.random.default_rng(0)
    for _ in range(20):
        other = correction + rng.normal(size=correction.shape)
        other -= np.outer(h, h @ other - (starts[0] - new_start)) / (h @ h)
        assert np.allclose(h @ other, starts[0] - new_start)
        assert np.einsum("bn,bc,cn->", other, gram, other) >= best - 1e-9


def test_k_neighbours_average_with_inverse_distance_weights():
    points, starts, thetas, _ = _examples(vary_start=False)
    model = NearestNeighbourRTM(ARM, k=3).fit(points, starts, thetas)
    query = np.array([0.31, -0.42])
    distance = np.linalg.norm(points / ARM.reach - query / ARM.reach, axis=1)
    order = np.argsort(distance)[:3]
    weights = 1.0 / distance[order]
    expected = np.einsum("k,kbn->bn", weights / weights.sum(), thetas[order])
    assert np.allclose(model.predict(query), expected)


def test_save_and_load_round_trip(tmp_path):
    points, starts, thetas, _ = _examples()
    model = NearestNeighbourRTM(ARM, k=2).fit(points, starts, thetas)
    save_model(model, tmp_path, {"training_data": {"n_tasks": 300}, "pibb_settings": {}})
    document = json.loads((tmp_path / "model.json").read_text())
    assert document["format_version"] == MODEL_FORMAT_VERSION
    assert document["kind"] == "nearest" and document["arm"] == ARM.spec
    assert document["reach_settings"] == SETTINGS.to_dict()
    assert document["package_version"] == rtla.__version__
    assert document["training_data"] == {"n_tasks": 300}
    assert "created" in document and document["arrays"]["thetas"]["shape"] == [300, 5, 3]
    with np.load(tmp_path / "model.npz", allow_pickle=False) as data:
        assert set(data.files) == {"points", "starts", "thetas"}
    loaded = load_model(tmp_path)
    assert isinstance(loaded, NearestNeighbourRTM) and loaded.k == 2
    queries = np.random.default_rng(1).uniform(-0.6, 0.6, (30, 2))
    query_starts = np.random.default_rng(2).uniform(-1, 1, (30, 3))
    assert np.array_equal(
        loaded.predict(queries, query_starts), model.predict(queries, query_starts)
    )
    assert loaded.metadata["training_data"]["n_tasks"] == 300


def test_model_files_are_checked(tmp_path):
    model = NearestNeighbourRTM(ARM).fit(*_examples()[:3])
    save_model(model, tmp_path)
    with pytest.raises(ValueError, match="reserved"):
        save_model(model, tmp_path, {"kind": "other"})
    document = json.loads((tmp_path / "model.json").read_text())
    for change, message in [
        ({"format_version": MODEL_FORMAT_VERSION + 1}, "format version"),
        ({"kind": "no-such-model"}, "unknown model kind"),
        ({"format": "something"}, "not an rtla model"),
    ]:
        (tmp_path / "model.json").write_text(json.dumps({**document, **change}))
        with pytest.raises(ConfigurationError, match=message):
            load_model(tmp_path)
    with pytest.raises(ConfigurationError, match="not a model directory"):
        load_model(tmp_path / "missing")


def test_model_refuses_another_arm_settings_or_goal_dimension():
    model = NearestNeighbourRTM(ARM).fit(*_examples()[:3])
    other = rtla.ReachTask(rtla.arm_from_spec("planar:0.5,0.3,0.3"), goal=(0.3, 0.3))
    with pytest.raises(
        ConfigurationError, match=r"arm 'planar:0.5,0.3,0.2', not 'planar:0.5,0.3,0.3'"
    ):
        model.predict_task(other)
    with pytest.raises(ConfigurationError, match="n_basis=5, not n_basis=7"):
        model.predict_task(rtla.ReachTask(ARM, goal=(0.3, 0.3), n_basis=7))
    with pytest.raises(ConfigurationError, match="reach_weight"):
        model.check_compatible(ARM, rtla.ReachSettings(reach_weight=1.0))
    model.check_compatible("planar:0.5,0.3,0.2", rtla.ReachSettings(radius=0.02))  # R_c may differ
    with pytest.raises(ConfigurationError, match="2 value"):
        model.predict([0.1, 0.2, 0.3])
    with pytest.raises(ConfigurationError, match="3 value"):
        model.predict([0.1, 0.2], [0.0, 0.0])
    with pytest.raises(ConfigurationError, match="finite"):
        model.predict([np.nan, 0.2])


def test_registry_needs_a_kind_and_knows_nearest():
    assert MODEL_KINDS["nearest"] is NearestNeighbourRTM
    assert issubclass(NearestNeighbourRTM, ReachTaskModel)

    class Nameless(NearestNeighbourRTM):
        kind = ""

    with pytest.raises(TypeError, match="kind"):
        register_model(Nameless)


def test_refine_is_never_worse_and_improves_on_average():
    points, starts, thetas, _ = _examples(m=400, vary_start=False)
    model = NearestNeighbourRTM(ARM).fit(points, starts, thetas)
    goals = sample_goals(ARM, 60, np.random.default_rng(9))
    task = rtla.ReachTask(ARM, goals, allow_unreachable=True)
    before = task.evaluate(model.predict(goals))
    refined = refine(model, task, updates=15, seed=0)
    assert refined.theta.shape == (60, 5, 3)
    after = task.evaluate(refined.theta)
    assert np.allclose(after["cost"], refined.cost)
    assert np.all(after["cost"] <= before["cost"] + 1e-12)
    assert after["cost"].mean() < 0.5 * before["cost"].mean()
    # The same from the thetas directly.
    again = refine(model.predict(goals), task, updates=15, seed=0)
    assert np.array_equal(again.theta, refined.theta)
    single = refine(model, task.subset(0), updates=5, seed=0)
    assert single.theta.shape == (5, 3) and isinstance(single.final_distance, float)

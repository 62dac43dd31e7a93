"""PI^BB: weights, mean and covariance updates, bounds, batching, state."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from conftest import FAST
from rtla import PIBB, PIBBSettings
from rtla.pibb import cost_weights

UNBOUNDED = {"min_eigenvalue": 0.0, "min_relative_eigenvalue": 0.0, "max_eigenvalue": math.inf}

finite_costs = arrays(
    float,
    st.integers(2, 30),
    elements=st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False),
)


def hand_weights(costs, h):
    costs = list(map(float, costs))
    low, high = min(costs), max(costs)
    span = high - low
    normalised = [(c - low) / span if span > 0 else 0.0 for c in costs]
    raw = [math.exp(-h * c) for c in normalised]
    return np.array(raw) / sum(raw)


@FAST
@given(costs=finite_costs, h=st.floats(0.0, 50.0))
def test_cost_weights_properties(costs, h):
    weights = cost_weights(costs, h)
    assert weights.shape == costs.shape
    assert weights.sum() == pytest.approx(1.0)
    assert np.all(weights > 0)
    order = np.argsort(costs, kind="stable")
    assert np.all(np.diff(weights[order]) <= 1e-15)  # lower cost, no smaller weight
    np.testing.assert_allclose(weights, hand_weights(costs, h), rtol=1e-9)


def test_cost_weights_special_cases():
    np.testing.assert_allclose(cost_weights(np.full(5, 3.0), 10.0), 0.2)
    np.testing.assert_allclose(cost_weights(np.array([1.0, 5.0, 2.0]), 0.0), 1 / 3)
    # costs only matter up to an affine map
    costs = np.array([4.0, 1.0, 9.0, 2.0])
    np.testing.assert_allclose(cost_weights(costs, 7.0), cost_weights(3 * costs + 100, 7.0))
    # rows are independent
    rows = np.array([[1.0, 2.0, 3.0], [5.0, 5.0, 5.0]])
    out = cost_weights(rows, 10.0)
    np.testing.assert_allclose(out[0], hand_weights(rows[0], 10.0))
    np.testing.assert_allclose(out[1], 1 / 3)


def quadratic(samples):
    target = np.arange(samples.shape[-2] * samples.shape[-1]).reshape(samples.shape[-2:]) / 4
    return ((samples - target) ** 2).sum(axis=(-1, -2))


def run(optimiser, updates=4):
    asked = []
    for _ in range(updates):
        samples = optimiser.ask()
        asked.append(samples)
        optimiser.tell(quadratic(samples))
    return asked


@pytest.mark.parametrize("structure", ["diagonal", "per_joint", "full"])
def test_deterministic_for_a_seed(structure):
    a = PIBB(np.zeros((3, 2)), seed=42, structure=structure)
    b = PIBB(np.zeros((3, 2)), seed=42, structure=structure)
    for x, y in zip(run(a), run(b), strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.covariance, b.covariance)
    c = PIBB(np.zeros((3, 2)), seed=43, structure=structure)
    assert not np.array_equal(run(c)[0], run(PIBB(np.zeros((3, 2)), seed=42))[0])


def test_include_mean_puts_the_mean_first():
    mean = np.random.default_rng(0).normal(size=(4, 3))
    optimiser = PIBB(mean, seed=1, rollouts=6)
    samples = optimiser.ask()
    assert samples.shape == (6, 4, 3)
    np.testing.assert_array_equal(samples[0], mean)
    assert not np.any(np.all(samples[1:] == mean, axis=(-1, -2)))
    without = PIBB(mean, seed=1, rollouts=6, include_mean=False).ask()
    assert not np.any(np.all(without == mean, axis=(-1, -2)))


@pytest.mark.parametrize("structure", ["diagonal", "per_joint", "full"])
def test_mean_and_covariance_updates_by_hand(structure):
    b, n, k, h = 2, 3, 5, 4.0
    mean = np.random.default_rng(2).normal(size=(b, n))
    optimiser = PIBB(
        mean, seed=3, rollouts=k, eliteness=h, structure=structure, include_mean=False, **UNBOUNDED
    )
    samples = optimiser.ask()
    costs = np.array([3.0, 1.0, 4.0, 1.5, 9.0])
    optimiser.tell(costs)
    weights = hand_weights(costs, h)
    expected_mean = sum(weights[i] * samples[i] for i in range(k))
    np.testing.assert_allclose(optimiser.mean, expected_mean, rtol=1e-12)
    offsets = samples - mean  # around the PREVIOUS mean
    cov = optimiser.covariance[0]
    if structure == "diagonal":
        expected = sum(weights[i] * offsets[i].T ** 2 for i in range(k))  # (N, B)
        np.testing.assert_allclose(cov, expected, rtol=1e-10)
    elif structure == "per_joint":
        for j in range(n):
            expected = sum(
                weights[i] * np.outer(offsets[i, :, j], offsets[i, :, j]) for i in range(k)
            )
            np.testing.assert_allclose(cov[j], expected, rtol=1e-8, atol=1e-14)
    else:
        vectors = offsets.transpose(0, 2, 1).reshape(k, n * b)  # joint-major order
        expected = sum(weights[i] * np.outer(vectors[i], vectors[i]) for i in range(k))
        np.testing.assert_allclose(cov[0], expected, rtol=1e-8, atol=1e-14)
    assert optimiser.updates_done.tolist() == [1]


@pytest.mark.parametrize("structure", ["diagonal", "per_joint", "full"])
def test_decay_multiplies_and_fixed_keeps(structure):
    decayed = PIBB(
        np.zeros((2, 2)),
        seed=0,
        structure=structure,
        covariance="decay",
        decay=0.5,
        initial_covariance=0.8,
        **UNBOUNDED,
    )
    fixed = PIBB(
        np.zeros((2, 2)),
        seed=0,
        structure=structure,
        covariance="fixed",
        initial_covariance=0.8,
        **UNBOUNDED,
    )
    before_decay, before_fixed = decayed.covariance.copy(), fixed.covariance.copy()
    run(decayed, 3)
    run(fixed, 3)
    np.testing.assert_allclose(decayed.covariance, before_decay * 0.5**3, rtol=1e-12)
    np.testing.assert_allclose(fixed.covariance, before_fixed, rtol=1e-12)
    np.testing.assert_allclose(decayed.exploration(), np.full(2, 0.8 * 0.125), rtol=1e-12)


def random_blocks(rng, count, size, spread):
    vectors = np.linalg.qr(rng.normal(size=(count, size, size)))[0]
    values = 10.0 ** rng.uniform(-spread, spread, size=(count, size))
    return (vectors * values[:, None, :]) @ vectors.swapaxes(-1, -2)


def expected_bounded(block, floor, relative, ceiling):
    values, vectors = np.linalg.eigh(block)
    top = min(values.max(), ceiling)
    low = max(floor, relative * top)
    return (vectors * np.clip(values, low, ceiling)) @ vectors.T


@pytest.mark.parametrize("structure", ["diagonal", "per_joint", "full"])
@pytest.mark.parametrize(
    ("floor", "relative", "ceiling"), [(0.05, 0.05, 10.0), (0.0, 0.2, 3.0), (1.0, 0.0, 1e9)]
)
def test_eigenvalue_bounds(structure, floor, relative, ceiling):
    rng = np.random.default_rng(4)
    b, n = 3, 2
    bounds = {
        "min_eigenvalue": floor,
        "min_relative_eigenvalue": relative,
        "max_eigenvalue": ceiling,
    }
    if structure == "diagonal":
        initial = 10.0 ** rng.uniform(-3, 2, size=(1, n, b))
    elif structure == "per_joint":
        initial = random_blocks(rng, n, b, 3)[None]
    else:
        initial = random_blocks(rng, 1, n * b, 3)[None]
    optimiser = PIBB(np.zeros((b, n)), seed=0, structure=structure, covariance=initial, **bounds)
    cov = optimiser.covariance[0]
    if structure == "diagonal":
        top = np.minimum(initial[0].max(axis=-1, keepdims=True), ceiling)
        expected = np.clip(initial[0], np.maximum(floor, relative * top), ceiling)
        np.testing.assert_allclose(cov, expected)
    else:
        for block, original in zip(cov, initial[0], strict=True):
            np.testing.assert_allclose(
                block, expected_bounded(original, floor, relative, ceiling), rtol=1e-9, atol=1e-12
            )
    # after updates the bounds still hold
    run(optimiser, 3)
    for block in optimiser.covariance[0]:
        values = block if structure == "diagonal" else np.linalg.eigvalsh(block)
        top = values.max()
        assert top <= ceiling * (1 + 1e-9)
        assert values.min() >= max(floor, relative * top) * (1 - 1e-9)


@pytest.mark.parametrize("structure", ["diagonal", "per_joint", "full"])
def test_exploration_is_the_largest_eigenvalue_of_each_joint_block(structure):
    b, n, g = 3, 4, 2
    optimiser = PIBB(np.zeros((g, b, n)), seed=5, structure=structure, rollouts=8)
    run(optimiser, 3)
    exploration = optimiser.exploration()
    assert exploration.shape == (g, n)
    cov = optimiser.covariance
    for task in range(g):
        for joint in range(n):
            if structure == "diagonal":
                expected = cov[task, joint].max()
            elif structure == "per_joint":
                expected = np.linalg.eigvalsh(cov[task, joint]).max()
            else:
                block = cov[task, 0][joint * b : (joint + 1) * b, joint * b : (joint + 1) * b]
                expected = np.linalg.eigvalsh(block).max()
            assert exploration[task, joint] == pytest.approx(expected, rel=1e-10)
    single = PIBB(np.zeros((b, n)), seed=5)
    np.testing.assert_allclose(single.exploration(), np.full(n, PIBBSettings().initial_covariance))


def test_batched_updates_are_independent_per_task():
    g, k = 3, 6
    mean = np.random.default_rng(6).normal(size=(g, 2, 2))
    optimiser = PIBB(mean, seed=7, rollouts=k, **UNBOUNDED)
    samples = optimiser.ask()
    assert samples.shape == (g, k, 2, 2)
    costs = np.random.default_rng(8).uniform(size=(g, k))
    optimiser.tell(costs)
    for task in range(g):
        weights = hand_weights(costs[task], PIBBSettings().eliteness)
        np.testing.assert_allclose(
            optimiser.mean[task], np.einsum("k,kbn->bn", weights, samples[task]), rtol=1e-12
        )


def test_tell_keep_leaves_masked_tasks_untouched():
    optimiser = PIBB(np.zeros((3, 2, 2)), seed=9, rollouts=5)
    run(optimiser, 1)
    mean, cov = optimiser.mean.copy(), optimiser.covariance.copy()
    samples = optimiser.ask()
    optimiser.tell(quadratic(samples), keep=np.array([True, False, True]))
    np.testing.assert_array_equal(optimiser.mean[1], mean[1])
    np.testing.assert_array_equal(optimiser.covariance[1], cov[1])
    assert not np.array_equal(optimiser.mean[0], mean[0])
    assert not np.array_equal(optimiser.mean[2], mean[2])
    assert optimiser.updates_done.tolist() == [2, 1, 2]


def test_stop_excludes_tasks_from_ask():
    optimiser = PIBB(np.zeros((4, 2, 3)), seed=10, rollouts=5)
    optimiser.stop(np.array([False, True, False, True]))
    samples = optimiser.ask()
    assert samples.shape == (2, 5, 2, 3)
    stopped_mean = optimiser.mean[[1, 3]].copy()
    optimiser.tell(quadratic(samples))
    np.testing.assert_array_equal(optimiser.mean[[1, 3]], stopped_mean)
    assert optimiser.updates_done.tolist() == [1, 0, 1, 0]
    optimiser.stop([0, 2])  # indices work too
    assert optimiser.ask().shape == (0, 5, 2, 3)


@pytest.mark.parametrize("structure", ["diagonal", "per_joint", "full"])
def test_state_round_trip_resumes_identically(structure):
    original = PIBB(np.zeros((2, 3, 2)), seed=11, structure=structure, rollouts=7)
    run(original, 3)
    original.stop(np.array([False, True]))
    resumed = PIBB.from_state(original.state())
    for x, y in zip(run(original, 4), run(resumed, 4), strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(original.mean, resumed.mean)
    np.testing.assert_array_equal(original.covariance, resumed.covariance)
    np.testing.assert_array_equal(original.updates_done, resumed.updates_done)
    np.testing.assert_array_equal(original.active, resumed.active)


def test_tell_needs_ask_and_finite_costs():
    optimiser = PIBB(np.zeros((2, 2)), seed=0)
    with pytest.raises(RuntimeError):
        optimiser.tell(np.zeros(20))
    optimiser.ask()
    costs = np.zeros(20)
    costs[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        optimiser.tell(costs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rollouts": 1}, "rollouts"),
        ({"rollouts": 0}, "rollouts"),
        ({"eliteness": -1.0}, "eliteness"),
        ({"covariance": "shrink"}, "covariance"),
        ({"structure": "banded"}, "structure"),
        ({"decay": 0.0}, "decay"),
        ({"decay": 1.5}, "decay"),
        ({"initial_covariance": 0.0}, "initial_covariance"),
        ({"min_eigenvalue": -1.0}, "min_eigenvalue"),
        ({"min_relative_eigenvalue": 1.5}, "min_relative_eigenvalue"),
        ({"max_eigenvalue": 0.01}, "max_eigenvalue"),
        ({"updates": -1}, "updates"),
        ({"plateau_updates": -2}, "plateau_updates"),
        ({"rollout": 5, "elitenes": 2}, "elitenes, rollout"),
    ],
)
def test_bad_settings_raise_value_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PIBBSettings.from_kwargs(**kwargs)
    with pytest.raises(ValueError, match=match):
        PIBB(np.zeros((2, 2)), **kwargs)


def test_bad_mean_shape_and_mixed_settings():
    with pytest.raises(ValueError, match="mean"):
        PIBB(np.zeros(3))
    with pytest.raises(ValueError, match="not both"):
        PIBB(np.zeros((2, 2)), settings=PIBBSettings(), rollouts=5)


@pytest.mark.parametrize("shape", [(1, 3), (4, 1, 3), (2, 5, 1)])
def test_the_callers_initial_mean_is_never_modified(shape):
    mean = np.random.default_rng(11).normal(size=shape)
    original = mean.copy()
    optimiser = PIBB(mean, seed=0, rollouts=6)
    for _ in range(3):
        samples = optimiser.ask()
        optimiser.tell((samples**2).sum(axis=(-1, -2)))
    np.testing.assert_array_equal(mean, original)
    assert not np.array_equal(optimiser.mean, original)


def test_presets_change_only_their_fields():
    """``PIBBSettings.preset``: "default" is the class defaults; "fast" changes exactly
    the fields of PRESETS["fast"]; keywords override a preset; an unknown name raises."""
    from dataclasses import asdict

    from rtla.pibb_settings import PRESETS

    assert PIBBSettings.preset() == PIBBSettings()
    fast, default = asdict(PIBBSettings.preset("fast")), asdict(PIBBSettings())
    changed = {key for key in default if fast[key] != default[key]}
    assert changed == set(PRESETS["fast"])
    assert fast["updates"] * fast["rollouts"] == default["updates"] * default["rollouts"]
    assert PIBBSettings.preset("fast", rollouts=6).rollouts == 6
    with pytest.raises(ValueError, match="preset"):
        PIBBSettings.preset("quick")

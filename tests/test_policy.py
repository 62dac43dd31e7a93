"""The RBF basis of eq. 5 and the acceleration policy of eq. 4."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import FAST, loop_basis
from rtla import RBFBasis


@FAST
@given(
    n_basis=st.integers(1, 9),
    duration=st.floats(0.05, 3.0),
    steps=st.integers(1, 80),
    width=st.one_of(st.none(), st.floats(0.01, 2.0)),
)
def test_matrix_matches_eq5_by_hand(n_basis, duration, steps, width):
    basis = RBFBasis(n_basis, duration, duration / steps, width)
    times, expected, step = loop_basis(n_basis, duration, duration / steps, width)
    assert basis.matrix.shape == (steps + 1, n_basis)
    np.testing.assert_allclose(basis.times, times, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(basis.matrix, expected, rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(basis.matrix.sum(axis=1), 1.0, rtol=1e-12)
    assert basis.step == pytest.approx(step)


def test_rows_sum_to_one_everywhere_even_far_from_the_centres():
    basis = RBFBasis(5, 0.5, 0.02)
    t = np.array([-50.0, -1.0, 0.0, 0.13, 0.5, 3.0, 1e3])
    g = basis.activations(t)
    assert g.shape == (7, 5)
    assert np.all(np.isfinite(g))
    np.testing.assert_allclose(g.sum(axis=-1), 1.0)
    # far left only the first kernel remains, far right only the last
    np.testing.assert_allclose(g[0], [1, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(g[-1], [0, 0, 0, 0, 1], atol=1e-12)


def test_activations_batch_over_leading_axes():
    basis = RBFBasis(4, 1.0, 0.1)
    t = np.linspace(0, 1, 12).reshape(3, 4)
    g = basis.activations(t)
    assert g.shape == (3, 4, 4)
    np.testing.assert_allclose(g[2, 1], basis.activations(t[2, 1]))


def test_centres_and_default_width():
    basis = RBFBasis(5, 0.5, 0.02)
    np.testing.assert_allclose(basis.centers, [0.0, 0.125, 0.25, 0.375, 0.5])
    spacing = 0.125
    # neighbours cross at half height: psi(c_b + spacing / 2) = 1/2
    assert math.exp(-((spacing / 2) ** 2) / basis.kernel_width**2) == pytest.approx(0.5)
    assert RBFBasis(3, 1.0, 0.1, width=0.7).kernel_width == 0.7


def test_single_basis_function_is_constant_one():
    basis = RBFBasis(1, 2.0, 0.1)
    np.testing.assert_allclose(basis.centers, [1.0])
    assert basis.kernel_width == pytest.approx(1.0)
    np.testing.assert_allclose(basis.matrix, 1.0)
    theta = np.array([[3.0, -2.0]])
    np.testing.assert_allclose(basis.accelerations(theta), np.tile([3.0, -2.0], (21, 1)))


def test_accelerations_are_theta_transposed_g():
    basis = RBFBasis(5, 0.5, 0.02)
    theta = np.random.default_rng(1).normal(size=(7, 5, 3))
    qdd = basis.accelerations(theta)
    assert qdd.shape == (7, 26, 3)
    for k, t in enumerate(basis.times):
        np.testing.assert_allclose(qdd[4, k], theta[4].T @ basis.activations(t), atol=1e-12)


@pytest.mark.parametrize(
    ("duration", "dt", "steps"),
    [(0.5, 0.02, 25), (0.5, 0.03, 17), (0.5, 0.5, 1), (0.5, 0.4, 1), (1.0, 0.3, 3), (1.0, 0.26, 4)],
)
def test_dt_is_rounded_so_the_grid_ends_at_t(duration, dt, steps):
    basis = RBFBasis(3, duration, dt)
    assert basis.n_steps == steps
    assert basis.step == pytest.approx(duration / steps)
    assert basis.times[-1] == pytest.approx(duration)
    np.testing.assert_allclose(np.diff(basis.times), basis.step)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_basis": 0}, "n_basis"),
        ({"n_basis": -3}, "n_basis"),
        ({"n_basis": 2.5}, "n_basis"),
        ({"duration": 0.0}, "duration"),
        ({"duration": -1.0}, "duration"),
        ({"duration": float("nan")}, "duration"),
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.01}, "dt"),
        ({"dt": 0.6}, "dt"),  # dt > T = 0.5
        ({"width": 0.0}, "width"),
        ({"width": -1.0}, "width"),
    ],
)
def test_bad_basis_settings_raise_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        RBFBasis(**kwargs)


def test_dt_equal_to_t_is_allowed():
    assert RBFBasis(2, 0.5, 0.5).n_steps == 1

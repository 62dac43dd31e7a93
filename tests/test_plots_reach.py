"""rtla.plots.reach: stick figures sit where hand-computed joints are; files are written."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.figure import Figure

import rtla
from rtla.plots.reach import FIGURE_FILES, draw_arm, draw_postures, save_reach_figures


def test_draw_arm_puts_the_joints_where_planar_geometry_says():
    arm = rtla.PlanarArm([0.5, 0.3, 0.2])
    q = np.array([math.pi / 2, -math.pi / 2, math.pi / 2])
    ax = Figure().subplots()
    links = draw_arm(ax, arm, q)[0]
    # Up 0.5, right 0.3, up 0.2 (relative angles +90, -90, +90 degrees).
    expected = np.array([[0.0, 0.0], [0.0, 0.5], [0.3, 0.5], [0.3, 0.7]])
    np.testing.assert_allclose(np.column_stack(links.get_data()), expected, atol=1e-12)


def test_draw_postures_draws_first_and_last_configuration():
    arm = rtla.PlanarArm([1.0, 1.0])
    q = np.linspace([0.0, 0.0], [math.pi, 0.0], 11)  # swing the straight arm to -x
    ax = Figure().subplots()
    draw_postures(ax, arm, q, n_postures=4)
    tips = [line.get_xydata()[-1] for line in ax.lines if len(line.get_xydata()) == 3]
    assert len(tips) == 4
    np.testing.assert_allclose(tips[0], [2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(tips[-1], [-2.0, 0.0], atol=1e-12)


def test_save_reach_figures_writes_pngs(tmp_path):
    task = rtla.ReachTask(rtla.arm_from_spec("planar:0.6,0.4"), goal=(0.2, 0.7))
    result = rtla.solve(task, seed=0, updates=10)
    written = save_reach_figures(tmp_path / "figs", task, result)
    assert set(written) == set(FIGURE_FILES)
    for path in written.values():
        assert path.read_bytes()[:4] == b"\x89PNG"


def test_save_reach_figures_rejects_a_batch(tmp_path):
    task = rtla.ReachTask(rtla.arm_from_spec("planar:0.6,0.4"), goal=[(0.2, 0.7), (0.5, 0.1)])
    result = rtla.solve(task, seed=0, updates=2)
    with pytest.raises(ValueError, match="one task"):
        save_reach_figures(tmp_path, task, result)

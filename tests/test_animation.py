"""reach.gif: the motion of a reach animated (rtla reach --out, rtla predict --out)."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from PIL import Image

from conftest import run_rtla
from rtla import ReachTask, arm_from_spec
from rtla.plots.animation import HOLD_MS, reach_animation_frames, save_reach_animation
from rtla.plots.draw import posture_index

ARM = "planar:0.5,0.3,0.2"


def gif_frames(path) -> list[np.ndarray]:
    with Image.open(path) as image:
        frames = []
        for index in range(image.n_frames):
            image.seek(index)
            frames.append(np.asarray(image.convert("RGB"), dtype=int))
    return frames


def test_reach_out_writes_a_small_looping_gif(tmp_path):
    process = run_rtla(
        "reach", "--arm", ARM, "--goal", "-0.3", "-0.4", "--updates", "20", "--out",
        str(tmp_path),
    )  # fmt: skip
    assert process.returncode == 0, process.stderr
    path = tmp_path / "reach.gif"
    assert path.read_bytes()[:6] == b"GIF89a"
    assert path.stat().st_size < 2_000_000
    with Image.open(path) as image:
        assert image.info.get("loop") == 0
    frames = gif_frames(path)
    # 26 samples (0.5 s at 50 Hz): every sample drawn, then the final posture held
    assert len(frames) == len(posture_index(26, 36))
    assert np.abs(frames[0] - frames[-1]).sum() > 0  # the arm moved
    with Image.open(path) as image:
        durations = []
        for index in range(image.n_frames):
            image.seek(index)
            durations.append(image.info["duration"])
    assert durations[-1] == durations[0] + HOLD_MS


def test_frames_follow_the_motion():
    """A motion that stands still draws the same arm in every frame; one that moves
    changes the picture from frame to frame (only the arm and its trail move)."""
    arm = arm_from_spec(ARM)
    t = np.linspace(0.0, 0.5, 11)
    still = np.zeros((11, 3))
    moving = np.linspace([0.0, 0.0, 0.0], [1.0, 0.5, -0.5], 11)
    goal = np.array([0.5, 0.5])
    frames_still = reach_animation_frames(arm, still, t, goal, 0.01, n_frames=11)
    frames_moving = reach_animation_frames(arm, moving, t, goal, 0.01, n_frames=11)
    assert len(frames_still) == len(frames_moving) == 11
    # the heading (time, distance) changes; below it, a still arm draws identical pixels
    body = slice(60, None)
    still_arrays = [np.asarray(f, dtype=int)[body] for f in frames_still]
    moving_arrays = [np.asarray(f, dtype=int)[body] for f in frames_moving]
    assert all(np.array_equal(still_arrays[0], a) for a in still_arrays[1:])
    assert all(np.abs(a - b).sum() > 0 for a, b in itertools.pairwise(moving_arrays))


def test_spatial_arm_animates_in_3d(tmp_path):
    pytest.importorskip("example_robot_data")
    arm = arm_from_spec("panda")
    task = ReachTask(arm, goal=(0.5, 0.2, 0.4))
    theta = np.random.default_rng(0).normal(scale=2.0, size=task.theta_shape)
    path = save_reach_animation(tmp_path / "reach.gif", task, theta)
    assert path.stat().st_size < 2_000_000
    frames = gif_frames(path)
    assert np.abs(frames[0] - frames[-1]).sum() > 0


def test_predict_out_writes_reach_gif(tmp_path):
    model = tmp_path / "model"
    process = run_rtla(
        "babble", "--arm", ARM, "--goals", "10", "--chunk-size", "10", "--updates", "5",
        "--model", "nearest", "--backend", "serial", "--no-plots", "--out", str(model),
    )  # fmt: skip
    assert process.returncode == 0, process.stderr
    out = tmp_path / "predicted"
    process = run_rtla("predict", str(model), "--goal", "0.4", "0.5", "--out", str(out), "--json")
    assert process.returncode == 0, process.stderr
    payload = json.loads(process.stdout)
    gif = out / "reach.gif"
    assert payload["predictions"][0]["animation_gif"] == str(gif)
    assert gif.read_bytes()[:6] == b"GIF89a" and gif.stat().st_size < 2_000_000

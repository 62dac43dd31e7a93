"""``rtla evaluate / predict --replan-every`` end to end, and bad values -> exit 2."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

import rtla
from rtla.cli import main
from rtla.rollout.closed_loop import closed_loop_reaches
from rtla.rollout.mujoco import MujocoRollout
from rtla.rtm import load_model

MODEL = Path(__file__).parent / "data" / "servo_corrected_v1" / "planar_3dof"
LENGTHS = np.array([0.5, 0.3, 0.2])


def _fk(q):
    a = np.cumsum(np.asarray(q, float), -1)
    return np.stack([(LENGTHS * np.cos(a)).sum(-1), (LENGTHS * np.sin(a)).sum(-1)], -1)


def _run(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def test_evaluate_reports_the_closed_loop_and_keeps_every_field(tmp_path):
    code, stdout, err = _run(
        "evaluate", MODEL, "--n", 8, "--no-scratch", "--simulator", "mujoco",
        "--perturb", 3, "--replan-every", 0.1, "--no-plots", "--out", tmp_path, "--json",
    )  # fmt: skip
    assert code == 0, err
    judged = json.loads(stdout)
    for key in ("one_shot", "n_goals", "convergence_radius_m", "query_time_per_goal_s"):
        assert key in judged
    closed = judged["closed_loop"]
    assert closed["replans"] == 4 and closed["replan_every_s"] == 0.1
    for key in ("success_rate", "median_distance_m", "p95_distance_m", "time_per_goal_s"):
        assert closed[key] >= 0.0
    assert closed["single_replan_time_s"] > 0 and closed["replan_time_per_goal_s"] > 0
    rows = np.genfromtxt(tmp_path / "evaluation_goals.csv", delimiter=",", names=True)
    assert abs(np.median(rows["distance_closed_loop_m"]) - closed["median_distance_m"]) < 1e-12
    # the same goals and arms through the library
    model = load_model(MODEL)
    goals = np.column_stack([rows["x"], rows["y"]])
    starts = np.column_stack([rows["q1"], rows["q2"], rows["q3"]])
    rollout = MujocoRollout.for_arm(model.arm, model.settings.basis(), perturbation=3)
    run = closed_loop_reaches(model, rollout, goals, starts, 0.1)
    distance = np.linalg.norm(_fk(run.final_configuration) - goals, axis=-1)
    np.testing.assert_allclose(rows["distance_closed_loop_m"], distance, atol=1e-12)


def test_predict_executes_in_closed_loop_and_writes_the_trajectory(tmp_path):
    code, stdout, err = _run(
        "predict", MODEL, "--goal", 0.4, 0.5, "--simulator", "mujoco", "--perturb", 1,
        "--replan-every", 0.2, "--out", tmp_path, "--json",
    )  # fmt: skip
    assert code == 0, err
    payload = json.loads(stdout)
    assert payload["replan_every_s"] == 0.2
    prediction = payload["predictions"][0]
    closed = prediction["closed_loop"]
    np.testing.assert_allclose(closed["final_position"], _fk(closed["final_q"]), atol=1e-12)
    distance = np.linalg.norm(_fk(closed["final_q"]) - np.array([0.4, 0.5]))
    assert abs(closed["final_distance_m"] - distance) < 1e-12
    table = np.genfromtxt(closed["trajectory_csv"], delimiter=",", names=True)
    np.testing.assert_allclose(
        [table["q1"][-1], table["q2"][-1], table["q3"][-1]], closed["final_q"]
    )
    np.testing.assert_allclose(table["t"][-1], rtla.ReachSettings().duration)
    # the open-loop record is still there, unchanged in meaning
    assert "final_distance_m" in prediction and "theta" in prediction


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["evaluate", "{m}", "--n", "3", "--replan-every", "0.1"], "needs --simulator mujoco"),
        (["evaluate", "{m}", "--n", "3", "--simulator", "mujoco", "--replan-every", "0.03"],
         "multiple of the policy's step"),
        (["evaluate", "{m}", "--n", "3", "--simulator", "mujoco", "--replan-every", "-1"],
         "positive"),
        (["predict", "{m}", "--goal", "0.4", "0.5", "--simulator", "mujoco",
          "--replan-every", "0.5"], "leaves no re-plan"),
        (["predict", "{m}", "--goal", "0.4", "0.5", "--simulator", "mujoco",
          "--controller", "computed-torque", "--replan-every", "0.1"], "servo controller"),
    ],
)  # fmt: skip
def test_bad_replan_intervals_exit_2_with_one_line(args, message):
    code, stdout, err = _run(*[a.format(m=MODEL) for a in args])
    assert code == 2 and stdout == ""
    assert "Traceback" not in err and message in err
    assert len(err.strip().splitlines()) == 1

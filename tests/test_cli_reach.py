"""End-to-end tests of ``rtla reach``: the real command in a subprocess.

The results are checked against computations written here from the specification
(planar forward kinematics, eq. 4-5 basis functions, semi-implicit Euler, eq. 1-3
cost), not against rtla's own code.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import run_rtla

ARM = "planar:0.5,0.3,0.2"
LENGTHS = np.array([0.5, 0.3, 0.2])
GOAL = (0.4, 0.5)


def planar_fk(q: np.ndarray, lengths: np.ndarray = LENGTHS) -> np.ndarray:
    """End-effector of a planar arm with relative joint angles, written from scratch."""
    x = y = angle = 0.0
    for qn, length in zip(q, lengths, strict=True):
        angle += qn
        x += length * math.cos(angle)
        y += length * math.sin(angle)
    return np.array([x, y])


def reference_rollout(theta: np.ndarray, start: np.ndarray, duration=0.5, dt=0.02):
    """Eq. 4-5 with half-height crossing widths, integrated by semi-implicit Euler."""
    n_basis = theta.shape[0]
    steps = round(duration / dt)
    step = duration / steps
    centers = np.linspace(0.0, duration, n_basis)
    width = (duration / (n_basis - 1)) / (2.0 * math.sqrt(math.log(2.0)))
    q = np.array(start, dtype=float)
    qd = np.zeros_like(q)
    accelerations = []
    for k in range(1, steps + 1):
        t = k * step
        psi = np.array([math.exp(-((t - c) ** 2) / width**2) for c in centers])
        qdd = (psi / psi.sum()) @ theta
        qd = qd + step * qdd
        q = q + step * qd
        accelerations.append(qdd)
    return q, np.array(accelerations), step


def reference_cost(theta, start, goal, lengths=LENGTHS, k_reach=1e4, k_acc=1e-5):
    """Eq. 1-3: k_T d^2 + max|q(T)| + sum over applied steps of r_t dt."""
    q_final, qdd, step = reference_rollout(theta, start)
    n = len(lengths)
    weights = np.arange(n, 0, -1, dtype=float)
    distance2 = float(np.sum((planar_fk(q_final, lengths) - np.asarray(goal)) ** 2))
    acceleration = k_acc * step * float(np.sum(qdd**2 @ weights) / weights.sum())
    return k_reach * distance2 + float(np.max(np.abs(q_final))) + acceleration


def one_json_object(stdout: str) -> dict:
    lines = [line for line in stdout.splitlines() if line.strip()]
    assert len(lines) == 1, f"stdout must be one JSON line, got {stdout!r}"
    payload = json.loads(lines[0])
    assert isinstance(payload, dict)
    return payload


@pytest.fixture(scope="module")
def reach_json() -> dict:
    process = run_rtla("reach", "--arm", ARM, "--goal", *map(str, GOAL), "--seed", "3", "--json")
    assert process.returncode == 0, process.stderr
    return one_json_object(process.stdout)


def test_json_has_the_contract_fields(reach_json):
    for key in (
        "final_distance_m",
        "success",
        "updates",
        "cost",
        "theta",
        "final_q",
        "convergence_radius_m",
        "wall_time_s",
    ):
        assert key in reach_json, key
    assert isinstance(reach_json["success"], bool)
    assert isinstance(reach_json["updates"], int)
    assert reach_json["wall_time_s"] > 0


def test_json_distance_matches_independent_forward_kinematics(reach_json):
    final_q = np.array(reach_json["final_q"])
    assert final_q.shape == (3,)
    distance = float(np.linalg.norm(planar_fk(final_q) - np.array(GOAL)))
    assert reach_json["final_distance_m"] == pytest.approx(distance, abs=1e-9)
    assert reach_json["convergence_radius_m"] == pytest.approx(0.01)  # 1 % of 1 m
    assert reach_json["success"] == (distance < reach_json["convergence_radius_m"])
    # The defaults solve this easy goal (the published prototype: ~20 updates).
    assert reach_json["success"]


def test_json_theta_determines_final_q_and_cost(reach_json):
    theta = np.array(reach_json["theta"])
    assert theta.shape == (5, 3)  # (B, N) with the default B = 5
    final_q, _, _ = reference_rollout(theta, np.zeros(3))
    np.testing.assert_allclose(final_q, reach_json["final_q"], rtol=1e-9, atol=1e-12)
    assert reach_json["cost"] == pytest.approx(reference_cost(theta, np.zeros(3), GOAL), rel=1e-9)


def test_basis_option_sets_theta_shape():
    process = run_rtla(
        "reach", "--arm", "planar:0.6,0.4", "--goal", "0.3", "0.6", "--basis", "3",
        "--updates", "5", "--json",
    )  # fmt: skip
    assert process.returncode == 0, process.stderr
    assert np.array(one_json_object(process.stdout)["theta"]).shape == (3, 2)


def test_same_seed_same_result(reach_json):
    again = run_rtla("reach", "--arm", ARM, "--goal", *map(str, GOAL), "--seed", "3", "--json")
    assert one_json_object(again.stdout)["theta"] == reach_json["theta"]


def test_start_option_and_stop_on_success():
    start = np.array([0.4, -0.3, 0.2])
    process = run_rtla(
        "reach", "--arm", ARM, "--goal", "-0.3", "-0.5", "--start", *map(str, start),
        "--stop-on-success", "--json",
    )  # fmt: skip
    assert process.returncode == 0, process.stderr
    payload = one_json_object(process.stdout)
    assert payload["start"] == pytest.approx(start.tolist())
    final_q, _, _ = reference_rollout(np.array(payload["theta"]), start)
    np.testing.assert_allclose(final_q, payload["final_q"], rtol=1e-9, atol=1e-12)
    assert payload["success"]
    assert payload["updates"] < 100  # stopped as soon as the mean was within R_c


def read_table(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    return rows[0], np.array(rows[1:], dtype=float)


def test_out_writes_results_trajectory_and_figures(tmp_path):
    out = tmp_path / "reach"
    process = run_rtla(
        "reach", "--arm", ARM, "--goal", *map(str, GOAL), "--start", "0.1", "0", "-0.1",
        "--seed", "1", "--out", str(out), "--json",
    )  # fmt: skip
    assert process.returncode == 0, process.stderr
    payload = one_json_object(process.stdout)
    assert json.loads((out / "result.json").read_text())["final_q"] == payload["final_q"]

    header, table = read_table(out / "trajectory.csv")
    assert header == ["t", "q1", "q2", "q3", "qd1", "qd2", "qd3", "qdd1", "qdd2", "qdd3"]
    assert table.shape == (26, 10)  # t_0..t_M with M = T / dt = 25
    t, q, qd, qdd = table[:, 0], table[:, 1:4], table[:, 4:7], table[:, 7:10]
    np.testing.assert_allclose(t, np.linspace(0.0, 0.5, 26), atol=1e-12)
    np.testing.assert_allclose(q[0], [0.1, 0.0, -0.1], atol=1e-12)
    np.testing.assert_allclose(qd[0], 0.0, atol=1e-12)  # starts at rest
    np.testing.assert_allclose(q[-1], payload["final_q"], rtol=1e-9, atol=1e-12)
    # Semi-implicit Euler on the table: qd_k = qd_{k-1} + dt qdd_k, q_k = q_{k-1} + dt qd_k.
    np.testing.assert_allclose(np.diff(qd, axis=0), 0.02 * qdd[1:], atol=1e-9)
    np.testing.assert_allclose(np.diff(q, axis=0), 0.02 * qd[1:], atol=1e-9)

    header, theta = read_table(out / "theta.csv")
    assert header == ["joint1", "joint2", "joint3"]
    np.testing.assert_allclose(theta, payload["theta"], rtol=1e-12)
    header, history = read_table(out / "history.csv")
    assert header[:4] == ["update", "cost", "distance_m", "rollouts"]
    assert history.shape == (payload["updates"] + 1, 4 + 3)
    assert history[-1, 2] == pytest.approx(payload["final_distance_m"], rel=1e-9)

    for name in ("learning_curve", "arm_motion", "exploration", "joint_trajectories"):
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert png.stat().st_size > 10_000, name


def test_no_plots_skips_figures(tmp_path):
    process = run_rtla(
        "reach", "--arm", ARM, "--goal", "0.4", "0.5", "--updates", "3", "--out", str(tmp_path),
        "--no-plots",
    )  # fmt: skip
    assert process.returncode == 0, process.stderr
    assert (tmp_path / "trajectory.csv").is_file()
    assert not list(tmp_path.glob("*.png"))


def test_allow_unreachable_optimises_anyway():
    # The goal is 0.2 m beyond the stretched arm: no posture gets closer than 0.2 m.
    process = run_rtla(
        "reach", "--arm", ARM, "--goal", "1.2", "0", "--allow-unreachable", "--updates", "30",
        "--json",
    )  # fmt: skip
    assert process.returncode == 0, process.stderr
    payload = one_json_object(process.stdout)
    assert payload["success"] is False
    assert payload["final_distance_m"] >= 0.2 - 1e-12
    assert payload["final_distance_m"] < 0.21


BAD_INPUT = {
    "nan goal": (["--goal", "nan", "0.5"], "finite"),
    "inf goal": (["--goal", "0.3", "inf"], "finite"),
    "text goal": (["--goal", "a", "b"], "numbers"),
    "missing goal": ([], "--goal"),
    "goal of one number": (["--goal", "0.3"], "2 numbers"),
    "goal of three numbers": (["--goal", "0.1", "0.2", "0.3"], "2 numbers"),
    "start too short": (["--goal", "0.3", "0.3", "--start", "0", "0"], "3 angles"),
    "start too long": (["--goal", "0.3", "0.3", "--start", "0", "0", "0", "0"], "3 angles"),
    "nan start": (["--goal", "0.3", "0.3", "--start", "0", "nan", "0"], "finite"),
    "negative link": (["--arm", "planar:-1,0.5", "--goal", "0.1", "0.2"], "> 0"),
    "zero link": (["--arm", "planar:0.5,0", "--goal", "0.1", "0.2"], "> 0"),
    "missing link": (["--arm", "planar:0.5,,0.3", "--goal", "0.1", "0.2"], "link lengths"),
    "no links": (["--arm", "planar:", "--goal", "0.1", "0.2"], "link lengths"),
    "unknown arm": (["--arm", "octopus", "--goal", "0.1", "0.2"], "unknown arm"),
    "goal beyond reach": (["--goal", "1.2", "0"], "0.2 m outside"),
    "goal inside the hole": (["--arm", "planar:0.8,0.2", "--goal", "0.1", "0"], "0.5 m outside"),
    "no basis function": (["--goal", "0.3", "0.3", "--basis", "0"], "n_basis"),
    "zero duration": (["--goal", "0.3", "0.3", "--duration", "0"], "duration"),
    "negative duration": (["--goal", "0.3", "0.3", "--duration", "-1"], "duration"),
    "zero dt": (["--goal", "0.3", "0.3", "--dt", "0"], "dt"),
    "negative dt": (["--goal", "0.3", "0.3", "--dt", "-0.01"], "dt"),
    "dt above duration": (["--goal", "0.3", "0.3", "--dt", "0.6"], "dt"),
    "one roll-out": (["--goal", "0.3", "0.3", "--rollouts", "1"], "rollouts"),
    "negative eliteness": (["--goal", "0.3", "0.3", "--eliteness", "-1"], "eliteness"),
    "negative updates": (["--goal", "0.3", "0.3", "--updates", "-1"], "updates"),
    "zero radius": (["--goal", "0.3", "0.3", "--radius", "0"], "radius"),
    "negative seed": (["--goal", "0.3", "0.3", "--seed", "-1"], "seed"),
    "text basis": (["--goal", "0.3", "0.3", "--basis", "x"], "--basis"),
    "unknown preset": (["--goal", "0.3", "0.3", "--preset", "quick"], "preset"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUT))
def test_bad_input_exits_2_with_one_line(case):
    extra, expected = BAD_INPUT[case]
    args = ["reach"] + ([] if "--arm" in extra else ["--arm", ARM]) + extra + ["--json"]
    process = run_rtla(*args)
    assert process.returncode == 2, (process.stdout, process.stderr)
    assert "Traceback" not in process.stderr
    assert process.stdout == ""
    lines = [line for line in process.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, process.stderr
    assert lines[0].startswith("rtla: error: ")
    assert expected in lines[0]


def test_unreachable_message_points_to_the_flag():
    process = run_rtla("reach", "--arm", ARM, "--goal", "0", "-1.5")
    assert process.returncode == 2
    assert "0.5 m outside" in process.stderr
    assert "--allow-unreachable" in process.stderr


def test_preset_fast_and_flags_over_it():
    """--preset fast runs its 200 updates of K = 10 (2,001 roll-outs with the final mean);
    a PI^BB flag given on the command line overrides the preset's value, and the result
    is the library's ``PIBBSettings.preset`` solve."""
    import rtla

    base = ["reach", "--arm", ARM, "--goal", *map(str, GOAL), "--seed", "2", "--json"]
    fast = one_json_object(run_rtla(*base, "--preset", "fast").stdout)
    assert (fast["updates"], fast["rollouts"]) == (200, 200 * 10 + 1)
    task = rtla.ReachTask(rtla.arm_from_spec(ARM), GOAL)
    expected = rtla.solve(task, seed=2, settings=rtla.PIBBSettings.preset("fast"))
    np.testing.assert_allclose(fast["theta"], expected.theta, rtol=1e-12, atol=1e-12)
    mixed = one_json_object(run_rtla(*base, "--preset", "fast", "--updates", "30").stdout)
    assert (mixed["updates"], mixed["rollouts"]) == (30, 30 * 10 + 1)

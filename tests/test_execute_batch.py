"""Reaches made executable all at once equal the goal-at-a-time ones, bit for bit.

:func:`rtla.execute.batch.executable_reaches` (what ``rtla predict --goals`` runs per
chunk) is held to :func:`rtla.execute.executable_reach` called goal by goal: every
array of the resampled trajectories byte for byte and every field of the execution
report (limits, violations, self-collision, torques) exactly, on a planar arm with and
without limits and on a robot with collision geometry, joint limits and torques.
"""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import settings as hypothesis_settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import rtla
from rtla.arms.base import JointLimits
from rtla.arms.limits_file import read_limits_file
from rtla.cli import main
from rtla.cli.common import json_text, to_jsonable
from rtla.execute import executable_reach
from rtla.execute.batch import executable_reaches
from rtla.execute.dynamics import InverseDynamics
from rtla.predict import predict_reaches
from rtla.report import execution_report

PLANAR = rtla.arm_from_spec("planar:0.5,0.3,0.2")


def _run_cli(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def _thetas(arm: rtla.Arm, settings: rtla.ReachSettings, goals: int, seed: int, scale: float):
    rng = np.random.default_rng(seed)
    thetas = rng.normal(scale=scale, size=(goals, settings.n_basis, arm.n_joints))
    thetas *= np.geomspace(0.02, 2.0, goals)[:, None, None]  # gentle reaches to wild ones
    starts = rng.uniform(-0.5, 0.5, (goals, arm.n_joints))
    return starts, thetas


def _same(one, other) -> None:
    """Two executable reaches are identical: arrays byte for byte, reports exactly."""
    for name in ("t", "q", "qd", "qdd", "jerk"):
        a, b = getattr(one.trajectory, name), getattr(other.trajectory, name)
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), name
    assert (one.trajectory.tau is None) == (other.trajectory.tau is None)
    if one.trajectory.tau is not None:
        assert one.trajectory.tau.tobytes() == other.trajectory.tau.tobytes()
    assert one.trajectory.joint_names == other.trajectory.joint_names
    assert one.theta.tobytes() == other.theta.tobytes()
    assert one.settings == other.settings
    for rate in (1000.0, None):
        a, b = execution_report(one, rate), execution_report(other, rate)
        assert a.keys() == b.keys()
        a_theta, b_theta = a.pop("executed_theta"), b.pop("executed_theta")
        assert a_theta.tobytes() == b_theta.tobytes()
        assert repr(a) == repr(b)  # every float to its last digit, NaN-safe


@pytest.mark.parametrize("duration", [None, 0.8, 0.3])
@pytest.mark.parametrize("limited", [False, True])
def test_batched_reaches_equal_the_goal_at_a_time_ones_on_a_planar_arm(duration, limited):
    arm = PLANAR
    if limited:  # some joints limited, some not; violations on many goals, none on others
        arm = arm.with_limits(
            JointLimits.build(
                3,
                position=[[-1.0, 1.0], [-np.inf, np.inf], [-2.0, 0.5]],
                velocity=[4.0, np.inf, 6.0],
                acceleration=60.0,
                jerk=[np.inf, 3000.0, np.inf],
            )
        )
    settings = rtla.ReachSettings()
    starts, thetas = _thetas(arm, settings, 40, seed=7, scale=15.0)
    batch = executable_reaches(
        arm, settings, starts, thetas, duration=duration, control_rate_hz=500.0, self_collision=True
    )
    assert len(batch) == len(thetas)
    violated = 0
    for i, reach in enumerate(batch):
        one = executable_reach(
            arm,
            settings,
            starts[i],
            thetas[i],
            duration=duration,
            control_rate_hz=500.0,
            self_collision=True,
        )
        _same(reach, one)
        violated += not one.limits.holds
    if limited:
        assert 0 < violated < len(thetas)  # the case covers both outcomes


def test_batched_reaches_equal_the_goal_at_a_time_ones_on_a_robot_with_torques():
    arm = rtla.arm_from_spec("panda")
    settings = rtla.ReachSettings()
    starts, thetas = _thetas(arm, settings, 6, seed=3, scale=40.0)
    starts = starts + arm.default_start()
    dynamics = InverseDynamics(arm)
    batch = executable_reaches(
        arm, settings, starts, thetas, dynamics=dynamics, self_collision=True, control_rate_hz=250.0
    )
    collided = violated = 0
    for i, reach in enumerate(batch):
        one = executable_reach(
            arm,
            settings,
            starts[i],
            thetas[i],
            dynamics=dynamics,
            self_collision=True,
            control_rate_hz=250.0,
        )
        _same(reach, one)
        assert one.self_collision is not None and one.self_collision["checked"]
        collided += not one.self_collision["self_collision_free"]
        violated += not one.limits.holds
    assert reach.trajectory.tau is not None
    assert 0 < collided < len(thetas) and 0 < violated < len(thetas)


def test_auto_duration_and_no_goals():
    settings = rtla.ReachSettings()
    arm = PLANAR.with_limits(JointLimits.build(3, velocity=3.0))
    starts, thetas = _thetas(arm, settings, 3, seed=1, scale=10.0)
    batch = executable_reaches(arm, settings, starts, thetas, duration="auto")
    for i, reach in enumerate(batch):
        _same(reach, executable_reach(arm, settings, starts[i], thetas[i], duration="auto"))
    assert executable_reaches(arm, settings, starts[:0], thetas[:0]) == []


# ------------------------------------------------------------------ the JSON of a record
def _reference_jsonable(value):
    """The conversion rtla's JSON had before it was made fast (one isinstance chain)."""
    if isinstance(value, dict):
        return {str(k): _reference_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_reference_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _reference_jsonable(value.tolist())
    if isinstance(value, np.bool_ | bool):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating | float):
        number = float(value)
        return number if np.isfinite(number) else None
    return value


_FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
_ARRAYS = st.one_of(
    hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=3, max_side=3), elements=_FLOATS),
    hnp.arrays(np.float32, hnp.array_shapes(max_dims=2, max_side=3), elements=st.floats(width=32)),
    hnp.arrays(np.int64, hnp.array_shapes(max_dims=2, max_side=3)),
    hnp.arrays(np.bool_, hnp.array_shapes(max_dims=2, max_side=3)),
)
_LEAVES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**20), 10**20),
    _FLOATS,
    st.text(max_size=8),
    _ARRAYS,
    _FLOATS.map(np.float64),
    st.integers(-100, 100).map(np.int64),
    st.booleans().map(np.bool_),
)
_VALUES = st.recursive(
    _LEAVES,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.lists(inner, max_size=3).map(tuple),
        st.dictionaries(st.text(max_size=6), inner, max_size=4),
    ),
    max_leaves=20,
)


@hypothesis_settings(max_examples=400, deadline=None)
@given(value=_VALUES)
def test_json_text_equals_the_conversion_then_dumps(value):
    assert json_text(value) == json.dumps(_reference_jsonable(value))
    assert json.dumps(to_jsonable(value)) == json.dumps(_reference_jsonable(value))


def test_json_text_refuses_what_json_refuses():
    with pytest.raises(TypeError):
        json_text({"x": object()})


# ------------------------------------------------------------------ rtla predict end to end
def test_predict_of_a_goals_file_equals_its_goals_executed_one_at_a_time(tmp_path):
    """``rtla predict --goals`` (the execution stage and the trajectory tables computed
    for the whole chunk at once) against the library's goal-at-a-time calls: every
    JSON field and every trajectory CSV identical, limits violated and not."""
    model_dir = tmp_path / "model"
    code, _, err = _run_cli(
        "babble", "--arm", "planar:0.5,0.3,0.2", "--goals", 30, "--chunk-size", 30,
        "--backend", "serial", "--model", "nearest", "--out", model_dir, "--no-plots", "--json",
    )  # fmt: skip
    assert code == 0, err
    rng = np.random.default_rng(5)
    goals = np.column_stack([rng.uniform(-0.6, 0.6, 12), rng.uniform(-0.6, 0.6, 12)])
    starts = rng.uniform(-0.4, 0.4, (12, 3))
    path = tmp_path / "goals.csv"
    rows = [",".join(repr(float(v)) for v in [*g, *s]) for g, s in zip(goals, starts, strict=True)]
    path.write_text("x,y,q1,q2,q3\n" + "\n".join(rows) + "\n")
    limits = tmp_path / "limits.yaml"
    limits.write_text(
        "joint_limits:\n"
        + "".join(
            f"  q{j + 1}:\n    has_velocity_limits: true\n    max_velocity: {v}\n"
            for j, v in enumerate((2.0, 3.0, 4.0))
        )
    )
    out = tmp_path / "out"
    args = ["predict", model_dir, "--goals", path, "--out", out, "--no-plots", "--json"]
    code, stdout, err = _run_cli(*args, "--limits", limits, "--duration", "0.7")
    assert code == 0, err
    cli = json.loads(stdout)["predictions"]
    model = rtla.rtm.load_model(model_dir)
    arm = read_limits_file(model.arm, limits)
    assert any(not p["limits"]["holds"] for p in cli) and any(p["limits"]["holds"] for p in cli)
    whole = predict_reaches(model, goals, starts)  # one chunk, as the command's
    records = whole.per_goal()
    for i, record in enumerate(records):  # the execution stage one goal at a time
        executable = executable_reach(
            arm, whole.task.settings, starts[i], whole.thetas[i], duration=0.7, self_collision=True
        )
        record.update(execution_report(executable, 1000.0))
        csv_path = out / f"trajectory_{i + 1:04d}.csv"
        record["trajectory_csv"] = str(csv_path)
        assert cli[i] == json.loads(json.dumps(_reference_jsonable(record))), i
        header, table = whole.task.subset(i).trajectory(whole.thetas[i]).table()
        lines = csv_path.read_text().splitlines()
        assert lines[0] == ",".join(header)
        assert lines[1:] == [",".join(repr(float(v)) for v in row) for row in table]

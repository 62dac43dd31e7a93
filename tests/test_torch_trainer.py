"""The torch trainer of the amortised model (``trainer="torch"``), held to independent
computations: the arm's own forward kinematics, the hand-derived numpy gradient, the
task's own closed-form cost; its model files load and predict without torch; the CLI.

Skipped without torch (the ``autodiff`` extra); the tests that torch is never needed
unless chosen run in subprocesses that block it.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import rtla
from rtla.arms.chain import SerialChain
from rtla.arms.urdf import ChainJoint
from rtla.rtm.amortised import AmortisedRTM, AmortisedSettings
from rtla.rtm.amortised.network import MLP
from rtla.rtm.amortised.training import TaskSampler, training_gradient

torch = pytest.importorskip("torch")

from rtla.rtm.amortised.autodiff import TorchCost, TorchKinematics, TorchStepper  # noqa: E402

SRC = Path(__file__).resolve().parents[1] / "src"
ARM3 = rtla.arm_from_spec("planar:0.5,0.3,0.2")
TINY = dict(hidden=16, layers=2, heads=3, batch=48, validation_goals=0)


def _slider() -> SerialChain:
    """A hand-built chain with a prismatic joint and tilted axes (not in any preset)."""
    lift = np.eye(4)
    lift[2, 3] = 0.3
    tilt = np.eye(4)
    tilt[:3, 3] = [0.1, 0.2, 0.0]
    tilt[:3, :3] = rtla.arms.urdf.rpy_matrix(0.3, -0.2, 0.5)
    tip = np.eye(4)
    tip[:3, 3] = [0.25, 0.0, 0.05]
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    joints = [
        ChainJoint("yaw", "continuous", np.eye(4), np.array([0.0, 0, 1]), -np.inf, np.inf),
        ChainJoint("slide", "prismatic", lift, np.array([1.0, 0, 0]), -0.2, 0.4),
        ChainJoint("bend", "revolute", tilt, axis, -2.0, 2.0),
    ]
    return SerialChain(joints, tip, spec="slider")


CHAINS = {
    "3dof": ARM3,
    "human": rtla.arm_from_spec("human"),
    "panda": rtla.arm_from_spec("panda"),
    "ur5": rtla.arm_from_spec("ur5"),
    "slider": _slider(),
}


class _Opaque(rtla.Arm):
    """An arm that is not described as a chain: torch goes through its numpy Jacobian."""

    def __init__(self, inner: rtla.Arm) -> None:
        self.inner, self.n_joints, self.dim = inner, inner.n_joints, inner.dim

    spec = property(lambda self: self.inner.spec)
    reach = property(lambda self: self.inner.reach)

    def distance_outside(self, goal):
        return self.inner.distance_outside(goal)

    def default_start(self):
        return self.inner.default_start()

    def forward(self, q):
        return self.inner.forward(q)

    def joint_positions(self, q):
        return self.inner.joint_positions(q)

    def forward_and_jacobian(self, q):
        return self.inner.forward_and_jacobian(q)


# ---------------------------------------------------------------- kinematics
@pytest.mark.parametrize("name", list(CHAINS))
def test_torch_forward_kinematics_equals_the_arms_in_float64(name: str) -> None:
    arm = CHAINS[name]
    q = np.random.default_rng(1).uniform(-3, 3, (500, arm.n_joints))
    got = TorchKinematics(arm, torch.float64)(torch.from_numpy(q)).numpy()
    np.testing.assert_allclose(got, arm.forward(q), rtol=0, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, (4, 7), elements=st.floats(-6.0, 6.0)))
def test_torch_forward_kinematics_of_panda_on_any_configuration(q: np.ndarray) -> None:
    arm = CHAINS["panda"]
    got = TorchKinematics(arm, torch.float64)(torch.from_numpy(q)).numpy()
    np.testing.assert_allclose(got, arm.forward(q), rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ["human", "ur5", "slider"])
def test_the_autograd_jacobian_is_the_arms_and_an_opaque_arm_uses_it(name: str) -> None:
    arm = CHAINS[name]
    q = np.random.default_rng(2).uniform(-2, 2, (6, arm.n_joints))
    _, expected = arm.forward_and_jacobian(q)
    for kinematics in (TorchKinematics(arm, torch.float64), TorchKinematics(_Opaque(arm))):
        rows = []
        for axis in range(arm.dim):
            tensor = torch.tensor(q, dtype=torch.float64, requires_grad=True)
            kinematics(tensor.to(torch.float64))[:, axis].sum().backward()
            rows.append(tensor.grad.numpy())
        np.testing.assert_allclose(np.stack(rows, axis=1), expected, rtol=0, atol=1e-7)


# ------------------------------------------------------------------ gradients
def _case(arm, seed: int, noise: float = 0.05, **options):
    settings_ = AmortisedSettings(**TINY, **options)
    model = AmortisedRTM(arm, training=settings_)
    rng = np.random.default_rng(seed)
    sizes = [model.n_inputs, *[settings_.hidden] * settings_.layers, model.n_outputs]
    weights = [
        w.astype(np.float64) + noise * rng.normal(size=w.shape)
        for w in MLP.initialise(sizes, rng, output_scale=0.5).weights
    ]
    sampler = TaskSampler(arm, rng)
    goals = sampler.goals(settings_.batch, rng)
    if settings_.start_mode == "varying":
        starts = sampler.starts(settings_.batch, settings_.start_range, rng)
    else:
        starts = np.broadcast_to(model.fixed_start, (settings_.batch, arm.n_joints)).copy()
    return model, weights, goals, starts


@pytest.mark.parametrize(
    ("name", "options", "noise"),
    [
        ("3dof", {}, 0.05),
        ("3dof", {"output": "theta", "start_mode": "varying"}, 0.05),
        ("human", {"start_mode": "varying"}, 0.05),
        ("panda", {}, 0.5),  # large weights: postures beyond the position limits
        ("ur5", {"start_mode": "varying"}, 0.3),
    ],
)
@pytest.mark.parametrize(("weight", "tau"), [(10.0, 0.3), (1e5, 0.0)])
def test_autograd_gradient_equals_the_hand_derived_one(name, options, noise, weight, tau):
    model, weights, goals, starts = _case(CHAINS[name], 4, noise, **options)
    model.net = MLP([w.copy() for w in weights])
    expected = training_gradient(model, goals, starts, weight, tau)
    model.net = MLP([w.copy() for w in weights])
    got = TorchStepper(model).gradient(goals, starts, weight, tau)
    for ours, reference in zip(got, expected, strict=True):
        np.testing.assert_allclose(ours, reference, rtol=1e-8, atol=1e-10 * np.abs(reference).max())
    if name == "panda":  # the joint-limit term took part
        postures = model.head_outputs(goals, starts)[0]
        low, high = CHAINS["panda"].limits.position.T
        assert np.any((postures < low) | (postures > high))


# ------------------------------------------------ the new terms: the task's own cost
def _kinetic_settings(**extra) -> rtla.ReachSettings:
    kinds = ("position", "velocity", "acceleration", "jerk")
    return rtla.ReachSettings(allow_unreachable=True, limit_kinds=kinds, **extra)


@pytest.mark.parametrize("output", ["posture", "theta"])
def test_torch_cost_is_the_tasks_cost_with_kinetic_limits_and_rest(output: str) -> None:
    limits = ARM3.limits.replace(velocity=[3.0, 4.0, 5.0], acceleration=30.0, jerk=400.0)
    arm = ARM3.with_limits(limits)
    settings_ = _kinetic_settings(rest_weight=2.0)
    model = AmortisedRTM(arm, settings_, output=output, **TINY)
    rng = np.random.default_rng(5)
    goals = rtla.sampling.sample_goals(ARM3, 40, rng)
    starts = rng.uniform(-1, 1, (40, 3))
    closed = model.closed_form
    postures = rng.uniform(-2.5, 2.5, (40, 2, 3))
    if output == "posture":
        out = postures
        thetas = closed.thetas_from_postures(postures, starts[:, None])
    else:
        thetas = rng.normal(0.0, 40.0, (40, 2, closed.b, 3))
        out = thetas
    both = np.broadcast_to
    task = rtla.ReachTask(
        arm, both(goals[:, None], (40, 2, 2)), both(starts[:, None], (40, 2, 3)), settings=settings_
    )
    expected = task.evaluate(thetas)
    assert np.mean(expected["limits"] > 0) > 0.5 and np.all(expected["rest"] > 0)  # both bite
    cost = TorchCost(closed, output, torch.float64)(
        torch.from_numpy(out),
        torch.from_numpy(starts[:, None]),
        torch.from_numpy(goals[:, None]),
        settings_.reach_weight,
    )
    np.testing.assert_allclose(cost.numpy(), expected["cost"], rtol=1e-10)


def test_panda_torch_cost_with_its_limits_is_the_tasks_cost() -> None:
    arm = CHAINS["panda"]
    settings_ = _kinetic_settings()
    model = AmortisedRTM(arm, settings_, **TINY)
    rng = np.random.default_rng(6)
    low, high = arm.limits.position.T
    postures = rng.uniform(low, high, (30, 2, 7))  # within the limits: the path is too
    starts = np.broadcast_to(arm.default_start(), (30, 7))
    goals = arm.forward(rng.uniform(low, high, (30, 7)))
    task = rtla.ReachTask(
        arm,
        np.broadcast_to(goals[:, None], (30, 2, 3)),
        np.broadcast_to(starts[:, None], (30, 2, 7)),
        settings=settings_,
    )
    expected = task.evaluate(model.closed_form.thetas_from_postures(postures, starts[:, None]))
    assert np.mean(expected["limits"] > 0) > 0.5  # 0.5 s reaches break the velocity limits
    cost = TorchCost(model.closed_form, "posture", torch.float64)(
        torch.from_numpy(postures),
        torch.from_numpy(starts[:, None].copy()),
        torch.from_numpy(goals[:, None]),
        settings_.reach_weight,
    )
    np.testing.assert_allclose(cost.numpy(), expected["cost"], rtol=1e-10)


# ---------------------------------------------------------- training and files
def _python(code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter where ``import torch`` fails."""
    prelude = "import sys\nsys.modules['torch'] = None\n"
    return subprocess.run(
        [sys.executable, "-c", prelude + textwrap.dedent(code)],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(SRC), "OMP_NUM_THREADS": "1"},
        timeout=600,
    )


def test_a_torch_trained_model_learns_and_loads_and_predicts_without_torch(tmp_path) -> None:
    options = dict(hidden=32, layers=2, heads=2, steps=150, batch=128, eval_every=50)
    model = AmortisedRTM(ARM3, trainer="torch", validation_goals=200, **options).fit(seed=0)
    assert model.training.trainer == "torch" and model.history["step"] == [1, 50, 100, 150]
    assert model.history["median_error_m"][-1] < 0.5 * model.history["median_error_m"][0]
    goals = rtla.sampling.sample_goals(ARM3, 50, np.random.default_rng(3))
    np.save(tmp_path / "goals.npy", goals)
    np.save(tmp_path / "expected.npy", model.predict(goals))
    rtla.rtm.save_model(model, tmp_path / "model")
    result = _python(
        f"""
        import numpy as np
        from rtla.rtm import load_model
        model = load_model({str(tmp_path / "model")!r})
        got = model.predict(np.load({str(tmp_path / "goals.npy")!r}))
        assert model.training.trainer == "torch"
        assert np.array_equal(got, np.load({str(tmp_path / "expected.npy")!r}))
        assert sys.modules.get("torch") is None
        print("ok")
        """
    )
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr


def test_the_numpy_trainer_never_imports_torch() -> None:
    code = """
    import numpy as np, rtla, rtla.cli
    from rtla.rtm.amortised import AmortisedRTM
    AmortisedRTM(rtla.arm_from_spec("human"), steps=3, hidden=8, batch=16,
                 validation_goals=5).fit(seed=0).predict([[0.3, 0.2]])
    print("ok")
    """
    prelude_free = subprocess.run(
        [
            sys.executable,
            "-c",
            textwrap.dedent(code) + "\nimport sys; assert 'torch' not in sys.modules",
        ],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(SRC), "OMP_NUM_THREADS": "1"},
        timeout=600,
    )
    assert prelude_free.returncode == 0, prelude_free.stderr


def test_asking_for_torch_without_it_is_one_line_naming_the_extra(tmp_path) -> None:
    result = _python(
        f"""
        from rtla.cli import main
        sys.exit(main(["babble", "--arm", "human", "--goals", "3", "--trainer", "torch",
                       "--out", {str(tmp_path / "out")!r}]))
        """
    )
    assert result.returncode == 2, result.stderr
    assert "rtla[autodiff]" in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()  # refused before any babbling
    library = _python(
        """
        import rtla
        from rtla.errors import ConfigurationError
        from rtla.rtm.amortised import AmortisedRTM
        try:
            AmortisedRTM(rtla.arm_from_spec("human"), trainer="torch", steps=2).fit()
        except ConfigurationError as error:
            print(error)
        """
    )
    assert "autodiff" in library.stdout, library.stderr


# ------------------------------------------------------------------------ CLI
def _cli(*args):
    import contextlib
    import io

    from rtla.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def test_babble_with_the_torch_trainer_end_to_end(tmp_path) -> None:
    out = tmp_path / "model"
    code, stdout, err = _cli(
        "babble", "--arm", "planar:0.5,0.3,0.2", "--goals", 6, "--updates", 3,
        "--backend", "serial", "--train-steps", 30, "--trainer", "torch",
        "--no-plots", "--out", out, "--json",
    )  # fmt: skip
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["model"] == "amortised"
    stored = json.loads((out / "model.json").read_text())
    assert stored["config"]["training"]["trainer"] == "torch"
    assert stored["config"]["training"]["steps"] == 30
    model = rtla.rtm.load_model(out)
    code, stdout, err = _cli("predict", out, "--goal", "0.4", "0.5", "--json")
    assert code == 0, err
    theta = np.array(json.loads(stdout)["predictions"][0]["theta"])
    np.testing.assert_allclose(theta, model.predict([0.4, 0.5]), atol=1e-12)


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--trainer", "bogus"], "--trainer"),
        (["--trainer", "torch", "--model", "nearest"], "amortised"),
    ],
)
def test_babble_refuses_a_bad_trainer(tmp_path, extra, needle) -> None:
    code, _, err = _cli("babble", "--arm", "human", "--goals", 3, "--out", tmp_path / "o", *extra)
    assert code == 2 and needle in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()

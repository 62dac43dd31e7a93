"""The example scripts run as documented (small sizes)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


def test_robot_transfer_learns_executes_and_refines(capsys):
    out = load("robot_transfer").main("planar:0.5,0.3,0.2", 3)
    assert set(out) == {"kinematic", "executed", "refined"}
    assert np.all(out["kinematic"] < 0.01)  # learnt on the kinematic model
    # in the simulator the same policies miss by more than they did kinematically ...
    assert np.median(out["executed"]) > np.median(out["kinematic"])
    # ... and 20 updates in the simulator bring them back
    assert np.median(out["refined"]) < np.median(out["executed"])
    assert "executed in MuJoCo" in capsys.readouterr().out


def test_reach_one_goal_example_reaches(tmp_path):
    result = load("reach_one_goal").main(str(tmp_path))
    assert result.success
    assert any(tmp_path.glob("*.png"))


def test_closed_loop_example_saves_a_model_that_replans_predictively(tmp_path):
    from rtla.rtm import ServoCorrectedRTM, load_model

    load("closed_loop_panda").main(str(tmp_path / "model"), "planar:0.5,0.3,0.2", 0.5, 0.1)
    model = load_model(tmp_path / "model")
    assert isinstance(model, ServoCorrectedRTM) and model.profile == "rest_to_rest"
    assert model.segments is None and model.replan_origin == "predictive"

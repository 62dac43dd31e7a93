"""The generated hostile-input suite: every case exits 0 or 2, never with a traceback,
with exactly one stderr line on exit 2, within its time limit, writing only in --out.

Cases come from tests/hostile_strategies.py: CLI arguments drawn from the live
options, goals files, URDFs, model folders and stores, each valid and then mutated.
They run in-process (``rtla.cli.main``) for speed; a few run as subprocesses.
Seeded (``derandomize``): the same cases every run. ``RTLA_HOSTILE_SCALE=10`` runs
ten times as many; benchmarks/bench_hostile.py reports counts by outcome.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from conftest import run_rtla
from hostile_strategies import (
    STORE_PENDING,
    Case,
    allowed_outputs,
    build_fixtures,
    cli_cases,
    goals_cases,
    model_cases,
    run_case,
    store_cases,
    urdf_cases,
    violations,
    write_case,
)

SCALE = float(os.environ.get("RTLA_HOSTILE_SCALE", "1"))


def _settings(examples: int) -> settings:
    return settings(
        max_examples=max(1, round(examples * SCALE)),
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=list(HealthCheck),
        print_blob=False,
    )


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory):
    """A small nearest-neighbour model folder (with its store) and the amortised one."""
    return build_fixtures(tmp_path_factory.mktemp("hostile-fixtures"))


@pytest.fixture(scope="module")
def models(fixtures):
    """model.json, arrays and npz bytes of each fixture model (what mutations start from)."""
    found = {}
    for kind in ("nearest", "amortised"):
        folder = fixtures[kind]
        with np.load(folder / "model.npz") as data:
            arrays = {name: data[name] for name in data.files}
        document = json.loads((folder / "model.json").read_text())
        found[kind] = (document, arrays, (folder / "model.npz").read_bytes())
    return found


def _check(case: Case, fixtures, extra_allowed: tuple[str, ...] = ()) -> None:
    workdir = Path(tempfile.mkdtemp(prefix="hostile-"))
    try:
        write_case(case, workdir, fixtures)
        outcome = run_case(case.args, workdir, allowed_outputs(case.args) + extra_allowed)
        problems = violations(outcome)
        assert not problems, (case.family, case.args, problems, outcome.stderr[-2000:])
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


@_settings(700)
@given(case=cli_cases())
def test_hostile_command_lines(case, fixtures):
    _check(case, fixtures)


@_settings(500)
@given(case=goals_cases())
def test_hostile_goals_files(case, fixtures):
    _check(case, fixtures)


@_settings(300)
@given(case=urdf_cases())
def test_hostile_urdfs(case, fixtures):
    _check(case, fixtures)


@pytest.mark.parametrize("family", ["model"])
def test_hostile_model_folders(family, fixtures, models):
    @_settings(600)
    @given(case=model_cases(models))
    def run(case):
        _check(case, fixtures)

    run()


@_settings(8)
@given(case=store_cases())
def test_hostile_stores(case, fixtures):
    _check(case, fixtures, extra_allowed=STORE_PENDING)


@pytest.mark.parametrize(
    "mutation",
    ["cycle", "npz_random", "escape"],
)
def test_hostile_cases_in_a_subprocess(mutation, fixtures, tmp_path):
    """A few cases through ``python -m rtla`` (the real entry point and its streams)."""
    model = tmp_path / "m"
    shutil.copytree(fixtures["nearest"], model)
    if mutation == "cycle":
        urdf = tmp_path / "robot.urdf"
        urdf.write_text(
            '<robot name="r"><link name="base"/><link name="a"/><link name="tip"/>'
            '<joint name="j1" type="revolute"><parent link="tip"/><child link="a"/></joint>'
            '<joint name="j2" type="revolute"><parent link="a"/><child link="tip"/></joint>'
            "</robot>"
        )
        args = ["reach", "--arm", f"urdf:{urdf}:base:tip", "--goal", "0", "0", "0.3"]
    elif mutation == "npz_random":
        (model / "model.npz").write_bytes(os.urandom(2048))
        args = ["predict", str(model), "--goal", "0.4", "0.3"]
    else:
        document = json.loads((model / "model.json").read_text())
        document["arm"] = "urdf:../../../../etc/passwd:base:tip"
        (model / "model.json").write_text(json.dumps(document))
        args = ["predict", str(model), "--goal", "0.4", "0.3"]
    done = run_rtla(*args, timeout=60)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr

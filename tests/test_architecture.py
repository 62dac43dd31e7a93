"""The house rules of docs/architecture.md, held to the source tree."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SOURCE = Path(__file__).resolve().parents[1] / "src" / "rtla"
MODULES = sorted(SOURCE.rglob("*.py"))
#: Longest module, in lines.
MAX_LINES = 400


def module_name(path: Path) -> str:
    parts = path.relative_to(SOURCE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(path: Path) -> set[str]:
    """Every ``rtla...`` module a file imports (at any depth of the file)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return {name for name in names if name == "rtla" or name.startswith("rtla.")}


def test_modules_are_short():
    long = {
        str(p.relative_to(SOURCE)): n
        for p in MODULES
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"modules over {MAX_LINES} lines: {long}"


EDGES = ("rtla.cli", "rtla.plots", "rtla.view", "rtla.__main__")


@pytest.mark.parametrize("edge", ["rtla.cli", "rtla.plots", "rtla.view"])
def test_nothing_below_the_edge_imports_it(edge):
    offenders = {
        module_name(path): sorted(name for name in imported(path) if name.startswith(edge))
        for path in MODULES
        if not module_name(path).startswith(EDGES)
    }
    offenders = {k: v for k, v in offenders.items() if v}
    assert not offenders, f"core modules import {edge}: {offenders}"


def third_party(path: Path) -> set[str]:
    """Top-level names of every module a file imports."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_only_the_viewer_imports_viser():
    """viser (the view extra) is the viewer's alone: the core, the figures and the CLI
    (which imports rtla.view.app only inside ``rtla view``) never import it."""
    offenders = [
        module_name(path)
        for path in MODULES
        if not module_name(path).startswith("rtla.view") and "viser" in third_party(path)
    ]
    assert not offenders, offenders


def test_the_viewer_does_not_use_the_cli():
    offenders = [
        module_name(path)
        for path in MODULES
        if module_name(path).startswith("rtla.view")
        and any(name.startswith("rtla.cli") for name in imported(path))
    ]
    assert not offenders, offenders


def test_parallel_knows_nothing_above_it():
    path = SOURCE / "parallel.py"
    above = {"rtla.babbling", "rtla.rtm", "rtla.evaluate", "rtla.cli", "rtla.plots", "rtla.view"}
    assert not {n for n in imported(path) if any(n.startswith(a) for a in above)}


def test_core_layers_import_only_below():
    layers = {
        "rtla.errors": 0,
        "rtla._validate": 0,
        "rtla.arms": 1,
        "rtla.policy": 2,
        "rtla.cost": 2,
        "rtla.reach_settings": 2,
        "rtla.collision": 2,
        "rtla.closed_form_cost": 3,
        "rtla.task": 3,
        "rtla.pibb": 4,
        "rtla.pibb_settings": 4,
        "rtla.restarts": 4,
        "rtla.solve": 4,
        "rtla.sampling": 4,
    }

    def layer(name: str) -> int | None:
        for prefix, level in layers.items():
            if name == prefix or name.startswith(prefix + "."):
                return level
        return None

    wrong = []
    for path in MODULES:
        mine = layer(module_name(path))
        if mine is None:
            continue
        for name in imported(path):
            theirs = layer(name)
            if name.startswith("rtla.rollout"):
                theirs = 3
            if theirs is None or theirs > mine:
                wrong.append(f"{module_name(path)} (layer {mine}) imports {name}")
    # rtla.rollout.mujoco_models registers the arm types (layer 1) it knows: allowed
    assert not wrong, wrong


PROBE = re.compile(
    r"(isinstance|issubclass)\([^)]*\b(PlanarArm|SerialChain)\b"
    r"|(hasattr|getattr)\(\s*(self\.|task\.)?arm\s*,"
    r"|type\(\s*(self\.)?arm\s*\)"
)


def test_no_probe_of_an_arms_kind_outside_arms():
    offenders = [
        f"{path.relative_to(SOURCE)}:{number}: {line.strip()}"
        for path in MODULES
        if "arms" not in path.relative_to(SOURCE).parts
        for number, line in enumerate(path.read_text().splitlines(), start=1)
        if PROBE.search(line)
    ]
    assert not offenders, offenders

"""The documentation is held to the code.

(a) Every ```python block of README.md and docs/**/*.md runs: each page's blocks are
    executed in order in one fresh namespace (as if pasted into one interpreter
    session), inside a temporary working directory. A block's claims are asserts in
    the block itself. Two visible first-line comments change how a block is run:

    - ``# needs the extra "NAME"``: the block (and every later block of the page, which
      may use its names) is skipped when that extra is not installed;
    - ``# not run by the tests: REASON``: the block is not run (and the rest of the
      page neither). Only for blocks that truly cannot run in the test suite.

(b) The flag tables of docs/cli.md (marked ``<!-- cli-flags: COMMAND -->``) list exactly
    the parameters of each command of the live CLI (``typer.main.get_command(app)``),
    with the same defaults where the table shows a literal default.

(c) The JSON-field tables of docs/cli.md (marked ``<!-- json-fields: COMMAND -->``) list
    exactly the fields ``--json`` prints for small runs of each command.
"""

from __future__ import annotations

import importlib.util
import json
import math
import re
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from rtla.cli import app, join_multi_value_options

ROOT = Path(__file__).resolve().parent.parent
PAGES = ["README.md", *sorted(p.relative_to(ROOT).as_posix() for p in ROOT.glob("docs/**/*.md"))]
BLOCK = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)
NEEDS = re.compile(r'^# needs the extra "([a-z]+)"')
NOT_RUN = re.compile(r"^# not run by the tests: (.+)")
#: The modules each optional extra provides (pyproject.toml, [project.optional-dependencies]).
EXTRA_MODULES = {
    "robots": ["pinocchio", "example_robot_data", "pybullet_data"],
    "mujoco": ["mujoco"],
    "ray": ["ray"],
}
CLI_DOC = ROOT / "docs" / "cli.md"


def python_blocks(path: Path) -> list[str]:
    """The ```python blocks of a markdown file, in order."""
    return BLOCK.findall(path.read_text(encoding="utf-8"))


def missing_extra(block: str) -> str | None:
    """The name of an extra the block needs and that is not installed, else None."""
    match = NEEDS.match(block)
    if match is None:
        return None
    extra = match.group(1)
    assert extra in EXTRA_MODULES, f"unknown extra {extra!r} in a docs block"
    if all(importlib.util.find_spec(module) for module in EXTRA_MODULES[extra]):
        return None
    return extra


PAGES_WITH_CODE = [page for page in PAGES if python_blocks(ROOT / page)]


def test_pages_with_code_are_found():
    # a control: the collector sees the pages known to have examples
    assert {"README.md", "docs/core.md", "docs/babbling.md"} <= set(PAGES_WITH_CODE)


@pytest.mark.parametrize("page", PAGES_WITH_CODE)
def test_python_examples_run(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__docs__"}
    for number, block in enumerate(python_blocks(ROOT / page), start=1):
        reason = NOT_RUN.match(block)
        if reason:
            pytest.skip(f"{page}, block {number} and later: not run ({reason.group(1)})")
        extra = missing_extra(block)
        if extra:
            pytest.skip(f"{page}, block {number} and later: needs the extra {extra!r}")
        try:
            exec(compile(block, f"{page}[block {number}]", "exec"), namespace)
        except Exception as error:  # name the block that failed
            pytest.fail(f"{page}, python block {number} failed: {error!r}\n{block}")


def test_not_run_marker_is_rare():
    """Skipping a block must stay the exception: list every use here on purpose."""
    marked = [
        (page, number)
        for page in PAGES_WITH_CODE
        for number, block in enumerate(python_blocks(ROOT / page), start=1)
        if NOT_RUN.match(block)
    ]
    assert marked == [("docs/rtm.md", 1)]  # trains a model for a minute or more


def test_missing_extra_is_detected(monkeypatch):
    block = '# needs the extra "mujoco"\nimport mujoco\n'
    monkeypatch.setitem(EXTRA_MODULES, "mujoco", ["no_such_module_for_rtla_docs"])
    assert missing_extra(block) == "mujoco"
    assert missing_extra("import numpy\n") is None


# ------------------------------------------------------------------ markdown tables
def marked_table(text: str, marker: str) -> list[list[str]]:
    """Rows (cells stripped) of the markdown table right after ``<!-- marker -->``."""
    start = text.index(f"<!-- {marker} -->")
    lines = text[start:].splitlines()[1:]
    rows = []
    for line in lines:
        if not line.startswith("|"):
            break
        # split on | that is not escaped (\|) and not inside `code`
        cells, cell, in_code, previous = [], "", False, ""
        for char in line.strip()[1:-1]:
            if char == "`":
                in_code = not in_code
            if char == "|" and not in_code and previous != "\\":
                cells.append(cell.strip())
                cell = ""
            else:
                cell += char
            previous = char
        cells.append(cell.strip())
        rows.append(cells)
    assert len(rows) > 2, f"no table after <!-- {marker} -->"
    assert set(rows[1][0]) <= set("-: "), "the second row must be the header separator"
    return rows[2:]


def table_markers(kind: str) -> list[str]:
    return re.findall(rf"<!-- {kind}: ([a-z.]+) -->", CLI_DOC.read_text(encoding="utf-8"))


# ------------------------------------------------------------------- (b) CLI flags
def literal(cell: str):
    """The value of a default cell that is one `literal`, else None (computed default)."""
    match = re.fullmatch(r"`([^`]+)`", cell)
    if match is None:
        return None
    text = match.group(1)
    try:
        return float(eval(text, {"__builtins__": {}}, {"pi": math.pi}))  # numbers, -pi/2
    except (NameError, SyntaxError, TypeError):
        return text  # a string such as `random`


def table_name(cell: str) -> str:
    """The parameter a flag cell names: `--rollouts K` -> --rollouts, `MODEL_DIR`."""
    match = re.match(r"`(--[a-z-]+|[A-Z_]+)", cell)
    assert match, f"cannot read the flag of {cell!r}"
    return match.group(1)


def live_parameters(command: str) -> dict[str, object]:
    """Flag (or ARGUMENT) -> the click parameter of ``rtla COMMAND``."""
    group = typer.main.get_command(app)
    params = {}
    for param in group.commands[command].params:
        if param.param_type_name == "argument":
            params[param.name.upper()] = param
        else:
            params[param.opts[0]] = param
    return params


def test_every_command_has_a_flag_table():
    commands = set(typer.main.get_command(app).commands)
    assert set(table_markers("cli-flags")) == commands


@pytest.mark.parametrize(
    "command", ["reach", "pdff", "babble", "evaluate", "predict", "check", "view"]
)
def test_flag_table_matches_the_cli(command):
    rows = marked_table(CLI_DOC.read_text(encoding="utf-8"), f"cli-flags: {command}")
    documented = {table_name(row[0]): row[1] for row in rows}
    assert len(documented) == len(rows), "a flag is listed twice"
    params = live_parameters(command)
    assert set(documented) == set(params), (
        f"missing in the docs: {sorted(set(params) - set(documented))}; "
        f"not an option: {sorted(set(documented) - set(params))}"
    )
    for name, cell in documented.items():
        param = params[name]
        default = param.default
        if isinstance(default, str):  # e.g. --duration: a number of s, or auto
            try:
                default = float(default)
            except ValueError:
                pass
        is_flag = getattr(param, "is_flag", False) and param.default is False
        if cell == "off":
            assert is_flag, f"{command} {name}: 'off' but not an on/off flag"
            continue
        assert not is_flag, f"{command} {name}: an on/off flag, write 'off'"
        value = literal(cell)
        if value is None:  # computed when left out, or required
            assert default is None, f"{command} {name}: default is {default!r}"
        elif isinstance(value, float):
            assert isinstance(default, int | float), f"{command} {name}"
            assert math.isclose(value, default, rel_tol=1e-12), (
                f"{command} {name}: the docs say {cell}, the CLI {default!r}"
            )
        else:
            assert value == default, f"{command} {name}: {cell} vs {default!r}"


def test_flag_table_check_can_fail():
    # the reader sees a wrong default and a missing flag (a control for the test above)
    text = "<!-- cli-flags: x -->\n| Flag | Default | Meaning |\n|---|---|---|\n"
    text += "| `--rollouts K` | `30` | x |\n| `--a\\|b` | `-pi/2` | y |\n"
    rows = marked_table(text, "cli-flags: x")
    assert literal(rows[0][1]) == 30.0 != live_parameters("reach")["--rollouts"].default
    assert literal(rows[1][1]) == -math.pi / 2
    assert literal("1 % of the reach") is None


# ----------------------------------------------------------------- (c) JSON fields
def run_json(*args: str) -> dict:
    result = CliRunner().invoke(app, join_multi_value_options([*args, "--json"]))
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def documented_fields(marker: str) -> list[str]:
    rows = marked_table(CLI_DOC.read_text(encoding="utf-8"), f"json-fields: {marker}")
    fields = [re.fullmatch(r"`([a-z0-9_.]+)`", row[0]) for row in rows]
    assert all(fields), f"every field of {marker} must be one `name`"
    return [field.group(1) for field in fields]


@pytest.fixture(scope="module")
def small_model(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("model") / "model"
    summary = run_json(
        "babble",
        "--arm",
        "planar:0.5,0.3,0.2",
        "--goals",
        "20",
        "--chunk-size",
        "10",
        "--updates",
        "5",
        "--model",
        "nearest",
        "--backend",
        "serial",
        "--no-plots",
        "--out",
        str(out),
    )
    return out, summary


def test_every_command_has_a_json_table():
    commands = set(typer.main.get_command(app).commands)
    assert {marker.split(".")[0] for marker in table_markers("json-fields")} == commands


def test_reach_json_fields(tmp_path):
    planar = run_json(
        "reach", "--arm", "planar:0.5,0.3,0.2", "--goal", "0.4", "0.5", "--updates", "3"
    )
    exported = run_json(
        "reach",
        "--arm",
        "planar:0.5,0.3,0.2",
        "--goal",
        "0.4",
        "0.5",
        "--updates",
        "3",
        "--out",
        str(tmp_path / "reach"),
        "--control-rate",
        "100",
        "--no-plots",
    )
    assert set(exported) - set(planar) == {"trajectory_files"}
    documented = documented_fields("reach")
    seen = set(planar)
    assert seen <= set(documented)
    if all(importlib.util.find_spec(m) for m in EXTRA_MODULES["robots"]):
        panda = run_json("reach", "--arm", "panda", "--goal", "0.5", "0.2", "0.4", "--updates", "3")
        assert set(panda) <= set(documented)
        seen |= set(panda)
        assert set(panda) - set(planar) == {"joint_limits", "within_joint_limits"}
    else:
        seen |= {"joint_limits", "within_joint_limits"}
    assert seen | set(exported) == set(documented)


def test_pdff_json_fields():
    data = run_json("pdff", "--runs", "1", "--updates", "3", "--goals", "2", "--bootstrap", "10")
    assert sorted(data) == sorted(documented_fields("pdff"))


def test_babble_json_fields(small_model):
    _, summary = small_model
    assert sorted(summary) == sorted(documented_fields("babble"))


def test_evaluate_json_fields(small_model):
    out, _ = small_model
    data = run_json(
        "evaluate",
        str(out),
        "--n",
        "5",
        "--refine",
        "2",
        "--no-plots",
        "--out",
        str(out.parent / "evaluation"),
    )
    assert sorted({*data, "closed_loop"}) == sorted(documented_fields("evaluate"))
    metrics = documented_fields("evaluate.one_shot")
    assert sorted(data["one_shot"]) == sorted(metrics)
    assert set(metrics) < set(data["refined"]) and set(metrics) < set(data["scratch"])


@pytest.mark.skipif(importlib.util.find_spec("mujoco") is None, reason="needs the extra mujoco")
def test_evaluate_closed_loop_json_fields(small_model):
    out, _ = small_model
    data = run_json(
        "evaluate", str(out), "--n", "3", "--no-scratch", "--no-plots", "--simulator",
        "mujoco", "--replan-every", "0.2", "--out", str(out.parent / "closed"),
    )  # fmt: skip
    assert "closed_loop" in data and set(data) <= set(documented_fields("evaluate"))
    assert sorted(data["closed_loop"]) == sorted(documented_fields("evaluate.closed_loop"))


def test_predict_json_fields(small_model):
    out, _ = small_model
    data = run_json("predict", str(out), "--goal", "0.4", "0.5")
    assert sorted(data) == sorted(documented_fields("predict"))
    exported = run_json(
        "predict",
        str(out),
        "--goal",
        "0.4",
        "0.5",
        "--out",
        str(out.parent / "predicted"),
        "--control-rate",
        "100",
    )
    fields = set(data["predictions"][0]) | set(exported["predictions"][0])
    assert set(exported["predictions"][0]) - set(data["predictions"][0]) == {
        "trajectory_csv",
        "trajectory_files",
        "animation_gif",
    }
    assert sorted({*fields, "closed_loop"}) == sorted(documented_fields("predict.predictions"))
    if importlib.util.find_spec("mujoco") is not None:
        closed = run_json(
            "predict", str(out), "--goal", "0.4", "0.5", "--simulator", "mujoco",
            "--replan-every", "0.2", "--out", str(out.parent / "closed_predicted"),
        )  # fmt: skip
        added = set(closed["predictions"][0]) - set(data["predictions"][0])
        assert added == {"closed_loop", "trajectory_csv", "animation_gif"}
        record = closed["predictions"][0]["closed_loop"]
        assert sorted(record) == sorted(documented_fields("predict.predictions.closed_loop"))


def test_view_json_fields():
    pytest.importorskip("viser")
    data = run_json("view", "--arm", "planar:0.5,0.3,0.2", "--port", "0", "--stop-after", "0.1")
    assert sorted(data) == sorted(documented_fields("view"))


def test_check_json_fields(tmp_path):
    run_json(
        "reach",
        "--arm",
        "planar:0.5,0.3,0.2",
        "--goal",
        "0.4",
        "0.5",
        "--updates",
        "3",
        "--out",
        str(tmp_path),
        "--control-rate",
        "100",
        "--no-plots",
    )
    result = CliRunner().invoke(
        app,
        ["check", str(tmp_path / "trajectory_100hz.csv"), "--arm", "planar:0.5,0.3,0.2", "--json"],
    )
    assert result.exit_code == 0, result.output
    assert sorted(json.loads(result.stdout)) == sorted(documented_fields("check"))

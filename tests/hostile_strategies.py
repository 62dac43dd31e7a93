"""Hypothesis strategies of hostile input for the ``rtla`` CLI, and the harness that judges a run.

A *case* is a list of command-line arguments plus the files it names (goals files,
URDFs, model folders, stores), written into a fresh working directory. Each family
starts from valid input and mutates it (truncated, wrong types, wrong shapes, NaN,
huge, cyclic, non-UTF-8, symbolic links). :func:`run_case` runs the CLI in-process
(``rtla.cli.main`` with captured streams, the working directory set to the case's)
under a time limit; :func:`violations` lists what broke the promise: an exit code
other than 0 or 2, a traceback, more or less than one line on stderr with exit 2, a
hang, or a file written outside ``--out``.

Used by tests/test_hostile_input.py (the CI run) and benchmarks/bench_hostile.py
(a bigger run with counts by outcome).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import signal
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import strategies as st

#: The planar arm every fixture model is for.
ARM = "planar:0.5,0.3,0.2"
#: Seconds a case may take before it counts as a hang.
CASE_TIMEOUT_S = 30.0

# ---------------------------------------------------------------- hostile atoms
NUMBERS = [
    "0",
    "1",
    "2",
    "3",
    "-1",
    "-0",
    "0.5",
    "-0.3",
    "1e12",
    "1000000000000",
    "99999999999999999999",
    "1e308",
    "-1e308",
    "1e-300",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1_0",
    "0x10",
    "",
    " ",
    "abc",
    "\u0663",
    "1,2",
    "--",
    "1e",
    "+",
    "0.0001",
]
TEXTS = [
    "",
    " ",
    "x",
    "posture",
    "theta",
    "kinematic",
    "mujoco",
    "servo",
    "computed_torque",
    "auto",
    "position",
    "position,velocity",
    "velocity",
    "\x00",
    "\u202e",
    "é",
    "a" * 5000,
    "../../../etc/passwd",
    "/dev/null",
    "-",
    "--json",
]
ARMS = [
    ARM,
    "planar:0.5,0.3",
    "human",
    "planar:",
    "planar:1,nan",
    "planar:-1,1",
    "planar:1e308",
    "planar:0,0",
    "urdf:",
    "urdf:../../../etc/passwd:a:b",
    "urdf:missing.urdf:base:tip",
    "nope",
    "",
    "planar:1_0",
    "planar:" + ",".join(["0.1"] * 40),
]
PATHS = ["out", "out/sub", "afile", "afile/below", "", ".", "/dev/null", "adir", "ro/out"]


def hostile_value(kind: type) -> st.SearchStrategy[str]:
    """A command-line value for an option of annotation ``kind``."""
    if kind in (int, float):
        return st.sampled_from(NUMBERS)
    if kind is Path:
        return st.sampled_from(PATHS)
    return st.one_of(st.sampled_from(TEXTS + NUMBERS), st.text(max_size=12))


@dataclass
class Case:
    """Arguments and the files to write (relative path -> bytes, or a special)."""

    args: list[str]
    files: dict[str, Any] = field(default_factory=dict)
    family: str = ""


# ---------------------------------------------------------------- CLI arguments
BASE_ARGS = {
    "reach": [
        "reach",
        "--arm",
        ARM,
        "--goal",
        "0.4",
        "0.3",
        "--updates",
        "2",
        "--rollouts",
        "3",
        "--no-plots",
        "--json",
    ],
    "predict": ["predict", "model", "--goal", "0.4", "0.3", "--no-plots", "--json"],
    "evaluate": [
        "evaluate",
        "model",
        "--n",
        "4",
        "--no-scratch",
        "--no-plots",
        "--json",
        "--out",
        "out",
    ],
}
#: Flags whose (valid) values make a run long; they only get hostile values that are refused.
_SLOW = {"--simulator", "--refine", "--n", "--control-rate", "--controller", "--perturb"}
_REFUSED_COUNTS = ["-1", "1e12", "abc", "", "1000000000000", "99999999999999999999"]


def _options(command: str) -> list[tuple[str, type, bool]]:
    import typer

    from rtla.cli import app

    params = typer.main.get_command(app).commands[command].params
    return [
        (p.opts[0], p.type_descriptor.annotation, bool(p.is_flag))
        for p in params
        if p.opts[0].startswith("--")
    ]


@st.composite
def cli_cases(draw: st.DrawFn) -> Case:
    """A command with its valid base arguments, then options set to hostile values
    (drawn from the live CLI's options, so a new flag is covered without edits)."""
    command = draw(st.sampled_from(sorted(BASE_ARGS)))
    args = list(BASE_ARGS[command])
    options = _options(command)
    for name, kind, is_flag in draw(st.lists(st.sampled_from(options), max_size=3)):
        if is_flag:
            args.append(name)
        elif name == "--arm":
            args += [name, draw(st.sampled_from(ARMS))]
        elif name in ("--goal", "--start"):
            args += [name, *draw(st.lists(st.sampled_from(NUMBERS), max_size=4))]
        elif name in _SLOW:
            args += [name, draw(st.sampled_from(_REFUSED_COUNTS + TEXTS[:3]))]
        else:
            args += [name, draw(hostile_value(kind))]
    if draw(st.booleans()) and len(args) > 2:  # drop one token: a missing value
        del args[draw(st.integers(1, len(args) - 1))]
    files = {"afile": b"x", "adir/": None, "model": "nearest"}
    return Case(args, files, f"cli-{command}")


# ---------------------------------------------------------------- goals files
def _goal_rows(draw: st.DrawFn, n: int) -> list[list[str]]:
    radius = st.floats(0.05, 0.95)
    angle = st.floats(-3.14, 3.14)
    rows = []
    for _ in range(n):
        r, a = draw(radius), draw(angle)
        rows.append([repr(float(r * np.cos(a))), repr(float(r * np.sin(a)))])
    return rows


GOALS_MUTATIONS = [
    "none",
    "bom",
    "latin1",
    "random_bytes",
    "huge_cell",
    "huge_field",
    "extra_cell",
    "missing_cell",
    "duplicate_column",
    "underscore",
    "nan",
    "inf",
    "blank_lines",
    "quoted_newline",
    "nul",
    "empty",
    "header_only",
    "directory",
    "symlink_dir",
    "crlf",
    "wrong_header",
    "z_column",
    "start_columns",
    "bad_start",
    "unicode_digit",
    "text",
    "truncated",
    "many_columns",
]


@st.composite
def goals_cases(draw: st.DrawFn) -> Case:
    """``predict`` or ``evaluate`` with ``--goals`` of a valid file, then mutated."""
    rows = _goal_rows(draw, draw(st.integers(1, 6)))
    header = ["x", "y"]
    mutation = draw(st.sampled_from(GOALS_MUTATIONS))
    row = draw(st.integers(0, len(rows) - 1))
    if mutation == "extra_cell":
        rows[row].append("1")
    elif mutation == "missing_cell":
        rows[row] = rows[row][:1]
    elif mutation == "duplicate_column":
        header, rows = ["x", "y", "x"], [[*r, r[0]] for r in rows]
    elif mutation in ("underscore", "nan", "inf", "unicode_digit", "text"):
        rows[row][draw(st.integers(0, 1))] = {
            "underscore": "0_1",
            "nan": "nan",
            "inf": "-inf",
            "unicode_digit": "\u0660.1",
            "text": draw(st.text(max_size=8)).replace(",", "").replace('"', ""),
        }[mutation]
    elif mutation == "huge_cell":
        rows[row][0] = "0." + "1" * 5000
    elif mutation == "wrong_header":
        header = ["a", "b"]
    elif mutation == "z_column":
        header, rows = ["x", "y", "z"], [[*r, "0"] for r in rows]
    elif mutation == "start_columns":
        header, rows = [*header, "q1", "q2", "q3"], [[*r, "0", "0.1", "-0.1"] for r in rows]
    elif mutation == "bad_start":
        header, rows = [*header, "q1", "q2"], [[*r, "0", "0.1"] for r in rows]
    elif mutation == "many_columns":
        header = header + [f"c{i}" for i in range(300)]
        rows = [r + ["1"] * 300 for r in rows]
    newline = "\r\n" if mutation == "crlf" else "\n"
    lines = [",".join(header)] + [",".join(r) for r in rows]
    if mutation == "blank_lines":
        lines = [lines[0], "", *[x for line in lines[1:] for x in (line, "")]]
    if mutation == "quoted_newline":
        lines[1] = '"' + lines[1].split(",")[0] + '\n",' + lines[1].split(",")[1]
    text = newline.join(lines) + newline
    data: Any = text.encode()
    if mutation == "bom":
        data = b"\xef\xbb\xbf" + data
    elif mutation == "latin1":
        data = data.replace(b"x", "x\u00e9".encode("latin-1"), 1) + b"\xff\xfe"
    elif mutation == "random_bytes":
        data = draw(st.binary(min_size=1, max_size=200))
    elif mutation == "huge_field":
        data = data + b'"' + b"1" * 200_000 + b'",1\n'
    elif mutation == "nul":
        data = data.replace(b",", b"\x00,", 1)
    elif mutation == "empty":
        data = b""
    elif mutation == "header_only":
        data = b"x,y\n"
    elif mutation == "truncated":
        data = data[: draw(st.integers(0, len(data)))]
    elif mutation == "directory":
        data = None
    elif mutation == "symlink_dir":
        data = ("symlink", "adir")
    command = draw(st.sampled_from(["predict", "evaluate"]))
    args = [command, "model", "--goals", "goals.csv", "--json"]
    if command == "evaluate":
        args += ["--no-scratch", "--no-plots", "--out", "out"]
    elif draw(st.booleans()):
        args += ["--out", "out", "--no-plots"]  # reach.gif: seconds per case
    name = "goals.csv/" if data is None else "goals.csv"
    return Case(args, {name: data, "adir/": None, "model": "nearest"}, f"goals-{mutation}")


# ---------------------------------------------------------------- URDF files
def _urdf(joints: list[dict[str, str]], links: list[str]) -> str:
    parts = ['<?xml version="1.0"?>', '<robot name="r">']
    parts += [f'  <link name="{link}"/>' for link in links]
    for j in joints:
        limit = j.get("limit", '<limit lower="-2" upper="2" velocity="1" effort="1"/>')
        parts.append(
            f'  <joint name="{j["name"]}" type="{j.get("type", "revolute")}">'
            f'<parent link="{j["parent"]}"/><child link="{j["child"]}"/>'
            f'<origin xyz="{j.get("xyz", "0 0 0.3")}" rpy="{j.get("rpy", "0 0 0")}"/>'
            f'<axis xyz="{j.get("axis", "0 1 0")}"/>{limit}</joint>'
        )
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


URDF_MUTATIONS = [
    "none",
    "text_xyz",
    "nan_xyz",
    "nan_limit",
    "text_limit",
    "inf_limit",
    "reversed_limit",
    "cycle",
    "self_loop",
    "missing_tip",
    "bad_type",
    "zero_axis",
    "truncated",
    "latin1",
    "entity_bomb",
    "deep_nesting",
    "empty",
    "not_xml",
    "huge_number",
    "directory",
    "no_robot",
    "two_parents",
    "fixed_only",
    "continuous",
    "prismatic",
]


@st.composite
def urdf_cases(draw: st.DrawFn) -> Case:
    """``reach --arm urdf:robot.urdf:base:tip`` with a chain of 1-3 joints, then mutated."""
    n = draw(st.integers(1, 3))
    links = ["base", *[f"l{i}" for i in range(1, n)], "tip"]
    joints = [{"name": f"j{i}", "parent": links[i], "child": links[i + 1]} for i in range(n)]
    mutation = draw(st.sampled_from(URDF_MUTATIONS))
    j = joints[draw(st.integers(0, n - 1))]
    edits = {
        "text_xyz": ("xyz", "a b c"),
        "nan_xyz": ("xyz", "0 nan 0"),
        "huge_number": ("xyz", "0 0 1e309"),
        "zero_axis": ("axis", "0 0 0"),
        "bad_type": ("type", "floating"),
        "continuous": ("type", "continuous"),
        "prismatic": ("type", "prismatic"),
        "nan_limit": ("limit", '<limit lower="nan" upper="1" velocity="1" effort="1"/>'),
        "text_limit": ("limit", '<limit lower="low" upper="1"/>'),
        "inf_limit": ("limit", '<limit lower="-inf" upper="inf"/>'),
        "reversed_limit": ("limit", '<limit lower="1" upper="-1"/>'),
    }
    if mutation in edits:
        key, value = edits[mutation]
        j[key] = value
    elif mutation == "cycle":
        joints.append({"name": "back", "parent": "tip", "child": links[max(0, n - 1)]})
        joints[0]["parent"] = "tip" if n > 1 else joints[0]["parent"]
        joints.append({"name": "loop", "parent": links[-1], "child": links[1 if n > 1 else 0]})
    elif mutation == "self_loop":
        j["parent"] = j["child"]
    elif mutation == "missing_tip":
        links = links[:-1]
    elif mutation == "two_parents":
        joints.append({"name": "dup", "parent": "base", "child": "tip"})
    elif mutation == "fixed_only":
        for joint in joints:
            joint["type"] = "fixed"
    text = _urdf(joints, links)
    if mutation == "no_robot":
        text = text.replace("<robot", "<robut").replace("</robot>", "</robut>")
    data: Any = text.encode()
    if mutation == "truncated":
        data = data[: draw(st.integers(0, len(data) - 1))]
    elif mutation == "latin1":
        data = data.replace(b'name="r"', 'name="r\u00e9"'.encode("latin-1"))
    elif mutation == "entity_bomb":
        bomb = (
            '<!DOCTYPE r [<!ENTITY a "aaaaaaaaaa">'
            + "".join(
                f'<!ENTITY {chr(98 + i)} "{("&" + chr(97 + i) + ";") * 10}">' for i in range(8)
            )
            + "]>"
        )
        data = data.replace(b"<robot", bomb.encode() + b"<robot", 1).replace(
            b'name="r"', b'name="&i;"', 1
        )
    elif mutation == "deep_nesting":
        data = data.replace(b"</robot>", b"<a>" * 100_000 + b"</a>" * 100_000 + b"</robot>")
    elif mutation == "empty":
        data = b""
    elif mutation == "not_xml":
        data = draw(st.binary(max_size=100))
    elif mutation == "directory":
        data = None
    goal = draw(st.sampled_from([["0.2", "0", "0.3"], ["0", "0.1", "0.5"], ["5", "5", "5"]]))
    args = [
        "reach",
        "--arm",
        "urdf:robot.urdf:base:tip",
        "--goal",
        *goal,
        "--updates",
        "2",
        "--rollouts",
        "3",
        "--no-plots",
        "--json",
    ]
    if draw(st.booleans()):
        args.append("--allow-unreachable")
    name = "robot.urdf/" if data is None else "robot.urdf"
    return Case(args, {name: data}, f"urdf-{mutation}")


# ---------------------------------------------------------------- model folders
JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats() | st.text(max_size=8),
    lambda children: (
        st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=5), children, max_size=3)
    ),
    max_leaves=8,
)
MODEL_MUTATIONS = [
    "none",
    "json_key_deleted",
    "json_value",
    "json_nested_value",
    "json_truncated",
    "json_latin1",
    "json_deep",
    "json_not_object",
    "format_version",
    "arm_escape",
    "arm_absolute",
    "arm_other",
    "kind_unknown",
    "array_list",
    "npz_truncated",
    "npz_random",
    "npz_empty",
    "npz_flip",
    "npz_nan",
    "npz_shape",
    "npz_dtype",
    "npz_object",
    "npz_extra",
    "npz_bomb",
    "npz_symlink",
    "json_symlink_dir",
    "npz_directory",
    "npz_big_header",
]


def _npz_bytes(arrays: dict[str, np.ndarray], allow_pickle: bool = False) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)  # type: ignore[arg-type]
    return buffer.getvalue()


def mutate_model(
    draw: st.DrawFn, document: dict[str, Any], arrays: dict[str, np.ndarray], npz: bytes
) -> tuple[str, Any, Any]:
    """One mutation of a model folder: (name, model.json content, model.npz content)."""
    mutation = draw(st.sampled_from(MODEL_MUTATIONS))
    document = json.loads(json.dumps(document))
    arrays = {k: v.copy() for k, v in arrays.items()}
    text: Any = None
    data: Any = npz
    name = draw(st.sampled_from(sorted(arrays)))
    if mutation == "json_key_deleted":
        del document[draw(st.sampled_from(sorted(document)))]
    elif mutation == "json_value":
        document[draw(st.sampled_from(sorted(document)))] = draw(JSON_VALUES)
    elif mutation == "json_nested_value":
        section = draw(st.sampled_from(["config", "reach_settings", "arrays"]))
        if isinstance(document.get(section), dict) and document[section]:
            key = draw(st.sampled_from(sorted(document[section])))
            document[section][key] = draw(JSON_VALUES)
    elif mutation == "format_version":
        document["format_version"] = draw(st.sampled_from([0, 2, True, "1", 1.0, -1, None]))
    elif mutation == "arm_escape":
        document["arm"] = "urdf:../../../etc/passwd:base:tip"
    elif mutation == "arm_absolute":
        document["arm"] = "urdf:/etc/passwd:base:tip"
    elif mutation == "arm_other":
        document["arm"] = draw(st.sampled_from(ARMS))
    elif mutation == "kind_unknown":
        document["kind"] = draw(st.sampled_from(["", "pickle", "nearest", "amortised", "servo"]))
    elif mutation == "array_list":
        document["arrays"][name]["shape"] = draw(st.sampled_from([[], [1], [10**12], [-1]]))
    elif mutation == "npz_nan":
        flat = arrays[name].reshape(-1)
        if flat.size and arrays[name].dtype.kind == "f":
            flat[draw(st.integers(0, flat.size - 1))] = draw(st.sampled_from([np.nan, np.inf]))
        data = _npz_bytes(arrays)
    elif mutation == "npz_shape":
        arrays[name] = arrays[name].reshape(-1)[: max(0, arrays[name].size - 1)]
        data = _npz_bytes(arrays)
    elif mutation == "npz_dtype":
        arrays[name] = arrays[name].astype(draw(st.sampled_from(["int8", "complex128", "U3"])))
        data = _npz_bytes(arrays)
    elif mutation == "npz_object":
        buffer = io.BytesIO()
        np.savez(buffer, **{**arrays, name: np.array([{"a": 1}, None], dtype=object)})
        data = buffer.getvalue()
    elif mutation == "npz_extra":
        data = _npz_bytes({**arrays, "extra": np.zeros(3)})
    elif mutation == "npz_bomb":
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
            for key in arrays:
                archive.writestr(f"{key}.npy", b"\x93NUMPY" + b"\0" * 20_000_000)
        data = buffer.getvalue()
    elif mutation == "npz_big_header":
        header = b"\x93NUMPY\x01\x00\xff\xff" + b" " * 65535
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w") as archive:
            for key in arrays:
                archive.writestr(f"{key}.npy", header)
        data = buffer.getvalue()
    elif mutation == "npz_truncated":
        data = npz[: draw(st.integers(0, len(npz) - 1))]
    elif mutation == "npz_random":
        data = draw(st.binary(min_size=1, max_size=400))
    elif mutation == "npz_empty":
        data = b""
    elif mutation == "npz_flip":
        index = draw(st.integers(0, len(npz) - 1))
        data = npz[:index] + bytes([npz[index] ^ 0xFF]) + npz[index + 1 :]
    elif mutation == "npz_symlink":
        data = ("symlink", "/etc/hostname")
    elif mutation == "npz_directory":
        data = None
    text = json.dumps(document, indent=1).encode()
    if mutation == "json_truncated":
        text = text[: draw(st.integers(0, len(text) - 1))]
    elif mutation == "json_latin1":
        text = text.replace(b'"format"', '"f\u00f6rmat"'.encode("latin-1"), 1)
    elif mutation == "json_deep":
        text = (
            b'{"format": "rtla-model", "format_version": 1, "kind": '
            + b"[" * 100_000
            + b"]" * 100_000
            + b"}"
        )
    elif mutation == "json_not_object":
        text = draw(st.sampled_from([b"[]", b"null", b"1", b'"rtla-model"']))
    elif mutation == "json_symlink_dir":
        text = ("symlink", ".")
    return mutation, text, data


@st.composite
def model_cases(
    draw: st.DrawFn, models: dict[str, tuple[dict[str, Any], dict[str, np.ndarray], bytes]]
) -> Case:
    """``predict`` (or ``evaluate``) on a mutated copy of a valid model folder."""
    kind = draw(st.sampled_from(sorted(models)))
    document, arrays, npz = models[kind]
    mutation, text, data = mutate_model(draw, document, arrays, npz)
    files = {"m/model.json": text, ("m/model.npz/" if data is None else "m/model.npz"): data}
    if draw(st.integers(0, 4)) == 0:
        args = ["evaluate", "m", "--n", "3", "--no-scratch", "--no-plots", "--out", "out", "--json"]
    else:
        args = ["predict", "m", "--goal", "0.4", "0.3", "--json"]
    return Case(args, files, f"model-{kind}-{mutation}")


# ---------------------------------------------------------------- stores
STORE_MUTATIONS = [
    "none",
    "truncated",
    "random",
    "empty",
    "flip",
    "drop_table",
    "wrong_types",
    "directory",
]


@st.composite
def store_cases(draw: st.DrawFn) -> Case:
    """``evaluate`` (which reads the store for its error map) on a mutated babble.sqlite."""
    mutation = draw(st.sampled_from(STORE_MUTATIONS))
    cut = draw(st.floats(0, 1))
    files = {"model": "nearest", "model/babble.sqlite": ("store", mutation, cut)}
    args = ["evaluate", "model", "--n", "3", "--no-scratch", "--out", "out", "--json"]
    return Case(args, files, f"store-{mutation}")


# ---------------------------------------------------------------- the harness
class CaseTimeout(BaseException):
    """A case ran longer than its time limit (a hang)."""


@dataclass
class Outcome:
    """What one case did."""

    code: int | str
    stdout: str
    stderr: str
    seconds: float
    written_outside: list[str]


def _snapshot(root: Path) -> dict[str, tuple[int, int]]:
    found = {}
    for path in root.rglob("*"):
        try:
            info = path.lstat()
        except OSError:
            continue
        if path.is_dir() and not path.is_symlink():
            continue  # a folder's time changes when a file comes and goes: files count
        found[str(path.relative_to(root))] = (info.st_mtime_ns, info.st_size)
    return found


def write_case(case: Case, workdir: Path, fixtures: dict[str, Path]) -> None:
    """Write the files of ``case`` into ``workdir`` (fixture folders are copied)."""
    for name, content in case.files.items():
        path = workdir / name.rstrip("/")
        path.parent.mkdir(parents=True, exist_ok=True)
        if name.endswith("/") or content is None:
            path.mkdir(parents=True, exist_ok=True)
        elif isinstance(content, str):
            shutil.copytree(fixtures[content], path, dirs_exist_ok=True)
        elif isinstance(content, tuple) and content[0] == "symlink":
            if path.exists() or path.is_symlink():
                path.unlink()
            path.symlink_to(content[1])
        elif isinstance(content, tuple) and content[0] == "store":
            _mutate_store(path, content[1], content[2])
        else:
            path.write_bytes(content)


def _mutate_store(path: Path, mutation: str, cut: float) -> None:
    import sqlite3

    if mutation == "none":
        return
    data = path.read_bytes()
    if mutation == "truncated":
        path.write_bytes(data[: int(cut * len(data))])
    elif mutation == "random":
        path.write_bytes(np.random.default_rng(int(cut * 1e6)).bytes(len(data)))
    elif mutation == "empty":
        path.write_bytes(b"")
    elif mutation == "flip":
        index = int(cut * (len(data) - 1))
        path.write_bytes(data[:index] + bytes([data[index] ^ 0xFF]) + data[index + 1 :])
    elif mutation in ("drop_table", "wrong_types"):
        with contextlib.closing(sqlite3.connect(path)) as connection:
            tables = [
                r[0]
                for r in connection.execute("select name from sqlite_master where type='table'")
            ]
            table = tables[int(cut * (len(tables) - 1))]
            if mutation == "drop_table":
                connection.execute(f"drop table {table}")
            else:
                columns = [r[1] for r in connection.execute(f"pragma table_info({table})")]
                for column in columns:
                    with contextlib.suppress(sqlite3.IntegrityError):
                        connection.execute(f"update {table} set {column} = 'x'")
            connection.commit()
    elif mutation == "directory":
        path.unlink()
        path.mkdir()


def run_case(
    args: list[str],
    workdir: Path,
    allowed: tuple[str, ...] = ("out",),
    timeout: float = CASE_TIMEOUT_S,
) -> Outcome:
    """Run ``rtla ARGS`` in-process in ``workdir``; a file that appears or changes in
    ``workdir`` outside the ``allowed`` folders is reported."""
    from rtla.cli import main

    before = _snapshot(workdir)
    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()

    def expire(signum: int, frame: Any) -> None:
        raise CaseTimeout

    previous = signal.signal(signal.SIGALRM, expire)
    started = time.perf_counter()
    code: int | str
    try:
        os.chdir(workdir)
        signal.setitimer(signal.ITIMER_REAL, timeout)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(list(args))
    except CaseTimeout:
        code = "hang"
    except BaseException as error:
        code = f"escaped {type(error).__name__}: {error}"[:300]
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        os.chdir(here)
    seconds = time.perf_counter() - started
    after = _snapshot(workdir)

    def permitted(name: str) -> bool:  # inside an --out, or a folder on the way to one
        return any(
            a == "." or name == a or name.startswith(a + "/") or a.startswith(name + "/")
            for a in allowed
        )

    changed = [
        name for name, stamp in after.items() if before.get(name) != stamp and not permitted(name)
    ]
    return Outcome(code, out.getvalue(), err.getvalue(), seconds, sorted(changed))


def allowed_outputs(args: list[str]) -> tuple[str, ...]:
    """The folders a run may write: its ``--out`` (and evaluate's default, MODEL/evaluation)."""
    allowed = []
    for i, token in enumerate(args[:-1]):
        if token == "--out":
            allowed.append(os.path.normpath(args[i + 1]))
    if args and args[0] == "evaluate" and "--out" not in args and len(args) > 1:
        allowed.append(os.path.join(args[1], "evaluation"))
    return tuple(a for a in allowed if a != "")


def violations(outcome: Outcome) -> list[str]:
    """What in ``outcome`` breaks the promise (empty: the case passed)."""
    found = []
    if outcome.code not in (0, 2):
        found.append(f"exit {outcome.code!r}")
    if "Traceback" in outcome.stderr or "Traceback" in outcome.stdout:
        found.append("traceback")
    if outcome.code == 2:
        lines = outcome.stderr.strip().splitlines()
        if len(lines) != 1 or not lines[0].startswith("rtla: error: "):
            found.append(f"{len(lines)} stderr lines with exit 2")
    if outcome.written_outside:
        found.append(f"wrote outside --out: {outcome.written_outside[:3]}")
    return found


def outcome_label(outcome: Outcome) -> str:
    """``exit 0``, ``exit 2`` or the first violation (for counts by outcome)."""
    problems = violations(outcome)
    return problems[0].split(":")[0] if problems else f"exit {outcome.code}"


#: A malformed store is read with mode=ro when it has a -wal file (a writer may be at
#: work), which lets SQLite make its -shm beside it; the store itself is never written.
STORE_PENDING = ("model/babble.sqlite-wal", "model/babble.sqlite-shm")
#: The amortised model folder the model-folder cases mutate.
AMORTISED = Path(__file__).parent / "data" / "amortised_v1" / "planar_posture_fixed"


def build_fixtures(root: Path) -> dict[str, Path]:
    """A small nearest-neighbour model folder (with its store) under ``root``, and the
    amortised one: the valid folders the cases start from."""
    from rtla.cli import main

    nearest = root / "nearest"
    options = ["--goals", "20", "--chunk-size", "20", "--backend", "serial", "--model"]
    arguments = ["babble", "--arm", ARM, *options, "nearest", "--out", str(nearest)]
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = main([*arguments, "--no-plots", "--json"])
    assert code == 0
    return {"nearest": nearest, "amortised": AMORTISED}

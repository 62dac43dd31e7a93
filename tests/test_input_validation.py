"""Validation at the boundary: goals files, model folders, --out, sizes, help (issue 12).

Each test names one promise of docs/reliability.md and checks it end to end through
``rtla.cli.main`` (exit code, the one stderr line) or the library call it rests on.
"""

from __future__ import annotations

import contextlib
import errno
import io
import json
import os
import shutil
import stat
import zipfile

import numpy as np
import pytest

from rtla.cli import main
from rtla.cli.goals_file import GoalsFile
from rtla.errors import ConfigurationError
from rtla.rtm import load_model, save_model

ARM = "planar:0.5,0.3,0.2"


def _run(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def _refused(*args) -> str:
    code, _, err = _run(*args)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("validation") / "model"
    code, _, err = _run(
        "babble",
        "--arm",
        ARM,
        "--goals",
        20,
        "--chunk-size",
        20,
        "--backend",
        "serial",
        "--model",
        "nearest",
        "--out",
        out,
        "--no-plots",
        "--json",
    )
    assert code == 0, err
    return out


@pytest.fixture
def model_copy(model_dir, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(model_dir, copy)
    return copy


# ------------------------------------------------------------------ goals files
def _goals(tmp_path, data: bytes):
    path = tmp_path / "goals.csv"
    path.write_bytes(data)
    return path


def test_goals_file_with_a_bom_blank_lines_and_crlf_reads_like_the_plain_one(tmp_path):
    plain = GoalsFile(_goals(tmp_path, b"x,y\n0.1,0.2\n0.3,-0.4\n"), 2, 3).read_all()[0]
    odd = GoalsFile(_goals(tmp_path, b"\xef\xbb\xbfx,y\r\n\r\n0.1,0.2\r\n\r\n0.3,-0.4\r\n"), 2, 3)
    np.testing.assert_array_equal(odd.read_all()[0], plain)
    np.testing.assert_array_equal(plain, [[0.1, 0.2], [0.3, -0.4]])


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"x,y\n0.1,0.2\n\n\n0.3,1_0\n", "line 5: y must be a finite number, got '1_0'"),
        (b"x,y\n0.1,0.2,0.3\n", "line 2: 3 cells, the header has 2"),
        (b"x,y,x\n0.1,0.2,0.1\n", "line 1: column x appears twice"),
        (b"x,y\n0.1,\xff\n", "line 2: not UTF-8 text"),
        (b"x,y\n" + b"1" * 200_000 + b",1\n", "not CSV"),
        (b"x,y\n0.1,nan\n", "y must be a finite number, got 'nan'"),
        (b"x,y\n\n0.1,\xd9\xa3\n", "line 3: y must be a finite number"),
        (b'x,y\n"0.1\n",0.2\n0.1,abc\n', "line 4: y must be a finite number, got 'abc'"),
    ],
)
def test_a_bad_goals_file_names_its_line(tmp_path, data, message):
    with pytest.raises(ConfigurationError, match=message.replace("(", r"\(")):
        GoalsFile(_goals(tmp_path, data), 2, 3).read_all()


def test_goals_in_chunks_equal_the_whole_file(tmp_path):
    rng = np.random.default_rng(3)
    table = rng.uniform(-0.5, 0.5, (1000, 2))
    lines = ["x,y"] + [f"{float(a)!r},{float(b)!r}" for a, b in table]
    lines.insert(500, "")  # a blank line in the middle of a chunk
    goals_file = GoalsFile(_goals(tmp_path, ("\n".join(lines) + "\n").encode()), 2, 3)
    chunks = [goals for goals, _ in goals_file.chunks(128)]
    assert [len(c) for c in chunks] == [128] * 7 + [104]
    np.testing.assert_array_equal(np.concatenate(chunks), table)


def test_a_directory_as_goals_says_so(model_dir, tmp_path):
    line = _refused("predict", model_dir, "--goals", tmp_path)
    assert line == f"rtla: error: goals file {tmp_path} is a directory, not a CSV file"


def test_evaluate_streams_a_goals_file_into_its_csv(model_dir, tmp_path):
    rng = np.random.default_rng(0)
    radius, angle = rng.uniform(0.2, 0.9, 300), rng.uniform(-3, 3, 300)
    goals = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    path = tmp_path / "goals.csv"
    path.write_text("x,y\n" + "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in goals) + "\n")
    code, stdout, err = _run(
        "evaluate",
        model_dir,
        "--goals",
        path,
        "--no-scratch",
        "--no-plots",
        "--out",
        tmp_path / "out",
        "--json",
    )
    assert code == 0, err
    written = np.loadtxt(tmp_path / "out" / "evaluation_goals.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(written[:, :2], goals)
    model = load_model(model_dir)
    expected = model.task(goals).evaluate(model.predict(goals))["distance"]
    np.testing.assert_allclose(written[:, -1], expected, rtol=1e-12)
    assert json.loads(stdout)["one_shot"]["median_distance_m"] == pytest.approx(
        float(np.median(expected)), rel=1e-12
    )


# ------------------------------------------------------------------ model folders
def test_an_empty_model_npz_is_exit_2_not_interrupted(model_copy):
    (model_copy / "model.npz").write_bytes(b"")
    assert "is empty (0 bytes)" in _refused("predict", model_copy, "--goal", 0.4, 0.3)


def test_random_bytes_in_model_npz_give_no_pickle_hint(model_copy):
    (model_copy / "model.npz").write_bytes(np.random.default_rng(0).bytes(4096))
    line = _refused("predict", model_copy, "--goal", 0.4, 0.3)
    assert "pickle" not in line and "not a readable model array file" in line


def test_a_decompression_bomb_is_refused_before_it_is_read(model_copy):
    with zipfile.ZipFile(model_copy / "model.npz", "w", zipfile.ZIP_DEFLATED) as archive:
        for name in ("points", "starts", "thetas"):
            archive.writestr(f"{name}.npy", b"\x93NUMPY" + b"\0" * 50_000_000)
    assert os.path.getsize(model_copy / "model.npz") < 1_000_000
    line = _refused("predict", model_copy, "--goal", 0.4, 0.3)
    assert "bytes in the archive" in line


def test_nan_weights_are_refused_at_load(model_copy):
    with np.load(model_copy / "model.npz") as data:
        arrays = {name: data[name] for name in data.files}
    arrays["thetas"][3, 1, 2] = np.nan
    np.savez(model_copy / "model.npz", **arrays)
    assert "holds NaN or inf" in _refused("predict", model_copy, "--goal", 0.4, 0.3)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(format_version=True), "format version True"),
        (lambda d: d.update(format_version=2), "format version 2"),
        (lambda d: d["arrays"]["points"].update(shape=[299, 2]), "bytes in the archive"),
        (lambda d: d["arrays"].pop("starts"), "but model.json lists"),
        (lambda d: d.update(config=[1, 2]), "entry 'config' must be a dict"),
        (lambda d: d["config"].update(k="many"), "does not describe a nearest model"),
        (lambda d: d.update(arm="urdf:../../../etc/passwd:base:tip"), "outside the model folder"),
        (lambda d: d.update(arm="urdf:/etc/passwd:base:tip"), "outside the model folder"),
        (lambda d: d["config"].update(n_examples=7), "config says 7 examples"),
    ],
)
def test_model_json_is_checked_against_the_npz(model_copy, edit, message):
    document = json.loads((model_copy / "model.json").read_text())
    edit(document)
    (model_copy / "model.json").write_text(json.dumps(document))
    assert message in _refused("predict", model_copy, "--goal", 0.4, 0.3)


def test_a_urdf_model_folder_is_self_contained_moved_and_read_only(tmp_path):
    from rtla.arms import arm_from_spec
    from rtla.rtm import NearestNeighbourRTM

    urdf = tmp_path / "source" / "two.urdf"
    urdf.parent.mkdir()
    urdf.write_text(
        '<robot name="two"><link name="base"/><link name="a"/><link name="tip"/>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="a"/>'
        '<axis xyz="0 0 1"/><limit lower="-2" upper="2"/></joint>'
        '<joint name="j2" type="revolute"><parent link="a"/><child link="tip"/>'
        '<origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2"/></joint>'
        "</robot>"
    )
    arm = arm_from_spec(f"urdf:{urdf}:base:tip")
    rng = np.random.default_rng(1)
    model = NearestNeighbourRTM(arm).fit(
        rng.uniform(-0.4, 0.4, (5, 3)), np.zeros(2), rng.normal(size=(5, 5, 2))
    )
    save_model(model, tmp_path / "folder")
    assert json.loads((tmp_path / "folder" / "model.json").read_text())["arm"] == (
        "urdf:arm.urdf:base:tip"
    )
    shutil.rmtree(tmp_path / "source")  # the original URDF is gone
    moved = tmp_path / "elsewhere" / "moved"
    shutil.move(tmp_path / "folder", moved)
    before = {p.name: p.stat().st_mtime_ns for p in moved.iterdir()}
    for path in (moved, *moved.iterdir()):
        path.chmod(stat.S_IREAD | stat.S_IEXEC if path.is_dir() else stat.S_IREAD)
    try:
        loaded = load_model(moved)
    finally:
        for path in (moved, *moved.iterdir()):
            path.chmod(stat.S_IRWXU)
    np.testing.assert_array_equal(loaded.thetas, model.thetas)
    loaded.check_compatible(arm)  # the copied URDF is the same arm as the original
    assert {p.name: p.stat().st_mtime_ns for p in moved.iterdir()} == before


def test_a_full_disk_leaves_no_temporary_model_file(model_dir, tmp_path, monkeypatch):
    model = load_model(model_dir)

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savez", full)
    with pytest.raises(OSError):
        save_model(model, tmp_path / "full")
    assert sorted(p.name for p in (tmp_path / "full").iterdir()) == []


# ------------------------------------------------------------------ flags
def test_out_that_is_empty_is_refused(model_dir, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _refused("predict", model_dir, "--goal", 0.4, 0.3, "--out", "") == (
        "rtla: error: --out must name a path, got ''"
    )
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("args", "flag"),
    [
        (["reach", "--arm", ARM, "--goal", 0.4, 0.3, "--updates", 10**12], "--updates"),
        (["reach", "--arm", ARM, "--goal", 0.4, 0.3, "--rollouts", 10**12], "--rollouts"),
        (["reach", "--arm", ARM, "--goal", 0.4, 0.3, "--basis", 10**12], "--basis"),
        (["evaluate", "MODEL", "--n", 10**12], "--n"),
        (["reach", "--arm", ARM, "--goal", 0.4, 0.3, "--control-rate", 1e20], "--control-rate"),
        (
            ["reach", "--arm", ARM, "--goal", 0.4, 0.3, "--duration", 100, "--control-rate", 1e6],
            "samples: too many",
        ),
    ],
)
def test_sizes_that_cannot_be_allocated_are_refused_first(model_dir, args, flag):
    args = [model_dir if a == "MODEL" else a for a in args]
    line = _refused(*args)  # one line: refused before the progress bar
    assert flag in line


def test_help_shows_no_bool_metavar():
    code, stdout, _ = _run("predict", "--help")
    assert code == 0 and "--allow-unreachable" in stdout and "<bool>" not in stdout


def test_a_runtime_warning_is_one_line_without_source(model_dir, monkeypatch):
    import warnings

    from rtla import predict as predict_module

    real = predict_module.predict_reaches

    def noisy(*args, **kwargs):
        warnings.warn("overflow encountered in multiply", RuntimeWarning, stacklevel=1)
        return real(*args, **kwargs)

    monkeypatch.setattr(predict_module, "predict_reaches", noisy)
    code, _, err = _run("predict", model_dir, "--goal", 0.4, 0.3, "--json")
    assert code == 0
    assert err.strip().splitlines() == ["rtla: warning: overflow encountered in multiply"]


def test_no_more_local_workers_than_chunks(tmp_path):
    code, stdout, err = _run(
        "babble",
        "--arm",
        ARM,
        "--goals",
        20,
        "--chunk-size",
        10,
        "--backend",
        "local",
        "--workers",
        48,
        "--model",
        "nearest",
        "--out",
        tmp_path / "m",
        "--no-plots",
        "--json",
    )
    assert code == 0, err
    assert json.loads(stdout)["workers"] == 2  # two chunks

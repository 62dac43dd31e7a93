"""Faults and concurrency (issue 12): signals at random moments, two writers, a full disk,
an empty store, read-only model folders, cyclic URDFs.

Every ``rtla`` run here is a subprocess in its own session, so that everything it
started shares its process group: after a kill no process of that group may survive
(``process_groups.group_members`` scans /proc). The moments of the signals are drawn from a seeded
generator (after the run has written its store, so they fall inside the babbling).
The result of an interrupted and resumed run is compared with an uninterrupted one:
every stored number, bit for bit (the timing columns aside).
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from process_groups import assert_no_survivor
from rtla.babbling import BabbleConfig, run_babble
from rtla.errors import ConfigurationError
from rtla.store import STORE_NAME, BabbleStore, StoreLock

SRC = Path(__file__).resolve().parents[1] / "src"
ENV = {**os.environ, "PYTHONPATH": str(SRC), "OMP_NUM_THREADS": "1"}
#: A babble long enough to be interrupted three times (120 chunks of 10 tasks).
GOALS = 1200
BABBLE = [
    "babble",
    "--arm",
    "planar:1,1",
    "--goals",
    str(GOALS),
    "--chunk-size",
    "10",
    "--updates",
    "60",
    "--model",
    "nearest",
    "--no-plots",
    "--workers",
    "2",
]
LINUX = sys.platform.startswith("linux")
pytestmark = pytest.mark.skipif(not LINUX, reason="signals and /proc: Linux only")


def _start(args: list[str], **options) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "rtla", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        start_new_session=True,
        **options,
    )


def _rtla(args: list[str], timeout: float = 120, **options) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rtla", *args],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=timeout,
        **options,
    )


def _tasks_done(path: Path) -> int:
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=1) as connection:
            return int(connection.execute("SELECT COUNT(*) FROM tasks").fetchone()[0])
    except sqlite3.Error:
        return 0


def _wait_for_progress(process: subprocess.Popen, store: Path, beyond: int) -> None:
    """Return once the store holds more than ``beyond`` tasks (or the run has ended)."""
    deadline = time.monotonic() + 120
    while _tasks_done(store) <= beyond and process.poll() is None:
        assert time.monotonic() < deadline, "the run made no progress"
        time.sleep(0.02)


def store_content(path: Path) -> dict:
    """Everything a store holds but the wall times: the tables, row by row."""
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as connection:
        rows = {
            table: connection.execute(f"SELECT * FROM {table} ORDER BY 1, 2").fetchall()
            for table in ("tasks", "hindsight", "meta")
        }
        rows["chunks"] = connection.execute("SELECT chunk, n_tasks FROM chunks").fetchall()
        rows["rounds"] = [
            (index, _untimed(json.loads(value)))
            for index, value in connection.execute("SELECT * FROM rounds ORDER BY 1")
        ]
    return rows


def _untimed(value):
    """``value`` without the keys that hold times (wall times, creation dates)."""
    if isinstance(value, dict):
        return {
            k: _untimed(v) for k, v in value.items() if not (k.endswith("time_s") or k == "created")
        }
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


def model_content(folder: Path) -> tuple[dict, dict]:
    """A model folder's arrays (raw bytes) and its model.json without times (and without
    ``resumed_tasks``, which says how the run went, not what it made)."""
    with np.load(folder / "model.npz", allow_pickle=False) as data:
        arrays = {name: (data[name].dtype.str, data[name].tobytes()) for name in data.files}
    document = _untimed(json.loads((folder / "model.json").read_text()))
    document["training_data"].pop("resumed_tasks")
    return arrays, document


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted run of BABBLE."""
    out = tmp_path_factory.mktemp("reference") / "run"
    done = _rtla([*BABBLE, "--out", str(out)])
    assert done.returncode == 0, done.stderr
    return out


def test_sigint_sigterm_sigkill_at_random_moments_then_resume_equals_an_uninterrupted_run(
    tmp_path, reference
):
    rng = np.random.default_rng(12)
    out = tmp_path / "run"
    store = out / STORE_NAME
    done = 0
    # The moments are drawn as numbers of stored tasks (one in each of three windows over
    # the first 60 % of the run), then a short random delay: a fast machine cannot finish
    # the run before the last signal, a slow one still gets it mid-chunk.
    windows = ((0.05, 0.2), (0.25, 0.4), (0.45, 0.6))
    moments = [int(rng.uniform(low, high) * GOALS) for low, high in windows]
    signals = ("SIGINT to the group (Ctrl-C)", "SIGTERM", "SIGKILL")
    for how, moment in zip(signals, moments, strict=True):
        process = _start([*BABBLE, "--out", str(out), "--resume"])
        _wait_for_progress(process, store, max(done, moment))
        time.sleep(float(rng.uniform(0.0, 0.05)))
        if how.startswith("SIGINT"):
            os.killpg(process.pid, signal.SIGINT)
        else:
            process.send_signal(getattr(signal, how))
        _, stderr = process.communicate(timeout=60)
        assert_no_survivor(process.pid)
        assert process.returncode != 0, f"the run ended before {how}"
        done = _tasks_done(store)
        assert 0 < done < GOALS and done % 10 == 0  # whole chunks only
        if how == "SIGKILL":
            assert process.returncode == -signal.SIGKILL
            continue
        code = 130 if how.startswith("SIGINT") else 143
        assert process.returncode == code
        lines = stderr.strip().splitlines()
        message = lines[-1]
        assert "Traceback" not in stderr
        assert message.startswith("rtla: error: interrupted")
        assert f"{done} of {GOALS} tasks kept in {store}" in message
        assert "--resume" in message
    finished = _rtla([*BABBLE, "--out", str(out), "--resume", "--json"])
    assert finished.returncode == 0, finished.stderr
    assert json.loads(finished.stdout)["resumed_tasks"] == done
    assert store_content(store) == store_content(reference / STORE_NAME)
    assert model_content(out) == model_content(reference)


def test_a_second_writer_is_refused_with_one_line_naming_the_first(tmp_path):
    out = tmp_path / "run"
    longer = [*BABBLE[:4], str(10 * GOALS), *BABBLE[5:]]  # still running when the second ends
    first = _start([*longer, "--out", str(out)])
    try:
        _wait_for_progress(first, out / STORE_NAME, 0)
        for extra in (["--resume"], []):
            second = _rtla([*longer, "--out", str(out), *extra], timeout=60)
            assert first.poll() is None, "the first run ended too soon"
            assert second.returncode == 2, second.stderr
            lines = second.stderr.strip().splitlines()
            assert len(lines) == 1 and "Traceback" not in second.stderr
            assert f"{out / STORE_NAME} is in use by another rtla run" in lines[0]
            assert f"process {first.pid} " in lines[0]
    finally:
        first.send_signal(signal.SIGKILL)
        first.communicate(timeout=60)
    assert_no_survivor(first.pid)
    # The kernel released the dead writer's lock (a resume would take it).
    StoreLock(out / STORE_NAME).acquire().release()


def _file_size_limit(limit: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def test_a_full_disk_is_one_line_and_exit_2_and_the_store_resumes(tmp_path, reference):
    out = tmp_path / "run"
    store = out / STORE_NAME
    # Files may not grow beyond 160 kB: the store fills up part way through.
    full = _rtla([*BABBLE, "--out", str(out)], preexec_fn=_file_size_limit(160_000))
    assert full.returncode == 2, full.stderr
    lines = full.stderr.strip().splitlines()
    assert "Traceback" not in full.stderr
    assert lines[-1].startswith("rtla: error: ")
    assert "cannot write the babbling store" in lines[-1] and "--resume" in lines[-1]
    done = _tasks_done(store)
    assert 0 < done < GOALS and done % 10 == 0
    assert f"{done} of {GOALS} tasks kept" in lines[-1]
    with BabbleStore.open(store) as opened:  # intact: every kept chunk complete
        assert opened.n_tasks() == 10 * len(opened.completed_chunks())
    resumed = _rtla([*BABBLE, "--out", str(out), "--resume"])
    assert resumed.returncode == 0, resumed.stderr
    assert store_content(store) == store_content(reference / STORE_NAME)


SMALL = BabbleConfig(arm="planar:1,1", goals=8, chunk_size=4, hindsight=1)


@pytest.mark.parametrize("trace", ["empty file", "schema only", "meta without a run"])
@pytest.mark.parametrize("resume", [False, True])
def test_a_run_killed_as_its_store_appeared_can_start_again_or_resume(tmp_path, trace, resume):
    out = tmp_path / "run"
    out.mkdir()
    path = out / STORE_NAME
    if trace == "empty file":
        path.touch()
    else:
        with sqlite3.connect(path) as connection:
            connection.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
            if trace == "meta without a run":
                connection.execute("INSERT INTO meta VALUES ('format_version', '1')")
    summary = run_babble(SMALL, out, backend="serial", resume=resume, model_kind="nearest")
    assert summary["n_tasks"] == 8 and summary["resumed_tasks"] == 0
    reference = tmp_path / "reference"
    run_babble(SMALL, reference, backend="serial", model_kind="nearest")
    assert store_content(path) == store_content(reference / STORE_NAME)


def test_another_programs_database_is_never_replaced(tmp_path):
    path = tmp_path / STORE_NAME
    with sqlite3.connect(path) as connection:
        connection.execute("CREATE TABLE results (value REAL)")
    before = path.read_bytes()
    for resume in (False, True):
        with pytest.raises(ConfigurationError, match="is not a babbling store"):
            run_babble(SMALL, tmp_path, backend="serial", resume=resume, model_kind="nearest")
    assert path.read_bytes() == before


def test_store_creation_is_atomic(tmp_path, monkeypatch):
    """A creation that fails before its rename leaves no store (and no lock held)."""
    from rtla.store import database

    def fail(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(database.os, "replace", fail)
    with pytest.raises(KeyboardInterrupt):
        run_babble(SMALL, tmp_path, backend="serial", model_kind="nearest")
    assert not (tmp_path / STORE_NAME).exists()
    monkeypatch.undo()
    assert run_babble(SMALL, tmp_path, backend="serial", model_kind="nearest")["n_tasks"] == 8


def test_workers_beyond_the_chunks_are_not_started(tmp_path):
    summary = run_babble(SMALL, tmp_path, backend="local", workers=48, model_kind="nearest")
    assert summary["workers"] == 2  # 8 goals in chunks of 4


def _read_only_view(folder: Path) -> list[str] | None:
    """A command prefix that runs its command with ``folder`` mounted read-only (a bind
    mount in a private mount namespace: root ignores file modes), or None if this
    machine cannot (not root, no ``unshare``)."""
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        return None
    script = 'mount --bind "$0" "$0" && mount -o remount,bind,ro "$0" "$0" && exec "$@"'
    prefix = ["unshare", "--mount", "sh", "-c", script, str(folder)]
    probe = subprocess.run([*prefix, "touch", str(folder / "probe")], capture_output=True)
    if probe.returncode == 0 or (folder / "probe").exists():
        return None
    return prefix


def test_evaluate_reads_a_read_only_model_folder_without_changing_it(tmp_path, reference):
    folder = tmp_path / "model"
    shutil.copytree(reference, folder)
    prefix = _read_only_view(folder)
    if prefix is None:
        pytest.skip("cannot mount a read-only view here (needs root and unshare)")
    before = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    where = tmp_path / "results"
    command = ["evaluate", str(folder), "--n", "20", "--out", str(where), "--json"]
    done = subprocess.run(
        [*prefix, sys.executable, "-m", "rtla", *command],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert (where / "error_map.png").is_file()  # the figure that reads the store
    after = {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    assert after == before  # nothing written, no journal


def test_evaluate_leaves_an_empty_store_file_empty(tmp_path, reference, capsys):
    from rtla.cli import main

    folder = tmp_path / "model"
    folder.mkdir()
    for name in ("model.npz", "model.json"):
        shutil.copy(reference / name, folder / name)
    (folder / STORE_NAME).touch()  # the trace of a run killed as its store appeared
    assert main(["evaluate", str(folder), "--n", "10", "--out", str(tmp_path / "e")]) == 0
    assert (tmp_path / "e" / "error_map.png").is_file()
    assert (folder / STORE_NAME).stat().st_size == 0
    assert sorted(p.name for p in folder.iterdir()) == [STORE_NAME, "model.json", "model.npz"]


CYCLIC_URDF = """<robot name="cyclic">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="ab" type="revolute"><parent link="a"/><child link="b"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="ba" type="revolute"><parent link="b"/><child link="a"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


def test_a_cyclic_urdf_is_refused_not_looped_over(tmp_path, reference):
    urdf = tmp_path / "cyclic.urdf"
    urdf.write_text(CYCLIC_URDF)
    reach = _rtla(["reach", "--arm", f"urdf:{urdf}:c:a", "--goal", "0.1", "0.1", "0.1"], 60)
    assert reach.returncode == 2 and "form a cycle" in reach.stderr
    model = tmp_path / "model"
    shutil.copytree(reference, model)
    document = json.loads((model / "model.json").read_text())
    document["arm"] = f"urdf:{urdf}:c:a"
    (model / "model.json").write_text(json.dumps(document))
    predict = _rtla(["predict", str(model), "--goal", "0.1", "0.1", "0.1"], 60)
    assert predict.returncode == 2, predict.stderr
    assert len(predict.stderr.strip().splitlines()) == 1 and "Traceback" not in predict.stderr


TRAIN = textwrap.dedent(
    """
    import sys, numpy as np
    from rtla.arms import arm_from_spec
    from rtla.rtm import AmortisedRTM
    arm = arm_from_spec("planar:1,1")
    def progress(step, steps, record):
        print(step, flush=True)
    model = AmortisedRTM(arm, steps=300, hidden=16, batch=32, validation_goals=4,
                         eval_every=1)
    model.fit(seed=3, progress=progress, checkpoint=sys.argv[1] if sys.argv[1] else None)
    np.savez(sys.argv[2], **model.arrays())
    """
)


def _train(checkpoint: str, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", TRAIN, checkpoint, str(out)],
        stdout=subprocess.PIPE,
        text=True,
        env=ENV,
        start_new_session=True,
    )


def test_an_interrupted_training_resumes_from_its_checkpoint_and_ends_bit_identical(tmp_path):
    rng = np.random.default_rng(9)
    reference = tmp_path / "reference.npz"
    assert _train("", reference).wait(timeout=120) == 0
    checkpoint = tmp_path / "checkpoint.npz"
    result = tmp_path / "resumed.npz"
    first_steps = []
    for signum in (signal.SIGKILL, signal.SIGTERM):
        process = _train(str(checkpoint), result)
        assert process.stdout is not None
        steps = [int(process.stdout.readline())]
        first_steps.append(steps[0])
        kill_after = steps[0] + int(rng.integers(30, 100))  # a random step past a checkpoint
        while not checkpoint.exists() or steps[-1] < kill_after:
            steps.append(int(process.stdout.readline()))
        process.send_signal(signum)
        steps += [int(line) for line in process.stdout.read().split()]
        assert process.wait(timeout=60) == -signum
        assert_no_survivor(process.pid)
        from rtla.rtm.amortised.checkpoint import saved_step

        saved = saved_step(checkpoint)
        assert saved is not None and steps[-1] - saved <= 30  # at most 10 % repeated
    finished = _train(str(checkpoint), result)
    assert finished.stdout is not None
    resumed_at = int(finished.stdout.readline())
    assert finished.wait(timeout=120) == 0
    assert first_steps[0] == 1 and first_steps[1] > 1 and resumed_at > first_steps[1]
    with np.load(reference) as a, np.load(result) as b:
        assert a.files == b.files
        for name in a.files:
            assert a[name].tobytes() == b[name].tobytes(), name


def test_an_interrupted_babble_resumes_its_training_from_the_checkpoint(tmp_path, monkeypatch):
    """``rtla babble``'s amortised training: interrupted right after its third checkpoint,
    ``--resume`` continues from it (not from step 1) and saves the same model."""
    from rtla.babbling.run import CHECKPOINT_NAME
    from rtla.cli.babble_interrupt import kept
    from rtla.rtm.amortised import checkpoint

    steps = 20  # a checkpoint every 2 steps
    reference = tmp_path / "reference"
    run_babble(SMALL, reference, backend="serial", train_steps=steps)
    save, saved = checkpoint.TrainingCheckpoint.save, []

    def save_then_stop(self, step, *args):
        save(self, step, *args)
        saved.append(step)
        if len(saved) == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(checkpoint.TrainingCheckpoint, "save", save_then_stop)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        run_babble(SMALL, out, backend="serial", train_steps=steps)
    assert saved == [2, 4, 6] and checkpoint.saved_step(out / CHECKPOINT_NAME) == 6
    said = kept(out, 8)
    assert said is not None and "8 of 8 tasks kept" in said and "training at step 6" in said
    saved.clear()

    def save_and_note(self, step, *args):
        save(self, step, *args)
        saved.append(step)

    monkeypatch.setattr(checkpoint.TrainingCheckpoint, "save", save_and_note)
    restored = checkpoint.TrainingCheckpoint.restore
    resumed_at = []

    def spy(self, *args):
        resumed_at.append(restored(self, *args)[0])
        return resumed_at[-1], 0.0

    monkeypatch.setattr(checkpoint.TrainingCheckpoint, "restore", spy)
    run_babble(SMALL, out, backend="serial", resume=True, train_steps=steps)
    assert resumed_at == [6] and saved[0] == 8  # continued, not started again
    assert not (out / CHECKPOINT_NAME).exists()  # removed once the model was saved
    assert model_content(out) == model_content(reference)


def test_a_signal_whose_exception_was_swallowed_still_stops_the_command():
    from rtla import interrupts

    with interrupts.handle_signals():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler raises here
        except interrupts.Interrupted:
            pass  # swallowed, as a finaliser or a catch-all would
        else:
            pytest.fail("SIGTERM did not raise")
        with pytest.raises(interrupts.Interrupted) as raised:
            interrupts.check()  # the next progress report
        assert raised.value.signum == signal.SIGTERM
    interrupts.check()  # the command has returned: nothing to stop
    assert interrupts.received() is None

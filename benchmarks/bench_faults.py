"""Faults, nightly style: ``rtla babble`` killed at random moments until it finishes.

Each cycle babbles one small run (planar 2-DOF, 400 tasks in 40 chunks, nearest model,
2 local workers) into a fresh folder, and kills it again and again with a signal drawn
at random (SIGINT to the whole process group as Ctrl-C does, SIGTERM, SIGKILL) at a
moment drawn at random from its start (so during start-up, store creation, babbling,
fitting and saving alike), each time resuming with ``--resume``, until a run ends by
itself. Counted: processes of the run's process group alive 10 s after its end
(orphans), runs that printed a traceback, interrupted runs whose exit code or line was
wrong (130 / 143 and ``rtla: error: interrupted ...``), and finished runs whose store
or model differ from an uninterrupted run's (every stored number, wall times aside).
The cost of the amortised training's checkpoints is measured alongside (the time to
save and restore one, for the default network, and its share of a default training).

Run from the repository root::

    .venv/bin/python benchmarks/bench_faults.py [--cycles 5] [--seed 0]

(about 30 s a cycle on 2 idle cores). Writes ``benchmarks/results/faults.json`` and
``faults.md``.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import signal  # noqa: E402
import sqlite3  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections import Counter  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from _report import machine_description, write_report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
BABBLE = [
    *("babble", "--arm", "planar:1,1", "--goals", "400", "--chunk-size", "10"),
    *("--updates", "60", "--model", "nearest", "--no-plots", "--workers", "2"),
]
SIGNALS = ("SIGINT", "SIGTERM", "SIGKILL")
#: The first runs that went wrong (signal, exit code, last line of stderr).
EXAMPLES: list[dict[str, Any]] = []


def group_members(pgid: int) -> list[int]:
    """Live processes of process group ``pgid``."""
    members = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2 :].split()
            if int(fields[2]) == pgid and fields[0] != "Z":
                members.append(int(entry.name))
    return members


def survivors(pgid: int, within_s: float = 10.0) -> list[int]:
    deadline = time.monotonic() + within_s
    while (left := group_members(pgid)) and time.monotonic() < deadline:
        time.sleep(0.05)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    return left


def content(out: Path) -> Any:
    """The store's tables without wall times, and the model's arrays."""
    with sqlite3.connect(f"file:{out / 'babble.sqlite'}?mode=ro", uri=True) as connection:
        tables = [
            connection.execute(f"SELECT * FROM {table} ORDER BY 1, 2").fetchall()
            for table in ("tasks", "hindsight", "meta")
        ]
    with np.load(out / "model.npz", allow_pickle=False) as data:
        tables.append({name: data[name].tobytes() for name in data.files})
    return tables


def rtla(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "rtla", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        start_new_session=True,
    )


def cycle(out: Path, reference: Any, rng: np.random.Generator, tally: Counter) -> None:
    """Kill, resume, ... until a run finishes; count what went wrong."""
    while True:
        process = rtla([*BABBLE, "--out", str(out), "--resume"])
        name = SIGNALS[int(rng.integers(len(SIGNALS)))]
        try:
            process.wait(timeout=float(rng.uniform(0.5, 8.0)))
        except subprocess.TimeoutExpired:
            if name == "SIGINT":
                os.killpg(process.pid, signal.SIGINT)
            else:
                process.send_signal(getattr(signal, name))
        _, stderr = process.communicate(timeout=120)
        tally["orphans"] += len(survivors(process.pid))
        tally["tracebacks"] += "Traceback" in stderr
        code = process.returncode
        line = stderr.strip().splitlines()[-1] if stderr.strip() else ""
        if code == 0:
            tally["finished runs"] += 1
            tally["results differing from the uninterrupted run"] += content(out) != reference
            return
        tally[f"runs ended by {name}"] += 1
        expected = {"SIGINT": 130, "SIGTERM": 143, "SIGKILL": -signal.SIGKILL}[name]
        wrong = code != expected or (name != "SIGKILL" and "rtla: error: interrupted" not in line)
        tally["interrupted runs with a wrong exit code or line"] += wrong
        if (wrong or "Traceback" in stderr) and len(EXAMPLES) < 10:
            EXAMPLES.append({"signal": name, "exit_code": code, "last_line": line[-300:]})


def checkpoint_cost() -> dict[str, float]:
    """Save and restore times of one checkpoint of the default amortised network."""
    from rtla.rtm.amortised import AmortisedSettings
    from rtla.rtm.amortised.checkpoint import TrainingCheckpoint, interval
    from rtla.rtm.amortised.network import MLP, Adam

    settings = AmortisedSettings()
    rng = np.random.default_rng(0)
    sizes = [5, *[settings.hidden] * settings.layers, settings.heads * 3]  # 3-joint arm
    net = MLP.initialise(sizes, rng, output_scale=0.5)
    optimiser = Adam(net.weights)
    history = {"step": [float(s) for s in range(25)], "success": [0.5] * 25}
    with tempfile.TemporaryDirectory() as folder:
        saver = TrainingCheckpoint(Path(folder) / "checkpoint.npz", {"run": 1})
        started = time.perf_counter()
        for step in range(20):
            saver.save(step, net, optimiser, rng, history, 1.0)
        save_s = (time.perf_counter() - started) / 20
        size = (Path(folder) / "checkpoint.npz").stat().st_size
        started = time.perf_counter()
        for _ in range(20):
            saver.restore(net, optimiser, rng, history)
        restore_s = (time.perf_counter() - started) / 20
    return {
        "parameters": float(sum(w.size for w in net.weights)),
        "file_mb": size / 1e6,
        "save_ms": 1e3 * save_s,
        "restore_ms": 1e3 * restore_s,
        "checkpoints_per_training": settings.steps / interval(settings.steps),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    load_before = os.getloadavg()[0]
    started = time.perf_counter()
    tally: Counter = Counter()
    with tempfile.TemporaryDirectory() as folder:
        reference_dir = Path(folder) / "reference"
        done = subprocess.run(
            [sys.executable, "-m", "rtla", *BABBLE, "--out", str(reference_dir)],
            capture_output=True,
            env=ENV,
        )
        assert done.returncode == 0, done.stderr
        reference = content(reference_dir)
        for index in range(args.cycles):
            cycle(Path(folder) / f"cycle{index}", reference, rng, tally)
            print(f"cycle {index + 1}/{args.cycles}: {dict(tally)}", flush=True)
    cost = checkpoint_cost()
    report = {
        "machine": machine_description(),
        "load_average_1min": {"before": load_before, "after": os.getloadavg()[0]},
        "command": " ".join(["benchmarks/bench_faults.py", *sys.argv[1:]]),
        "cycles": args.cycles,
        "seed": args.seed,
        "wall_time_s": time.perf_counter() - started,
        "counts": dict(tally),
        "wrong_runs": EXAMPLES,
        "checkpoint": cost,
    }
    rows = "\n".join(f"| {key} | {value} |" for key, value in sorted(tally.items()))
    markdown = (
        "# Faults: rtla babble killed at random moments until it finishes\n\n"
        f"`{report['command']}` on {report['machine']}, 1-min load "
        f"{load_before:.1f} before, {report['load_average_1min']['after']:.1f} after; "
        f"{args.cycles} cycles in {report['wall_time_s']:.0f} s.\n\n"
        "| count | value |\n|---|---|\n"
        f"{rows}\n\n"
        "One checkpoint of the default amortised network "
        f"({cost['parameters']:.0f} weights, {cost['file_mb']:.2f} MB): "
        f"save {cost['save_ms']:.1f} ms, restore {cost['restore_ms']:.1f} ms, "
        f"{cost['checkpoints_per_training']:.0f} per training.\n"
    )
    write_report("faults", report, markdown)


if __name__ == "__main__":
    main()

"""Goals files streamed: peak memory and time of `rtla evaluate/predict --goals`.

Run from the repository root::

    .venv/bin/python benchmarks/bench_goals_io.py [--evaluate-rows 500000,1000000,5000000]
        [--predict-rows 1000,4000,8000] [--predict-json-rows 10000,100000,1000000,5000000]
        [--keep]

Trains a small nearest-neighbour model (planar 3-link arm, 60 babbled goals), writes
goals files of the given sizes (x, y uniform over the reachable set), runs each
command as a child process and reads its peak resident memory from ``os.wait4`` (the
child's own ``ru_maxrss``), its CPU time and its wall time, with the load average
before each run. ``evaluate`` runs ``--json`` to /dev/null, ``--out`` a fresh folder,
``--no-scratch --no-plots`` (one-shot: the solve from scratch is PI^BB per goal, which
the file size does not change). ``predict`` runs two ways: ``--predict-rows`` with
``--out`` a fresh folder (one trajectory CSV per goal, ``predictions.json``) and
``--no-plots`` (the animations of the first 8 goals are a fixed cost), and
``--predict-json-rows`` with ``--json`` to /dev/null only (no per-goal files: at 5
million rows ``--out`` would write 5 million CSV files, some 110 GB). The file is
streamed 1,024 goals at a time and the execution stage of each chunk is vectorised
(:func:`rtla.execute.batch.executable_reaches`).
``--keep`` keeps the runs of results/goals_io.json that this run does not repeat.
Targets (issue 12): peak <= 1 GB at 5 million rows, time linear in the rows.
Writes ``benchmarks/results/goals_io.json`` and ``goals_io.md``.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from _report import machine_description, write_report  # noqa: E402

ARM = "planar:0.5,0.3,0.2"
SOURCE = Path(__file__).resolve().parents[1] / "src"


def rtla_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "rtla", *args]


def child_env() -> dict[str, str]:
    path = os.environ.get("PYTHONPATH", "")
    return dict(os.environ, PYTHONPATH=f"{SOURCE}{os.pathsep}{path}" if path else str(SOURCE))


def measured(command: list[str]) -> dict[str, float]:
    """Wall time and peak RSS of one child process (its own, from ``wait4``)."""
    started = time.perf_counter()
    with open(os.devnull, "w") as sink:
        child = subprocess.Popen(command, stdout=sink, stderr=subprocess.PIPE, env=child_env())
        stderr = child.stderr.read() if child.stderr else b""
        _, status, usage = os.wait4(child.pid, 0)
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise RuntimeError(f"{command} failed: {stderr.decode()[-2000:]}")
    return {
        "wall_s": time.perf_counter() - started,
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "peak_rss_mb": usage.ru_maxrss / 1024,
    }


def write_goals(path: Path, rows: int, seed: int = 0) -> float:
    """A goals file of ``rows`` goals; returns its size in MB."""
    rng = np.random.default_rng(seed)
    with path.open("w") as handle:
        handle.write("x,y\n")
        for first in range(0, rows, 500_000):
            n = min(500_000, rows - first)
            radius = 0.95 * np.sqrt(rng.uniform(0.01, 1.0, n))
            angle = rng.uniform(-np.pi, np.pi, n)
            table = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
            np.savetxt(handle, table, delimiter=",", fmt="%.6f")
    return path.stat().st_size / 1e6


def linearity(rows: list[int], seconds: list[float]) -> float:
    """Time per row of the largest run over that of the smallest (1: linear)."""
    return (seconds[-1] / rows[-1]) / (seconds[0] / rows[0])


#: How each kind of run is shown: the command and what it writes.
MODES = {
    ("evaluate", True): "evaluate (`--out`, `--json`)",
    ("predict", True): "predict (`--out`, `--json`)",
    ("predict", False): "predict (`--json` only)",
}


def mode_of(run: dict) -> tuple[str, bool]:
    """``(command, writes --out)`` of a run (older results all wrote ``--out``)."""
    return run["command"], bool(run.get("out", True))


def markdown(report: dict) -> str:
    lines = [
        "# Goals files",
        "",
        f"Peak resident memory, CPU and wall time of one child process per run, on "
        f"{report['machine']} (the machine is shared: the load average before each run "
        "is in the table, times are upper bounds). Target: peak <= 1 GB at 5 million "
        "rows, time linear in the rows.",
        "",
        "| command | rows | file MB | peak RSS MB | wall s | CPU s | CPU us per row | load |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for run in report["runs"]:
        lines.append(
            f"| {MODES[mode_of(run)]} | {run['rows']:,} | {run['file_mb']:.1f} | "
            f"{run['peak_rss_mb']:.0f} | {run['wall_s']:.1f} | {run['cpu_s']:.1f} | "
            f"{1e6 * run['cpu_s'] / run['rows']:.1f} | {run.get('load', '')} |"
        )
    lines += [""]
    for mode, ratio in report["time_per_row_ratio"].items():
        lines.append(
            f"- {mode}: CPU time per row at the largest file / at the smallest = "
            f"{ratio:.2f} (1 is linear; the start-up of about 2 s CPU weighs on small files)."
        )
    for mode in MODES:
        sized = [r for r in report["runs"] if mode_of(r) == mode]
        if len(sized) >= 3:  # the start-up no longer weighs: the two largest runs
            first, last = sized[-2], sized[-1]
            ratio = (last["cpu_s"] / last["rows"]) / (first["cpu_s"] / first["rows"])
            lines.append(
                f"- {MODES[mode]}: CPU time per row at {last['rows']:,} rows / at "
                f"{first['rows']:,} = {ratio:.2f}."
            )
    lines.append(
        "- predict with `--out` writes one trajectory CSV per goal (51 rows of 10 numbers, "
        "each printed by Python's shortest round-trip `repr`): that, not the prediction, "
        "is most of its time per row, so the 5-million-row runs are `--json` only "
        "(with `--out` they would write 5 million files, some 110 GB)."
    )
    return "\n".join(lines) + "\n"


def load() -> str:
    """The load averages (1, 5, 15 min) now."""
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluate-rows", default="500000,1000000,5000000")
    parser.add_argument("--predict-rows", default="1000,4000,8000")
    parser.add_argument("--predict-json-rows", default="10000,100000,1000000,5000000")
    parser.add_argument(
        "--keep",
        action="store_true",
        help="keep the runs of results/goals_io.json that this run does not repeat",
    )
    options = parser.parse_args()

    def sizes_of(text: str) -> list[int]:
        return [int(x) for x in text.split(",") if x]

    plan = [
        *(("evaluate", True, rows) for rows in sizes_of(options.evaluate_rows)),
        *(("predict", True, rows) for rows in sizes_of(options.predict_rows)),
        *(("predict", False, rows) for rows in sizes_of(options.predict_json_rows)),
    ]
    load_before = load()
    runs = []
    with tempfile.TemporaryDirectory() as root:
        model = Path(root) / "model"
        subprocess.run(
            rtla_command(
                "babble",
                "--arm",
                ARM,
                "--goals",
                "60",
                "--chunk-size",
                "30",
                "--backend",
                "serial",
                "--model",
                "nearest",
                "--out",
                str(model),
                "--no-plots",
                "--json",
            ),
            check=True,
            capture_output=True,
            env=child_env(),
        )
        for command, writes_out, rows in plan:
            goals = Path(root) / f"goals_{rows}.csv"
            file_mb = write_goals(goals, rows)
            out = Path(root) / f"out_{command}_{rows}"
            extra = {"evaluate": ["--no-scratch", "--no-plots"], "predict": ["--no-plots"]}
            outputs = ["--out", str(out), *extra[command]] if writes_out else []
            before = load()
            result = measured(
                rtla_command(command, str(model), "--goals", str(goals), "--json", *outputs)
            )
            runs.append(
                {
                    "command": command,
                    "out": writes_out,
                    "rows": rows,
                    "file_mb": file_mb,
                    "load": before,
                    **result,
                }
            )
            print(runs[-1], file=sys.stderr)
            goals.unlink()
            shutil.rmtree(out, ignore_errors=True)
    if options.keep:
        from _report import RESULTS

        earlier = json.loads((RESULTS / "goals_io.json").read_text())
        done = {(*mode_of(r), r["rows"]) for r in runs}
        for run in earlier["runs"]:
            if (*mode_of(run), run["rows"]) not in done:
                run.setdefault("out", True)
                run.setdefault("load", f"{earlier['load_before']} (an earlier run)")
                runs.append(run)
    order = list(MODES)
    runs.sort(key=lambda r: (order.index(mode_of(r)), r["rows"]))
    modes = [mode for mode in MODES if any(mode_of(r) == mode for r in runs)]
    report = {
        "machine": machine_description(),
        "load_before": load_before,
        "load_after": load(),
        "runs": runs,
        "time_per_row_ratio": {
            MODES[mode]: linearity(
                [r["rows"] for r in runs if mode_of(r) == mode],
                [r["cpu_s"] for r in runs if mode_of(r) == mode],
            )
            for mode in modes
        },
        "peak_rss_mb_max": {
            MODES[mode]: max(r["peak_rss_mb"] for r in runs if mode_of(r) == mode) for mode in modes
        },
    }
    write_report("goals_io", report, markdown(report))


if __name__ == "__main__":
    main()

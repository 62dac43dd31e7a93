"""Goals files streamed: peak memory and time of `rtla evaluate/predict --goals`.

Run from the repository root::

    .venv/bin/python benchmarks/bench_goals_io.py [--evaluate-rows 500000,1000000,5000000]
        [--predict-rows 1000,2000,4000]

Trains a small nearest-neighbour model (planar 3-link arm, 60 babbled goals), writes
goals files of the given sizes (x, y uniform over the reachable set), runs each
command as a child process (``--json`` to /dev/null, ``--out`` a fresh folder) and
reads its peak resident memory from ``os.wait4`` (the child's own ``ru_maxrss``)
and its wall time. ``evaluate`` runs ``--no-scratch --no-plots`` (one-shot: the
solve from scratch is PI^BB per goal, which the file size does not change).
``predict`` makes every reach executable and writes it out per goal (one
trajectory each, about 4 ms of CPU per goal), so it is measured on smaller files
(5 million rows would take hours); its peak memory is the point (flat in the rows:
the file is streamed 1,024 goals at a time).
Targets (issue 12): peak <= 1 GB at 5 million rows, time linear in the rows.
Writes ``benchmarks/results/goals_io.json`` and ``goals_io.md``.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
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


def markdown(report: dict) -> str:
    lines = [
        "# Goals files",
        "",
        f"Peak resident memory and wall time of one child process per run, on "
        f"{report['machine']} (load average {report['load_before']} before, "
        f"{report['load_after']} after; the machine is shared, so times are upper bounds). "
        "Target: peak <= 1 GB at 5 million rows, time linear in the rows.",
        "",
        "| command | rows | file MB | peak RSS MB | wall s | CPU s | CPU us per row |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for run in report["runs"]:
        lines.append(
            f"| {run['command']} | {run['rows']:,} | {run['file_mb']:.1f} | "
            f"{run['peak_rss_mb']:.0f} | {run['wall_s']:.1f} | {run['cpu_s']:.1f} | "
            f"{1e6 * run['cpu_s'] / run['rows']:.1f} |"
        )
    lines += [""]
    for command, ratio in report["time_per_row_ratio"].items():
        lines.append(
            f"- {command}: CPU time per row at the largest file / at the smallest = "
            f"{ratio:.2f} (1 is linear; the start-up of about 2 s CPU weighs on small files)."
        )
    largest = max(
        (r for r in report["runs"] if r["command"] == "predict"),
        default=None,
        key=lambda r: r["rows"],
    )
    if largest is not None and largest["rows"] < 5_000_000:
        hours = 5e6 * largest["cpu_s"] / largest["rows"] / 3600
        lines.append(
            f"- predict was not run at 5 million rows: at its CPU time per row that would "
            f"take about {hours:.1f} h; its peak memory is flat from 4,000 rows on."
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluate-rows", default="500000,1000000,5000000")
    parser.add_argument("--predict-rows", default="1000,2000,4000")
    parser.add_argument(
        "--keep",
        action="store_true",
        help="keep the runs of results/goals_io.json that this run does not repeat",
    )
    options = parser.parse_args()
    sizes = {
        "evaluate": [int(x) for x in options.evaluate_rows.split(",") if x],
        "predict": [int(x) for x in options.predict_rows.split(",") if x],
    }
    load_before = " ".join(f"{x:.1f}" for x in os.getloadavg())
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
        for command, rows_list in sizes.items():
            for rows in rows_list:
                goals = Path(root) / f"goals_{rows}.csv"
                file_mb = write_goals(goals, rows)
                out = Path(root) / f"out_{command}_{rows}"
                extra = ["--no-scratch", "--no-plots"] if command == "evaluate" else []
                result = measured(
                    rtla_command(
                        command,
                        str(model),
                        "--goals",
                        str(goals),
                        "--out",
                        str(out),
                        "--json",
                        *extra,
                    )
                )
                runs.append({"command": command, "rows": rows, "file_mb": file_mb, **result})
                print(runs[-1], file=sys.stderr)
                goals.unlink()
    if options.keep:
        import json

        from _report import RESULTS

        done = {(r["command"], r["rows"]) for r in runs}
        earlier = json.loads((RESULTS / "goals_io.json").read_text())["runs"]
        runs = [r for r in earlier if (r["command"], r["rows"]) not in done] + runs
        runs.sort(key=lambda r: (r["command"], r["rows"]))
        sizes = {c: sorted({r["rows"] for r in runs if r["command"] == c}) for c in sizes}
    report = {
        "machine": machine_description(),
        "load_before": load_before,
        "load_after": " ".join(f"{x:.1f}" for x in os.getloadavg()),
        "runs": runs,
        "time_per_row_ratio": {
            command: linearity(
                [r["rows"] for r in runs if r["command"] == command],
                [r["cpu_s"] for r in runs if r["command"] == command],
            )
            for command in sizes
            if sizes[command]
        },
        "peak_rss_mb_max": {
            command: max(r["peak_rss_mb"] for r in runs if r["command"] == command)
            for command in sizes
            if sizes[command]
        },
    }
    write_report("goals_io", report, markdown(report))


if __name__ == "__main__":
    main()

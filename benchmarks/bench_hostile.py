"""Hostile-input run at a larger scale than CI: counts of cases by outcome and time per case.

Run from the repository root::

    .venv/bin/python benchmarks/bench_hostile.py [--cases 10000] [--seed 0]

Draws ``--cases`` cases (split over the families of tests/hostile_strategies.py as
in the CI suite: command lines, goals files, URDFs, model folders, stores) from a
fixed seed, runs each in-process like tests/test_hostile_input.py and writes
``benchmarks/results/hostile.json`` and ``hostile.md``: per family the number of
cases, how many exited 0 and 2, the violations (tracebacks, hangs, wrong exit codes,
extra stderr lines, files written outside ``--out``; the target is none), and the
median and largest time per case. The first violating cases are listed in the JSON.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"
os.environ.setdefault("MPLBACKEND", "Agg")

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections import Counter  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import seed as hypothesis_seed  # noqa: E402

from _report import machine_description, write_report  # noqa: E402
from hostile_strategies import (  # noqa: E402
    STORE_PENDING,
    allowed_outputs,
    build_fixtures,
    cli_cases,
    goals_cases,
    model_cases,
    outcome_label,
    run_case,
    store_cases,
    urdf_cases,
    violations,
    write_case,
)

#: Share of the cases per family (the CI suite's proportions).
SHARES = {"cli": 700, "goals": 500, "urdf": 300, "model": 600, "store": 8}
#: Reading a malformed store may rewrite it until the store is opened read-only.


def model_inputs(fixtures: dict[str, Path]) -> dict:
    found = {}
    for kind in ("nearest", "amortised"):
        with np.load(fixtures[kind] / "model.npz") as data:
            arrays = {name: data[name] for name in data.files}
        document = json.loads((fixtures[kind] / "model.json").read_text())
        found[kind] = (document, arrays, (fixtures[kind] / "model.npz").read_bytes())
    return found


def run_family(family: str, strategy, count: int, seed: int, fixtures, records: list) -> None:
    extra = STORE_PENDING if family == "store" else ()

    @settings(
        max_examples=count,
        derandomize=seed == 0,
        database=None,
        deadline=None,
        suppress_health_check=list(HealthCheck),
        phases=["generate"],  # count every case once: no shrinking
    )
    @given(case=strategy)
    def one(case):
        workdir = Path(tempfile.mkdtemp(prefix="hostile-"))
        try:
            write_case(case, workdir, fixtures)
            outcome = run_case(case.args, workdir, allowed_outputs(case.args) + extra)
        finally:
            shutil.rmtree(workdir, ignore_errors=True)
        records.append(
            {
                "family": family,
                "case": case.family,
                "args": case.args,
                "label": outcome_label(outcome),
                "violations": violations(outcome),
                "seconds": outcome.seconds,
                "stderr": outcome.stderr[-300:],
            }
        )

    if seed:
        one = hypothesis_seed(seed)(one)
    one()


def markdown(report: dict) -> str:
    lines = [
        "# Hostile input",
        "",
        f"{report['cases']} generated cases (seed {report['seed']}) in "
        f"{report['wall_s']:.0f} s on {report['machine']} (load {report['load']}). "
        "Target: no violation (every case exits 0 or 2, no traceback, one stderr line "
        "with exit 2, no hang, nothing written outside --out).",
        "",
        "| family | cases | exit 0 | exit 2 | violations | median s/case | max s/case |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for family, row in report["families"].items():
        lines.append(
            f"| {family} | {row['cases']} | {row['exit 0']} | {row['exit 2']} | "
            f"{row['violations']} | {row['median_s']:.3f} | {row['max_s']:.2f} |"
        )
    if report["first_violations"]:
        lines += ["", "First violations:", ""]
        lines += [f"- `{v['case']}`: {v['violations']}" for v in report["first_violations"][:10]]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10000, help="total cases (all families)")
    parser.add_argument("--seed", type=int, default=0, help="0: derandomized, as in CI")
    options = parser.parse_args()
    total = sum(SHARES.values())
    started = time.perf_counter()
    records: list = []
    with tempfile.TemporaryDirectory() as root:
        fixtures = build_fixtures(Path(root))
        models = model_inputs(fixtures)
        strategies = {
            "cli": cli_cases(),
            "goals": goals_cases(),
            "urdf": urdf_cases(),
            "model": model_cases(models),
            "store": store_cases(),
        }
        for family, share in SHARES.items():
            count = max(1, round(options.cases * share / total))
            run_family(family, strategies[family], count, options.seed, fixtures, records)
            print(f"{family}: {count} cases", file=sys.stderr)
    families = {}
    for family in SHARES:
        mine = [r for r in records if r["family"] == family]
        labels = Counter(r["label"] for r in mine)
        seconds = [r["seconds"] for r in mine]
        families[family] = {
            "cases": len(mine),
            "exit 0": labels.get("exit 0", 0),
            "exit 2": labels.get("exit 2", 0),
            "violations": sum(1 for r in mine if r["violations"]),
            "labels": dict(labels),
            "median_s": float(np.median(seconds)) if seconds else 0.0,
            "max_s": float(np.max(seconds)) if seconds else 0.0,
        }
    report = {
        "cases": len(records),
        "seed": options.seed,
        "wall_s": time.perf_counter() - started,
        "machine": machine_description(),
        "load": " ".join(f"{x:.1f}" for x in os.getloadavg()),
        "families": families,
        "first_violations": [r for r in records if r["violations"]][:50],
    }
    write_report("hostile", report, markdown(report))


if __name__ == "__main__":
    main()

"""rtla side by side with the tools a roboticist would pick instead (issue 11).

Run from the repository root (needs the ``bench`` and ``robots`` extras)::

    .venv/bin/python benchmarks/bench_peers.py [--quick] [--parts overhead,a,b,c,e] [--merge]

numpy's thread pools are pinned to ONE thread before numpy is imported. Every number
comes from this one run on this machine, in this process (except the babbling workers),
and is reported also as a ratio. Writes ``benchmarks/results/peers.json`` and
``benchmarks/results/peers.md`` and the plots ``docs/figures/peers_*.png``:

(a) single-reach optimisers on rtla's cost (planar 3-, 6-, 20-, 50-DOF, the Panda):
    rtla PI^BB, CMA-ES (pycma; sigma0 swept, and IPOP restarts at the best sigma0), a
    minimal vectorised PI^BB (the overhead yardstick), L-BFGS-B with the analytic
    gradient of the closed form, Nelder-Mead (:mod:`_peers_optim`);
(b) whole-workspace reaching on Panda, UR5 and iiwa: rtla's amortised reach task model
    (one-shot, and with 10 refinement updates) against roboticstoolbox ``ik_LM``,
    pinocchio CLIK, pin-pink and ikpy, plus ruckig's trajectory to each solution
    (:mod:`_peers_ik`; the models are cached under ``benchmarks/.cache/``);
(c) scaling curves (:mod:`_peers_scaling`);
(e) PI^BB from scratch on Panda, UR5 and iiwa, part (b)'s goals (:mod:`_peers_scratch`);
overhead: the solve overhead of issue 11 item 4 (:mod:`_peers_scaling`).

``--parts`` runs some parts only (default: all). A run of some of the parts
(``--parts b,e``) is merged into the published ``results/peers.json`` and ``.md``
(``--merge`` says so explicitly; it is accepted and is what a subset run does anyway): the
other parts' results and load notes stay as they were measured. ``part_runs`` records,
per part, when, how long and at what load it was last measured; ``runs`` lists every run
merged into the results (its parts, date, command, wall time and load averages).

A peer that is not installed or crashes is recorded as such; the run goes on.
``--quick`` shrinks everything (a smoke run; its figures are not comparable).
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import importlib.metadata  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import rtla  # noqa: E402
from _peers_report import figures, markdown  # noqa: E402
from _report import RESULTS, machine_description, write_report  # noqa: E402

#: Goals per arm in part (a), as issue 11 asks, for rtla, the minimal PI^BB, L-BFGS-B and
#: the best CMA-ES sigma0; the sweep over sigma0 (and IPOP) and Nelder-Mead run on the
#: first SWEEP_GOALS and NELDER_MEAD_GOALS of them (each of their runs takes seconds on
#: this shared machine).
GOALS_A = 100
SWEEP_GOALS = 20
NELDER_MEAD_GOALS = 10
FIGURES = Path(__file__).resolve().parent.parent / "docs" / "figures"
PEERS = (
    "cma",
    "roboticstoolbox-python",
    "pin",
    "pin-pink",
    "daqp",
    "ikpy",
    "ruckig",
    "scipy",
    "ray",
)


def versions() -> dict:
    out = {"numpy": np.__version__, "rtla": rtla.__version__}
    for name in PEERS:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def _json_safe(value):
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if np.isfinite(value) else str(float(value))
    if isinstance(value, np.integer | np.bool_):
        return value.item()
    return value


#: The keys of the report each part writes (what a run of the part replaces).
PART_KEYS = {
    "overhead": ("solve_overhead",),
    "c": ("cost_scaling", "solve_scaling", "babbling"),
    "a": ("optimisers",),
    "b": ("spatial",),
    "e": ("from_scratch",),
}


#: How each part's notes in ``load_by_part`` begin (see ``log`` in :func:`main`).
PART_LOG_PREFIX = {
    "overhead": "solve overhead",
    "c": "(c)",
    "a": "(a)",
    "b": "(b)",
    "e": "(e)",
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke run: tiny sizes")
    parser.add_argument(
        "--parts",
        default=",".join(PART_KEYS),
        help="comma-separated parts to run: overhead (issue 11 item 4), a, b, c, e "
        "(default all); a run of some parts is merged into results/peers.json",
    )
    parser.add_argument("--goals", type=int, default=None, help="part (a): goals per arm")
    parser.add_argument(
        "--sweep-goals", type=int, default=SWEEP_GOALS, help="part (a): goals of the sigma0 sweep"
    )
    parser.add_argument(
        "--nelder-mead-goals", type=int, default=NELDER_MEAD_GOALS, help="part (a): Nelder-Mead"
    )
    parser.add_argument(
        "--merge",
        action="store_true",
        help="replace only the parts run in the existing results/peers.json (and .md), "
        "keeping the others as they were measured (what a run of some parts does anyway; "
        "kept for the commands already published)",
    )
    args = parser.parse_args()
    parts = set(args.parts.split(","))
    unknown = parts - set(PART_KEYS)
    if unknown:
        parser.error(f"unknown part(s) {', '.join(sorted(unknown))}; known: {', '.join(PART_KEYS)}")
    quick = args.quick
    started = time.perf_counter()
    report: dict = {
        "machine": machine_description(),
        "versions": versions(),
        "quick": quick,
        "load_average_start": os.getloadavg(),
    }

    report["load_by_part"] = {}

    def log(message: str) -> None:
        report["load_by_part"][message] = os.getloadavg()[0]
        print(
            f"[{time.perf_counter() - started:6.0f} s, load {os.getloadavg()[0]:.1f}] {message}",
            flush=True,
        )

    runs: dict = {}

    def timed(part: str, run: Callable[[], None]) -> None:
        """Run one part, noting when, how long and at what load average it ran."""
        load, begun = os.getloadavg()[0], time.perf_counter()
        run()
        runs[part] = {
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "wall_time_s": time.perf_counter() - begun,
            "load_average_start": load,
            "load_average_end": os.getloadavg()[0],
            "command": " ".join(["benchmarks/bench_peers.py", *sys.argv[1:]]),
        }

    if "overhead" in parts:  # first: the timings most sensitive to the machine's load
        import _peers_scaling as scaling

        def overhead() -> None:
            report["solve_overhead"] = scaling.solve_overhead(
                3 if quick else 20, 2 if quick else 15
            )
            ratio = report["solve_overhead"]["ratio_to_inline_yardstick"]
            log(f"solve overhead: {ratio:.2f}x inline")

        timed("overhead", overhead)
    if "c" in parts:
        import _peers_scaling as scaling

        def part_c() -> None:
            report["cost_scaling"] = scaling.cost_scaling(1_000 if quick else 10_000)
            report["solve_scaling"] = scaling.solve_scaling(1 if quick else 3)
            log("(c) cost and solve scaling done")
            ray = importlib.util.find_spec("ray") is not None
            report["babbling"] = scaling.babbling(
                200 if quick else 1000,
                (50, 100, 200) if quick else (250, 500, 750, 1000),
                200 if quick else 1000,
                ray=ray and not quick,
            )
            log("(c) babbling done")

        timed("c", part_c)
    if "a" in parts:
        import _peers_optim as optim

        arms = (
            optim.ARMS
            if not quick
            else {k: optim.ARMS[k] for k in ("planar 3-DOF", "panda (7-DOF)")}
        )
        n_goals = args.goals or (2 if quick else GOALS_A)

        def part_a() -> None:
            report["optimisers"] = optim.optimisers(
                n_goals,
                arms,
                log,
                sweep_goals=1 if quick else args.sweep_goals,
                nelder_mead_goals=1 if quick else args.nelder_mead_goals,
            )

        timed("a", part_a)
    if "b" in parts:  # last: its models may be training
        import _peers_ik as ik

        if quick:
            ik.ROBOTS, ik.RTM_STEPS = ("panda",), {}

        def part_b() -> None:
            report["spatial"] = ik.spatial(
                30 if quick else 1000, 5 if quick else 100, 100 if quick else 6000, log
            )

        timed("b", part_b)
    if "e" in parts:
        import _peers_ik as ik
        import _peers_scratch as scratch

        def part_e() -> None:
            report["from_scratch"] = scratch.from_scratch(ik.ROBOTS, 30 if quick else 1000, log)

        timed("e", part_e)
    report["load_average_end"] = os.getloadavg()
    report["wall_time_s"] = wall_time = time.perf_counter() - started
    report["part_runs"] = runs
    report["runs"] = [
        {
            "parts": sorted(parts),
            "date": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
            "command": " ".join(["benchmarks/bench_peers.py", *sys.argv[1:]]),
            **{k: report[k] for k in ("load_average_start", "load_average_end", "wall_time_s")},
        }
    ]
    report = _json_safe(report)
    if not quick:  # a run of some parts merges (``--merge`` or not)
        report = merged(RESULTS / "peers.json", report, parts)
    FIGURES.mkdir(parents=True, exist_ok=True)
    if not quick and "c" in parts:  # the plots are of part (c)'s figures
        written = figures(report, FIGURES)
        report["figures"] = [str(p.relative_to(FIGURES.parent.parent)) for p in written]
    name = "peers_quick" if quick else "peers"
    write_report(name, report, markdown(report))
    print(json.dumps({"wall_time_s": wall_time}))


def merged(path: Path, new: dict, parts: set[str]) -> dict:
    """The report at ``path`` with the results of ``parts`` replaced by ``new``'s: the
    other parts' results, load notes and ``part_runs`` kept as they were measured, this run
    appended to ``runs``. A run of every part replaces the report."""
    if parts >= set(PART_KEYS) or not path.exists():
        return new
    old = json.loads(path.read_text())
    runs = old.get("runs") or [
        {
            "parts": sorted(p for p, keys in PART_KEYS.items() if keys[0] in old),
            **{k: old[k] for k in ("load_average_start", "load_average_end", "wall_time_s")},
        }
    ]
    out = {**old, "machine": new["machine"], "versions": new["versions"], "quick": new["quick"]}
    for part in parts:
        for key in PART_KEYS[part]:
            if key in new:
                out[key] = new[key]
    out["part_runs"] = {**old.get("part_runs", {}), **new["part_runs"]}
    out["runs"] = [*runs, *new["runs"]]
    rerun = tuple(PART_LOG_PREFIX[part] for part in parts)  # their old load notes go
    kept = {k: v for k, v in old.get("load_by_part", {}).items() if not k.startswith(rerun)}
    out["load_by_part"] = {**kept, **new["load_by_part"]}
    return out


if __name__ == "__main__":
    main()

"""rtla side by side with the tools a roboticist would pick instead (issue 11).

Run from the repository root (needs the ``bench`` and ``robots`` extras)::

    .venv/bin/python benchmarks/bench_peers.py [--quick] [--parts a,b,c,e]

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
(c) scaling curves and the solve overhead of issue 11 item 4 (:mod:`_peers_scaling`);
(e) PI^BB from scratch on Panda, UR5 and iiwa, part (b)'s goals (:mod:`_peers_scratch`).

A run of some of the parts (``--parts b,e``) is merged into the published results: the
other parts' figures stay as they were, and ``runs`` records when and at what load each
set of parts was measured.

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
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import rtla  # noqa: E402
from _peers_report import figures, markdown  # noqa: E402
from _report import RESULTS, machine_description, write_report  # noqa: E402

#: Goals per arm in part (a) (issue 11 asks for 100: the CMA-ES sweep and Nelder-Mead
#: take about 10-20 s per goal on this shared machine, so a full run would take hours).
GOALS_A = 8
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


#: The report fields each part writes.
PART_FIELDS = {
    "a": ("optimisers",),
    "b": ("spatial",),
    "c": ("solve_overhead", "cost_scaling", "solve_scaling", "babbling"),
    "e": ("from_scratch",),
}


def merged(report: dict, parts: set[str]) -> dict:
    """``report`` (of ``parts``) merged into the published results: the other parts'
    fields and load readings as they were, one entry per run in ``runs``."""
    path = RESULTS / "peers.json"
    run = {
        "parts": sorted(parts),
        "date": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
        **{k: report[k] for k in ("load_average_start", "load_average_end", "wall_time_s")},
    }
    if parts >= set(PART_FIELDS) or not path.exists():
        return {**report, "runs": [run]}
    old = json.loads(path.read_text())
    runs = old.get("runs") or [
        {
            "parts": sorted(p for p, keys in PART_FIELDS.items() if keys[0] in old),
            **{k: old[k] for k in ("load_average_start", "load_average_end", "wall_time_s")},
        }
    ]
    out = dict(old)
    for part in parts:
        for key in PART_FIELDS[part]:
            out.pop(key, None)
            if key in report:
                out[key] = report[key]
    prefixes = tuple(f"({p})" for p in parts) + (("solve overhead",) if "c" in parts else ())
    loads = {k: v for k, v in old.get("load_by_part", {}).items() if not k.startswith(prefixes)}
    out["load_by_part"] = {**loads, **report["load_by_part"]}
    out["versions"], out["machine"] = report["versions"], report["machine"]
    out["runs"] = [*runs, run]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke run: tiny sizes")
    parser.add_argument("--parts", default="a,b,c,e", help="comma-separated parts to run")
    parser.add_argument("--goals", type=int, default=None, help="part (a): goals per arm")
    args = parser.parse_args()
    parts = set(args.parts.split(","))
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

    order = [p for p in ("c", "a", "b") if p in parts]  # (b) last: its models may be training
    if "c" in order:  # first: the timings most sensitive to the machine's load
        import _peers_scaling as scaling

        report["solve_overhead"] = scaling.solve_overhead(3 if quick else 20, 2 if quick else 5)
        log(f"solve overhead: {report['solve_overhead']['ratio_to_inline_yardstick']:.2f}x inline")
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
    if "a" in parts:
        import _peers_optim as optim

        arms = (
            optim.ARMS
            if not quick
            else {k: optim.ARMS[k] for k in ("planar 3-DOF", "panda (7-DOF)")}
        )
        n_goals = args.goals or (1 if quick else GOALS_A)
        report["optimisers"] = optim.optimisers(n_goals, arms, log)
    if "b" in parts:
        import _peers_ik as ik

        if quick:
            ik.ROBOTS, ik.RTM_STEPS = ("panda",), {}
        report["spatial"] = ik.spatial(
            30 if quick else 1000, 5 if quick else 100, 100 if quick else 6000, log
        )
    if "e" in parts:
        import _peers_ik as ik
        import _peers_scratch as scratch

        report["from_scratch"] = scratch.from_scratch(ik.ROBOTS, 30 if quick else 1000, log)
    report["load_average_end"] = os.getloadavg()
    report["wall_time_s"] = wall_time = time.perf_counter() - started
    report = _json_safe(report)
    if not quick:
        report = merged(report, parts)
    FIGURES.mkdir(parents=True, exist_ok=True)
    if not quick and "c" in parts:  # the plots are of part (c)'s figures
        written = figures(report, FIGURES)
        report["figures"] = [str(p.relative_to(FIGURES.parent.parent)) for p in written]
    name = "peers_quick" if quick else "peers"
    write_report(name, report, markdown(report))
    print(json.dumps({"wall_time_s": wall_time}))


if __name__ == "__main__":
    main()

"""Core benchmark of issue 2: cost evaluation, single solves and batched solving.

Run from the repository root::

    .venv/bin/python benchmarks/bench_core.py [--quick]

It pins numpy's thread pools to ONE thread (before numpy is imported) and writes
``benchmarks/results/core.json`` and ``benchmarks/results/core.md``:

(a) cost evaluation of 100,000 random thetas, 6-DOF human arm, B = 5: roll-outs/s of
    :meth:`rtla.ReachTask.cost` (closed form) and of the stepped reference
    (:meth:`rtla.ReachTask.reference_cost`, semi-implicit Euler step by step,
    vectorised over samples) measured in the same run;
(b) one :func:`rtla.solve` per goal for 50 random reachable goals (uniform over the
    reachable disc by area), K = 20, ``stop_on_success=True``, at most 100 updates:
    median wall time, success rate, median updates;
(c) one batched :func:`rtla.solve` of 1,000 random goals with per-goal early stopping:
    goals/s.

Every timing is the fastest of several identical runs (7 for (a), :data:`REPEATS` for
the rest), to filter out other processes on a shared machine. ``--baseline`` adds the
figures of an earlier ``core.json`` as a 'before' column, e.g. of another commit's core
run with ``PYTHONPATH=<that commit's src>``. ``--quick`` shrinks every part (a smoke
test); its figures are not comparable.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import rtla  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
#: Timed parts (b) and (c) run this often (same seeds, same work) and keep the fastest,
#: which filters out interference from other processes on a shared machine.
REPEATS = 3
ARM_SPEC = "human"


def area_uniform_goals(arm: rtla.PlanarArm, count: int, rng: np.random.Generator) -> np.ndarray:
    """Goals uniform by area over the reachable annulus ``[inner, reach]``."""
    inner, outer = arm.inner_radius, arm.reach
    radius = np.sqrt(rng.uniform(inner**2, outer**2, count))
    angle = rng.uniform(-np.pi, np.pi, count)
    return np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=-1)


def best_time(function, repeats: int) -> float:
    """Fastest of ``repeats`` calls, in seconds."""
    best = np.inf
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - started)
    return best


def bench_cost(arm: rtla.PlanarArm, n_thetas: int) -> dict:
    task = rtla.ReachTask(arm, goal=(0.0, 0.5))
    rng = np.random.default_rng(0)
    thetas = rng.normal(scale=10.0, size=(n_thetas, *task.theta_shape))
    task.cost(thetas[:100])  # warm-up (cached matrices)
    closed_s = best_time(lambda: task.cost(thetas), repeats=7)
    stepped_s = best_time(lambda: task.reference_cost(thetas), repeats=3)
    closed, stepped = task.cost(thetas), task.reference_cost(thetas)
    relative = float(np.max(np.abs(closed - stepped) / np.maximum(np.abs(stepped), 1e-300)))
    return {
        "thetas": n_thetas,
        "closed_form_s": closed_s,
        "stepped_s": stepped_s,
        "closed_form_rollouts_per_s": n_thetas / closed_s,
        "stepped_rollouts_per_s": n_thetas / stepped_s,
        "speedup": stepped_s / closed_s,
        "max_relative_difference": relative,
    }


def bench_single(arm: rtla.PlanarArm, n_goals: int) -> dict:
    goals = area_uniform_goals(arm, n_goals, np.random.default_rng(2026))
    settings = rtla.PIBBSettings(rollouts=20, updates=100, stop_on_success=True)
    rtla.solve(rtla.ReachTask(arm, goal=(0.0, 0.5)), seed=0, settings=settings)  # warm-up
    times, updates, success, distance = [], [], [], []
    for index, goal in enumerate(goals):
        best = np.inf
        for _ in range(REPEATS):  # the same seeded solve; the fastest of REPEATS counts
            started = time.perf_counter()
            result = rtla.solve(rtla.ReachTask(arm, goal=goal), seed=index, settings=settings)
            best = min(best, time.perf_counter() - started)
        times.append(best)
        updates.append(result.updates)
        success.append(result.success)
        distance.append(result.final_distance)
    times, success = np.array(times), np.array(success)
    # Diagnostic (not timed): how many updates the unsolved goals need with a larger budget.
    longer = settings.__class__(**{**settings.to_dict(), "updates": 400})
    needed = [
        rtla.solve(rtla.ReachTask(arm, goal=goals[i]), seed=int(i), settings=longer).updates
        for i in np.flatnonzero(~success)
    ]
    return {
        "goals": n_goals,
        "median_wall_time_s": float(np.median(times)),
        "median_wall_time_solved_s": float(np.median(times[success])) if success.any() else None,
        "max_wall_time_s": float(times.max()),
        "success_rate": float(success.mean()),
        "median_updates": float(np.median(updates)),
        "max_updates": int(np.max(updates)),
        "median_final_distance_m": float(np.median(distance)),
        "unsolved_goal_radii_m": np.linalg.norm(goals[~success], axis=-1).round(4).tolist(),
        "unsolved_goals_updates_with_400": [int(u) for u in needed],
    }


def bench_batch(arm: rtla.PlanarArm, n_goals: int) -> dict:
    goals = area_uniform_goals(arm, n_goals, np.random.default_rng(7))
    settings = rtla.PIBBSettings(rollouts=20, updates=100, stop_on_success=True)
    rtla.solve(rtla.ReachTask(arm, goal=goals[:10]), seed=0, settings=settings)  # warm-up
    runs = []
    for _ in range(REPEATS):  # the same seeded batch; the fastest of REPEATS counts
        started = time.perf_counter()
        task = rtla.ReachTask(arm, goal=goals)
        result = rtla.solve(task, seed=1, settings=settings)
        runs.append(time.perf_counter() - started)
    elapsed = min(runs)
    radius = np.linalg.norm(goals, axis=-1) / arm.reach
    bands = [(0.0, 0.5), (0.5, 0.8), (0.8, 0.9), (0.9, 0.95), (0.95, 1.0 + 1e-12)]
    by_radius = {}
    for low, high in bands:
        inside = (radius >= low) & (radius < high)
        rate = float(np.mean(result.success[inside])) if inside.any() else None
        by_radius[f"{low:.2f}-{min(high, 1.0):.2f}"] = rate
    return {
        "goals": n_goals,
        "wall_time_s": elapsed,
        "wall_time_runs_s": runs,
        "goals_per_s": n_goals / elapsed,
        "success_rate": float(np.mean(result.success)),
        "median_updates": float(np.median(result.updates)),
        "total_rollouts": int(np.nansum(np.nanmax(result.history["rollouts"], axis=0))),
        "success_rate_by_relative_radius": by_radius,
    }


#: The PDFF study's values of the two settings rtla changes, alone and together.
VARIANTS = (
    {"eliteness": 10.0, "initial_covariance": 0.05},
    {"eliteness": 10.0},
    {"initial_covariance": 0.05},
    {"eliteness": 50.0},
)


def bench_variants(arm: rtla.PlanarArm, n_goals: int) -> list[dict]:
    """Not targets: how other PI^BB settings fare on the goals of (c) (default K = 20)."""
    goals = area_uniform_goals(arm, n_goals, np.random.default_rng(7))
    task = rtla.ReachTask(arm, goal=goals)
    rows = []
    for variant in VARIANTS:
        fields = {"rollouts": 20, "updates": 100, "stop_on_success": True, **variant}
        result = rtla.solve(task, seed=1, settings=rtla.PIBBSettings(**fields))
        rows.append(
            {
                "settings": variant,
                "success_rate": float(np.mean(result.success)),
                "median_updates": float(np.median(result.updates)),
                "wall_time_s": result.wall_time_s,
            }
        )
    return rows


def blas_info() -> list[dict]:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return []
    keys = ("internal_api", "version", "num_threads", "architecture", "threading_layer")
    return [{key: pool.get(key) for key in keys} for pool in threadpool_info()]


def machine() -> dict:
    return {
        "cpu_count": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "rtla": rtla.__version__,
        "load_average_1min": os.getloadavg()[0],
        "threads_env": {
            key: os.environ.get(key)
            for key in (
                "OMP_NUM_THREADS",
                "OPENBLAS_NUM_THREADS",
                "MKL_NUM_THREADS",
                "OPENBLAS_CORETYPE",
                "OPENBLAS_L2_SIZE",
            )
        },
        "blas": blas_info(),
    }


def figures(cost: dict, single: dict, batch: dict) -> list[dict]:
    def row(name, value, unit, target, passed, text_target):
        return {
            "figure": name,
            "value": value,
            "unit": unit,
            "target": target,
            "target_text": text_target,
            "pass": bool(passed),
        }

    return [
        row(
            "cost evaluation, closed form",
            cost["closed_form_rollouts_per_s"],
            "roll-outs/s",
            1e6,
            cost["closed_form_rollouts_per_s"] >= 1e6,
            ">= 1,000,000",
        ),
        row(
            "cost evaluation, speed-up over stepped reference",
            cost["speedup"],
            "x",
            10.0,
            cost["speedup"] >= 10.0,
            ">= 10",
        ),
        row(
            "single solve, median wall time",
            single["median_wall_time_s"] * 1e3,
            "ms",
            15.0,
            single["median_wall_time_s"] < 0.015,
            "< 15",
        ),
        row(
            "single solve, success within 100 updates",
            single["success_rate"] * 100,
            "%",
            100.0,
            single["success_rate"] == 1.0,
            "100",
        ),
        row(
            "batched solve of 1,000 goals",
            batch["goals_per_s"],
            "goals/s",
            1000.0,
            batch["goals_per_s"] >= 1000.0,
            ">= 1,000",
        ),
    ]


def markdown(report: dict) -> str:
    def number(value: float) -> str:
        return f"{value:,.0f}" if value >= 1000 else f"{value:,.2f}"

    baseline = report.get("baseline")
    lines = [
        "# Core benchmark (issue 2)",
        "",
        f"Command: `{report['command']}`; one thread; arm `{ARM_SPEC}` (6-DOF), B = 5, K = 20; "
        f"timings are the fastest of {REPEATS} identical runs ((a): of 7).",
        "",
    ]
    if baseline:
        lines += [
            f"'before': {baseline['note'] or baseline['source']} (1-min load "
            f"{baseline['load_average_1min']:.2f}), measured just before this run.",
            "",
            "| figure | before | value | target | pass |",
            "|---|---:|---:|---:|:---:|",
        ]
    else:
        lines += ["| figure | value | target | pass |", "|---|---:|---:|:---:|"]
    for index, row in enumerate(report["figures"]):
        before = ""
        if baseline:
            old = baseline["figures"][index]
            before = f" {number(old['value'])} {old['unit']} |"
        lines.append(
            f"| {row['figure']} |{before} {number(row['value'])} {row['unit']} | "
            f"{row['target_text']} {row['unit']} | {'pass' if row['pass'] else 'FAIL'} |"
        )
    cost, single, batch = report["cost"], report["single"], report["batch"]
    lines += [
        "",
        "Details:",
        "",
        f"- (a) {cost['thetas']:,} thetas: closed form {cost['closed_form_s'] * 1e3:.1f} ms "
        f"({cost['closed_form_rollouts_per_s']:,.0f}/s), stepped reference "
        f"{cost['stepped_s'] * 1e3:.1f} ms ({cost['stepped_rollouts_per_s']:,.0f}/s); largest "
        f"relative difference of the costs {cost['max_relative_difference']:.1e}.",
        f"- (b) {single['goals']} goals: median {single['median_wall_time_s'] * 1e3:.2f} ms "
        f"(max {single['max_wall_time_s'] * 1e3:.1f} ms), success "
        f"{single['success_rate'] * 100:.0f} %, median {single['median_updates']:.0f} updates "
        f"(max {single['max_updates']}), median final distance "
        f"{single['median_final_distance_m'] * 1e3:.2f} mm; radii of unsolved goals: "
        f"{single['unsolved_goal_radii_m'] or 'none'} (with 400 updates allowed they need "
        f"{single['unsolved_goals_updates_with_400'] or '-'}).",
        f"- (c) {batch['goals']} goals in {batch['wall_time_s']:.3f} s "
        f"({batch['goals_per_s']:,.0f} goals/s), success {batch['success_rate'] * 100:.1f} %, "
        f"median {batch['median_updates']:.0f} updates, {batch['total_rollouts']:,} roll-outs; "
        "success by goal radius / reach: "
        + ", ".join(
            f"{band} {rate * 100:.1f} %"
            for band, rate in batch["success_rate_by_relative_radius"].items()
            if rate is not None
        )
        + ".",
        "",
        "Other PI^BB settings on the goals of (c) (diagnostic, not targets; rtla's defaults "
        "are h = 30 and an initial covariance of 2 I, the PDFF study's h = 10 and 0.05 I):",
        "",
        "| settings | success | median updates | wall time |",
        "|---|---:|---:|---:|",
        *(
            f"| {', '.join(f'{k}={v}' for k, v in row['settings'].items())} | "
            f"{row['success_rate'] * 100:.1f} % | {row['median_updates']:.0f} | "
            f"{row['wall_time_s']:.2f} s |"
            for row in report["variants"]
        ),
        "",
        "Machine: "
        f"{report['machine']['cpu_count']} CPUs ({report['machine']['processor']}), Python "
        f"{report['machine']['python']}, numpy {report['machine']['numpy']}, 1-min load "
        f"{report['machine']['load_average_1min']:.2f}.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes (smoke test)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="results folder")
    parser.add_argument(
        "--baseline",
        type=Path,
        help="a core.json of an earlier run (e.g. another commit): adds a 'before' column",
    )
    parser.add_argument("--note", default="", help="free text stored with the results")
    args = parser.parse_args(argv)
    sizes = (2_000, 5, 50) if args.quick else (100_000, 50, 1_000)
    arm = rtla.arm_from_spec(ARM_SPEC)
    cost = bench_cost(arm, sizes[0])
    single = bench_single(arm, sizes[1])
    batch = bench_batch(arm, sizes[2])
    variants = bench_variants(arm, sizes[2])
    report = {
        "command": "python benchmarks/bench_core.py" + (" --quick" if args.quick else ""),
        "note": args.note,
        "quick": args.quick,
        "figures": figures(cost, single, batch),
        "cost": cost,
        "single": single,
        "batch": batch,
        "variants": variants,
        "machine": machine(),
    }
    if args.baseline is not None:
        before = json.loads(args.baseline.read_text())
        report["baseline"] = {
            "source": str(args.baseline),
            "note": before.get("note", ""),
            "figures": before["figures"],
            "load_average_1min": before["machine"]["load_average_1min"],
        }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "core.json").write_text(json.dumps(report, indent=2) + "\n")
    text = markdown(report)
    (args.out / "core.md").write_text(text)
    print(text)
    return 0 if all(row["pass"] for row in report["figures"]) else 1


if __name__ == "__main__":
    sys.exit(main())

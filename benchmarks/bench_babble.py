"""Benchmark of issue 4: goal babbling, the nearest-neighbour RTM and refinement.

Run from the repository root::

    .venv/bin/python benchmarks/bench_babble.py [--quick] [--no-ray]

numpy's thread pools are pinned to one thread per process (before numpy is imported),
so "2 workers" means 2 cores. Writes ``benchmarks/results/babble.json``,
``benchmarks/results/babble.md`` and ``benchmarks/results/babble_learning_curve.png``:

(a) babbling 5,000 goals for the 3-DOF arm planar:0.5,0.3,0.2 (random strategy, fixed
    start, PI^BB with a 20-update plateau stop, 4 hindsight roll-outs per task) with the
    local backend on 2 workers (target <= 30 s) and the Ray backend on a local cluster
    of 2 CPUs (target within 2x of local; reported with and without Ray's start-up);
    the two stores must be identical;
(b) nearest-neighbour query time: single goal (median of 2,000 calls, target <= 0.2 ms)
    and batched (100,000 goals, target >= 100,000 goals/s);
(c) learning curve: one-shot success within R_c and error percentiles of the NN model
    fitted on the first n babbled tasks (with their hindsight roll-outs), and after
    10 and 30 refinement updates, on 1,000 held-out goals uniform over the reachable
    set, for n = 250 ... 5,000; plus the cost gap to PI^BB from scratch;
(d) the three strategies (random, competence, bootstrap) at 5,000 tasks;
(e) varying starts: a model babbled with starts uniform in [-pi/2, pi/2], and the
    fixed-start model queried from such starts (through its start correction);
(f) hindsight: the NN keyed by the requested goals, by the reached points, and with
    0, 4 or 16 extra roll-outs per task.

``--quick`` shrinks every part (smoke test); its figures are not comparable.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import rtla  # noqa: E402
from rtla.babbling import (  # noqa: E402
    BabbleConfig,
    examples_from_store,
    fit_model,
    fit_nearest,
    run_babble,
)
from rtla.evaluate import evaluate_model, heldout_goals  # noqa: E402
from rtla.rtm import load_model, refine  # noqa: E402
from rtla.store import BabbleStore  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
ARM = "planar:0.5,0.3,0.2"
#: Timed babbling runs per backend; the fastest is reported (the machine is shared).
REPEATS = 3


def _same_store(a: Path, b: Path) -> bool:
    with BabbleStore.open(a / "babble.sqlite") as x, BabbleStore.open(b / "babble.sqlite") as y:
        ta, tb = x.tasks(), y.tasks()
        return all(np.array_equal(np.asarray(ta[k]), np.asarray(tb[k])) for k in ta)


#: This benchmark is about babbling and the nearest-neighbour baseline of its
#: examples; the default model of ``rtla babble`` (amortised) is benchmarked in
#: bench_rtm.py, and its training time is reported apart below.
MODEL = "nearest"


def babble_timing(goals: int, workdir: Path, ray: bool) -> dict:
    """(a) wall time of babbling with the local and Ray backends."""
    config = BabbleConfig(arm=ARM, goals=goals)
    out: dict = {"goals": goals, "workers": 2}
    local_dir = workdir / "local"
    times = []
    for _ in range(REPEATS):
        shutil.rmtree(local_dir, ignore_errors=True)
        started = time.perf_counter()
        summary = run_babble(config, local_dir, backend="local", workers=2, model_kind=MODEL)
        times.append(time.perf_counter() - started)
    out["local_wall_s"] = min(times)
    out["local_wall_all_s"] = times
    out["local_solve_cpu_s"] = summary["solve_time_s"]
    out["babble_success_rate"] = summary["babble_success_rate"]
    out["babble_median_distance_m"] = summary["babble_median_distance_m"]
    out["mean_updates"] = summary["mean_updates"]
    out["n_examples"] = summary["n_examples"]
    serial_dir = workdir / "serial"
    started = time.perf_counter()
    run_babble(config, serial_dir, backend="serial", model_kind=MODEL)
    out["serial_wall_s"] = time.perf_counter() - started
    started = time.perf_counter()  # the default model of rtla babble, trained apart
    fit_model("amortised", rtla.arm_from_spec(ARM), config.reach(), {}, config)
    out["amortised_training_s"] = time.perf_counter() - started
    out["local_equals_serial"] = _same_store(local_dir, serial_dir)
    if ray:
        from rtla.parallel import RayBackend

        started = time.perf_counter()
        backend = RayBackend(workers=2)  # start the local cluster once, time it apart
        out["ray_startup_s"] = time.perf_counter() - started
        try:
            ray_dir = workdir / "ray"
            times = []
            for _ in range(REPEATS):
                shutil.rmtree(ray_dir, ignore_errors=True)
                started = time.perf_counter()
                run_babble(config, ray_dir, backend="ray", workers=2, model_kind=MODEL)
                times.append(time.perf_counter() - started)
            out["ray_wall_s"] = min(times)
            out["ray_wall_all_s"] = times
            out["ray_wall_with_startup_s"] = out["ray_wall_s"] + out["ray_startup_s"]
            out["ray_equals_serial"] = _same_store(ray_dir, serial_dir)
        finally:
            backend.close()
        out["ray_over_local"] = out["ray_wall_s"] / out["local_wall_s"]
        out["ray_with_startup_over_local"] = out["ray_wall_with_startup_s"] / out["local_wall_s"]
    return out


def query_timing(model_dir: Path, batch: int) -> dict:
    """(b) nearest-neighbour query time."""
    model = load_model(model_dir)
    goals, starts = heldout_goals(model, batch, seed=1)
    for i in range(200):
        model.predict(goals[i], starts[i])
    singles = []
    for i in range(2000):
        started = time.perf_counter()
        model.predict(goals[i % batch], starts[i % batch])
        singles.append(time.perf_counter() - started)
    best = np.inf
    for _ in range(3):
        started = time.perf_counter()
        model.predict(goals, starts)
        best = min(best, time.perf_counter() - started)
    return {
        "n_examples": model.n_examples,
        "single_query_median_ms": 1e3 * float(np.median(singles)),
        "single_query_p95_ms": 1e3 * float(np.quantile(singles, 0.95)),
        "batched_goals": batch,
        "batched_goals_per_s": batch / best,
    }


def learning_curve(model_dir: Path, sizes: list[int], n_eval: int, refines: list[int]) -> list:
    """(c) one-shot and refined quality against the number of training tasks."""
    full = load_model(model_dir)
    goals, starts = heldout_goals(full, n_eval, seed=0)
    rows = []
    with BabbleStore.open(model_dir / "babble.sqlite") as store:
        chunk = store.run["chunk_size"]
        for size in sizes:
            examples = examples_from_store(store, before_chunk=int(np.ceil(size / chunk)))
            model = fit_nearest(full.arm, full.settings, examples)
            model.metadata = full.metadata
            result = evaluate_model(model, goals, starts, scratch=size == sizes[-1])
            row = {"n_tasks": int(examples["n_tasks"]), "n_examples": model.n_examples}
            row.update(result["one_shot"])
            task = model.task(goals, starts, allow_unreachable=True)
            for updates in refines:
                refined = refine(
                    model, task, updates, seed=0, space="theta"
                )  # as published in docs
                row[f"refined{updates}_success_rate"] = float(np.mean(refined.success))
                row[f"refined{updates}_median_distance_m"] = float(
                    np.median(refined.final_distance)
                )
                row[f"refined{updates}_p95_distance_m"] = float(
                    np.quantile(refined.final_distance, 0.95)
                )
                row[f"refined{updates}_mean_cost"] = float(np.mean(refined.cost))
            if "scratch" in result:
                row["scratch_mean_cost"] = result["scratch"]["mean_cost"]
                row["scratch_success_rate"] = result["scratch"]["success_rate"]
            rows.append(row)
    return rows


def strategies(goals: int, workdir: Path, n_eval: int) -> list:
    """(d) one-shot quality after babbling with each strategy."""
    rows = []
    for strategy in ("random", "competence", "bootstrap"):
        out = workdir / f"strategy_{strategy}"
        started = time.perf_counter()
        run_babble(
            BabbleConfig(arm=ARM, goals=goals, strategy=strategy), out, workers=2, model_kind=MODEL
        )
        wall = time.perf_counter() - started
        model = load_model(out)
        goals_eval, starts = heldout_goals(model, n_eval, seed=0)
        result = evaluate_model(model, goals_eval, starts, refine_updates=10, scratch=False)
        rows.append(
            {
                "strategy": strategy,
                "wall_s": wall,
                **{f"one_shot_{k}": v for k, v in result["one_shot"].items()},
                "refined10_success_rate": result["refined"]["success_rate"],
                "refined10_median_distance_m": result["refined"]["median_distance_m"],
            }
        )
    return rows


def varying_starts(goals: int, workdir: Path, n_eval: int) -> list:
    """(e) starts uniform in [-pi/2, pi/2]: a model babbled with varying starts, and the
    fixed-start model asked from varying starts (the start correction's transfer)."""
    rows = []
    vary_dir = workdir / "vary"
    started = time.perf_counter()
    run_babble(
        BabbleConfig(arm=ARM, goals=goals, vary_start=True), vary_dir, workers=2, model_kind=MODEL
    )
    wall = time.perf_counter() - started
    vary = load_model(vary_dir)
    goals_eval, starts = heldout_goals(vary, n_eval, seed=0)  # varying starts
    for name, model_dir, run_wall in (
        ("babbled with varying starts", vary_dir, wall),
        ("babbled from the fixed start", workdir / "local", None),
    ):
        model = load_model(model_dir)
        result = evaluate_model(model, goals_eval, starts, refine_updates=10, scratch=False)
        rows.append(
            {
                "model": name,
                "wall_s": run_wall,
                **{f"one_shot_{k}": v for k, v in result["one_shot"].items()},
                "refined10_success_rate": result["refined"]["success_rate"],
                "refined10_median_distance_m": result["refined"]["median_distance_m"],
            }
        )
    return rows


def hindsight_ablation(goals: int, workdir: Path, n_eval: int) -> list:
    """(f) what the examples are keyed by, and how many hindsight roll-outs per task."""
    from rtla.rtm import NearestNeighbourRTM

    rows = []
    for extra in (0, 4, 16):
        out = workdir / ("local" if extra == 4 else f"hindsight{extra}")
        if extra != 4:
            run_babble(
                BabbleConfig(arm=ARM, goals=goals, hindsight=extra),
                out,
                workers=2,
                model_kind=MODEL,
            )
        model = load_model(out)
        goals_eval, starts = heldout_goals(model, n_eval, seed=0)
        task = model.task(goals_eval, starts, allow_unreachable=True)
        variants = [(f"reached points + {extra} hindsight roll-outs per task", model)]
        if extra == 0:
            with BabbleStore.open(out / "babble.sqlite") as store:
                tasks = store.tasks()
            by_goal = NearestNeighbourRTM(model.arm, model.settings).fit(
                tasks["goal"], tasks["start"], tasks["theta"]
            )
            variants.insert(0, ("requested goals (no hindsight)", by_goal))
        for name, variant in variants:
            distance = task.evaluate(variant.predict(goals_eval, starts))["distance"]
            rows.append(
                {
                    "keys": name,
                    "n_examples": variant.n_examples,
                    "model_mb": sum(a.nbytes for a in variant.arrays().values()) / 1e6,
                    "success_rate": float(np.mean(distance < task.radius)),
                    "median_distance_m": float(np.median(distance)),
                    "p95_distance_m": float(np.quantile(distance, 0.95)),
                }
            )
    return rows


def figure(rows: list, refines: list[int], path: Path) -> None:
    from rtla.plots.babble import learning_curve_figure, save_figure

    records = []
    for row in rows:
        record = dict(row)
        record["radius_m"] = 0.01
        last = refines[0]
        record["refined_success_rate"] = row[f"refined{last}_success_rate"]
        record["refined_median_distance_m"] = row[f"refined{last}_median_distance_m"]
        records.append(record)
    title = f"nearest-neighbour RTM, {ARM}: held-out goals (refined = {refines[0]} PI^BB updates)"
    save_figure(learning_curve_figure(records, title), path)


def markdown(result: dict) -> str:
    a, b = result["babble"], result["query"]
    lines = [
        "# Goal babbling and the nearest-neighbour RTM (benchmarks/bench_babble.py)",
        "",
        f"Machine: {result['machine']}; numpy threads pinned to 1 per process. "
        f"{'QUICK run: not comparable.' if result['quick'] else ''}",
        "",
        "## Babbling (random strategy, fixed start, 3-DOF planar:0.5,0.3,0.2)",
        "",
        "| measure | value | target |",
        "|---|---|---|",
        f"| goals | {a['goals']} | 5000 |",
        f"| local backend, 2 workers: wall time (best of {len(a['local_wall_all_s'])}) "
        f"| {a['local_wall_s']:.2f} s | <= 30 s |",
        f"| serial backend: wall time | {a['serial_wall_s']:.2f} s | |",
        f"| training the default (amortised) model after babbling, 1 process "
        f"| {a['amortised_training_s']:.1f} s | |",
        f"| babbled tasks reaching their goal | {100 * a['babble_success_rate']:.1f} % | |",
        f"| median babbled distance | {1000 * a['babble_median_distance_m']:.2f} mm | |",
        f"| mean PI^BB updates per task | {a['mean_updates']:.1f} | |",
        f"| store: local == serial | {a['local_equals_serial']} | identical |",
    ]
    if "ray_wall_s" in a:
        lines += [
            f"| Ray local cluster (2 CPUs), run only (best of {len(a['ray_wall_all_s'])}) "
            f"| {a['ray_wall_s']:.2f} s "
            f"({a['ray_over_local']:.2f}x local) | <= 2x local |",
            f"| Ray start-up (ray.init) | {a['ray_startup_s']:.2f} s | |",
            f"| Ray incl. start-up | {a['ray_wall_with_startup_s']:.2f} s "
            f"({a['ray_with_startup_over_local']:.2f}x local) | |",
            f"| store: ray == serial | {a['ray_equals_serial']} | identical |",
        ]
    lines += [
        "",
        "## Nearest-neighbour query",
        "",
        "| measure | value | target |",
        "|---|---|---|",
        f"| examples in the model | {b['n_examples']} | |",
        f"| single query, median | {b['single_query_median_ms']:.4f} ms | <= 0.2 ms |",
        f"| single query, p95 | {b['single_query_p95_ms']:.4f} ms | |",
        f"| batched ({b['batched_goals']} goals) | {b['batched_goals_per_s']:,.0f} goals/s "
        "| >= 100,000 goals/s |",
        "",
        f"## Learning curve ({result['n_eval']} held-out goals uniform over the reachable set, "
        "R_c = 10 mm)",
        "",
    ]
    refines = result["refines"]
    head = "| tasks | examples | one-shot success | median | p95 | mean cost |"
    rule = "|---|---|---|---|---|---|"
    for u in refines:
        head += f" refined {u}: success | median | mean cost |"
        rule += "---|---|---|"
    lines += [head, rule]
    for row in result["learning_curve"]:
        line = (
            f"| {row['n_tasks']} | {row['n_examples']} | {100 * row['success_rate']:.1f} % | "
            f"{1000 * row['median_distance_m']:.1f} mm | {1000 * row['p95_distance_m']:.1f} mm | "
            f"{row['mean_cost']:.2f} |"
        )
        for u in refines:
            line += (
                f" {100 * row[f'refined{u}_success_rate']:.1f} % | "
                f"{1000 * row[f'refined{u}_median_distance_m']:.2f} mm | "
                f"{row[f'refined{u}_mean_cost']:.2f} |"
            )
        lines.append(line)
    last = result["learning_curve"][-1]
    if "scratch_mean_cost" in last:
        lines += [
            "",
            f"PI^BB from scratch on the same goals (babbling settings): mean cost "
            f"{last['scratch_mean_cost']:.2f}, success {100 * last['scratch_success_rate']:.1f} %.",
        ]
    lines += ["", f"Figure: `benchmarks/results/{result['name']}_learning_curve.png`.", ""]
    if result.get("strategies"):
        lines += [
            f"## Strategies ({result['babble']['goals']} tasks each, local backend, 2 workers)",
            "",
            "| strategy | wall | one-shot success | median | p95 | refined 10: success | median |",
            "|---|---|---|---|---|---|---|",
        ]
        for row in result["strategies"]:
            lines.append(
                f"| {row['strategy']} | {row['wall_s']:.1f} s | "
                f"{100 * row['one_shot_success_rate']:.1f} % | "
                f"{1000 * row['one_shot_median_distance_m']:.1f} mm | "
                f"{1000 * row['one_shot_p95_distance_m']:.1f} mm | "
                f"{100 * row['refined10_success_rate']:.1f} % | "
                f"{1000 * row['refined10_median_distance_m']:.2f} mm |"
            )
        lines.append("")
    if result.get("varying_starts"):
        lines += [
            f"## Varying starts (held-out goals with starts uniform in [-pi/2, pi/2], "
            f"{result['babble']['goals']} tasks)",
            "",
            "| model | one-shot success | median | p95 | refined 10: success | median |",
            "|---|---|---|---|---|---|",
        ]
        for row in result["varying_starts"]:
            lines.append(
                f"| {row['model']} | {100 * row['one_shot_success_rate']:.1f} % | "
                f"{1000 * row['one_shot_median_distance_m']:.1f} mm | "
                f"{1000 * row['one_shot_p95_distance_m']:.1f} mm | "
                f"{100 * row['refined10_success_rate']:.1f} % | "
                f"{1000 * row['refined10_median_distance_m']:.2f} mm |"
            )
        lines.append("")
    if result.get("hindsight"):
        lines += [
            f"## Hindsight ({result['babble']['goals']} tasks, fixed start, one-shot)",
            "",
            "| NN keyed by | examples | model arrays | success | median | p95 |",
            "|---|---|---|---|---|---|",
        ]
        for row in result["hindsight"]:
            lines.append(
                f"| {row['keys']} | {row['n_examples']} | {row['model_mb']:.1f} MB | "
                f"{100 * row['success_rate']:.1f} % | {1000 * row['median_distance_m']:.1f} mm | "
                f"{1000 * row['p95_distance_m']:.1f} mm |"
            )
        lines.append("")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--no-ray", action="store_true")
    args = parser.parse_args()
    goals = 600 if args.quick else 5000
    n_eval = 200 if args.quick else 1000
    sizes = [150, 300, 600] if args.quick else [250, 500, 1000, 2000, 5000]
    refines = [10, 30]
    ray = not args.no_ray
    if ray:
        try:
            import ray as _ray  # noqa: F401
        except ImportError:
            ray = False
    name = "babble_quick" if args.quick else "babble"
    workdir = Path(tempfile.mkdtemp(prefix="bench_babble_"))
    try:
        result = {
            "quick": args.quick,
            "name": name,
            "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, "
            f"Python {sys.version.split()[0]}, numpy {np.__version__}, rtla {rtla.__version__}",
            "n_eval": n_eval,
            "refines": refines,
        }
        print("babbling ...", file=sys.stderr)
        result["babble"] = babble_timing(goals, workdir, ray)
        print("queries ...", file=sys.stderr)
        result["query"] = query_timing(workdir / "local", 20_000 if args.quick else 100_000)
        print("learning curve ...", file=sys.stderr)
        result["learning_curve"] = learning_curve(workdir / "local", sizes, n_eval, refines)
        print("strategies ...", file=sys.stderr)
        result["strategies"] = strategies(goals, workdir, n_eval)
        print("varying starts ...", file=sys.stderr)
        result["varying_starts"] = varying_starts(goals, workdir, n_eval)
        print("hindsight ...", file=sys.stderr)
        result["hindsight"] = hindsight_ablation(goals, workdir, n_eval)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    figure(result["learning_curve"], refines, RESULTS / f"{name}_learning_curve.png")
    (RESULTS / f"{name}.json").write_text(json.dumps(result, indent=2) + "\n")
    (RESULTS / f"{name}.md").write_text(markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())

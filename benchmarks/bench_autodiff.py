"""The amortised model's two trainers: hand-derived numpy gradients against PyTorch autograd.

:class:`rtla.rtm.amortised.AmortisedRTM` trains with ``trainer="numpy"`` (hand-written
backpropagation and cost gradients, the default) or ``trainer="torch"``
(:mod:`rtla.rtm.amortised.autodiff`: the same loop, schedules, initial weights and goal
batches, the gradient by autograd through the cost written once; inference stays numpy).
For each case both trainers train the same settings with the same seed:

* ``3dof`` -- planar (0.5, 0.3, 0.2), fixed start;  ``human`` -- fixed start;
* ``3dof-varying`` -- planar, random starts (``start_mode="varying"``);
* ``panda``, ``ur5`` -- URDF chains (position limits), fixed start, the defaults
  bench_spatial trains them with;
* ``panda-kinetic`` -- Panda with the velocity/acceleration/jerk limits in the cost
  (``limit_kinds``): torch trains on them, numpy cannot (its cost has no such term);
  both models are also judged as bench_limits judges its RTM rows (time-scaled by
  ``--duration auto``, every limit checked at 1 kHz; needs MuJoCo and ruckig).

Scored on held-out goals (planar: sample_goals; spatial: FK of configurations uniform
within the limits): one-shot within R_c and 5 mm, median error, mean cost (eq. 3 of the
task, every term it charges), training wall and CPU time per step (one thread), single-
and batched-query time (numpy inference for both). Plus the gradient check: autograd
against the hand-derived gradient on the same weights and batch (float64).

Run from the repository root (needs the ``autodiff`` extra; skips without torch)::

    .venv/bin/python benchmarks/bench_autodiff.py [--steps N] [--spatial-steps N] [--jobs J]

``--steps`` (planar cases) and ``--spatial-steps`` (spatial ones) apply to both trainers
(the same budget: a fair comparison at fewer steps than the 6000 default); ``--jobs`` runs
that many trainings at once (each single-threaded, in its own process). Every finished
training is kept in ``results/autodiff/rows.jsonl`` and reused by a rerun of the same
command. Writes ``benchmarks/results/autodiff.json`` and ``.md``.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor, as_completed  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

import rtla  # noqa: E402
from _report import RESULTS, machine_description, write_report  # noqa: E402
from rtla.rtm import load_model, save_model  # noqa: E402
from rtla.rtm.amortised import AmortisedRTM, AmortisedSettings  # noqa: E402
from rtla.rtm.amortised.network import MLP  # noqa: E402
from rtla.rtm.amortised.training import TaskSampler, training_gradient  # noqa: E402
from rtla.sampling import sample_goals, sample_starts  # noqa: E402

TARGET_RATIO = 1.5
KINETIC = ("position", "velocity", "acceleration", "jerk")
#: case -> (arm spec, AmortisedSettings fields, ReachSettings fields)
CASES: dict[str, tuple[str, dict[str, Any], dict[str, Any]]] = {
    "3dof": ("planar:0.5,0.3,0.2", {}, {}),
    "human": ("human", {}, {}),
    "3dof-varying": ("planar:0.5,0.3,0.2", {"start_mode": "varying"}, {}),
    "panda": ("panda", {}, {}),
    "ur5": ("ur5", {}, {}),
    "panda-kinetic": ("panda", {}, {"limit_kinds": KINETIC}),
}
TRAINERS = ("numpy", "torch")


def held_out(case: str, count: int) -> rtla.ReachTask:
    """The held-out tasks of a case (fixed seed)."""
    spec, training, reach = CASES[case]
    arm = rtla.arm_from_spec(spec)
    rng = np.random.default_rng(2026)
    if arm.reachable_annulus() is not None:
        goals = sample_goals(arm, count, rng)
    else:  # as bench_spatial: FK of configurations uniform within the limits
        goals = arm.forward(rng.uniform(*arm.sampling_range().T, (count, arm.n_joints)))
    if training.get("start_mode") == "varying":
        spread = AmortisedSettings().start_range
        starts = sample_starts(arm, count, rng, (-spread, spread))
    else:
        starts = np.broadcast_to(arm.default_start(), (count, arm.n_joints))
    settings = rtla.ReachSettings(allow_unreachable=True, **reach)
    return rtla.ReachTask(arm, goals, np.ascontiguousarray(starts), settings=settings)


def query_times(model: AmortisedRTM, task: rtla.ReachTask) -> tuple[float, float]:
    """Median single-goal predict (ms) and goals per second in a batch of 100,000."""
    goals, starts = task.goal, task.start
    single = []
    for i in range(200):
        j = i % goals.shape[0]
        began = time.perf_counter()
        model.predict(goals[j], starts[j])
        single.append(time.perf_counter() - began)
    reps = max(1, 100_000 // goals.shape[0])
    many_goals, many_starts = np.tile(goals, (reps, 1)), np.tile(starts, (reps, 1))
    began = time.perf_counter()
    model.predict(many_goals, many_starts)
    return 1e3 * float(np.median(single)), many_goals.shape[0] / (time.perf_counter() - began)


def judged(model: AmortisedRTM, task: rtla.ReachTask, count: int) -> dict:
    """bench_limits' judgement of the first ``count`` reaches (time-scaled, every limit)."""
    sys.path.insert(0, str(Path(__file__).parent))
    import bench_limits

    starts = np.ascontiguousarray(task.start[:count])
    task = rtla.ReachTask(task.arm, task.goal[:count], starts, settings=task.settings)
    thetas = model.predict(task.goal, starts)
    outcome = task.evaluate(thetas)
    result = bench_limits.judge(
        task.arm,
        task.settings,
        starts,
        thetas,
        outcome["final_configuration"],
        outcome["distance"],
        task.radius,
    )
    keys = ("within_rc", "every_limit_holds", "median_duration_s", "ratio_to_ruckig_rest_median")
    return {key: result[key] for key in keys}


def run(case: str, trainer: str, args: argparse.Namespace) -> dict:
    """Train one model, score it; runs in a worker process (its own CPU clock)."""
    import torch

    torch.set_num_threads(1)
    spec, training, reach = CASES[case]
    arm = rtla.arm_from_spec(spec)
    task = held_out(case, args.test_goals)
    settings = rtla.ReachSettings(**reach)
    options = {**training, "trainer": trainer}
    steps = args.spatial_steps if arm.dim == 3 else args.steps
    if steps is not None:
        options["steps"] = steps
    wall, cpu = time.perf_counter(), time.process_time()
    model = AmortisedRTM(arm, settings, **options).fit(seed=args.seed)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    steps = model.training.steps
    thetas = model.predict(task.goal, task.start)
    outcome = task.evaluate(thetas)
    error = np.asarray(outcome["distance"])
    single_ms, per_s = query_times(model, task)
    row = {
        "case": case,
        "arm": spec,
        "trainer": trainer,
        "steps": steps,
        "one_shot_success": float(np.mean(error < task.radius)),
        "within_5mm": float(np.mean(error < 0.005)),
        "median_error_mm": 1e3 * float(np.median(error)),
        "mean_cost": float(np.mean(outcome["cost"])),
        "mean_limit_term": float(np.mean(outcome["limits"])),
        "training_s": wall,
        "per_step_ms": 1e3 * wall / steps,
        "cpu_per_step_ms": 1e3 * cpu / steps,
        "query_single_ms": single_ms,
        "query_goals_per_s": per_s,
        "load_average": load(),
    }
    if case == "panda-kinetic" and args.judge:
        row["limits_judged"] = judged(model, task, args.judge)
    with tempfile.TemporaryDirectory() as tmp:  # the npz + JSON round trip
        loaded = load_model(save_model(model, Path(tmp) / "m"))
        row["npz_round_trip_identical"] = bool(
            np.array_equal(loaded.predict(task.goal[:200]), model.predict(task.goal[:200]))
        )
    print(
        f"[{case}] {trainer}: one-shot {row['one_shot_success']:.4f}, 5 mm "
        f"{row['within_5mm']:.4f}, median {row['median_error_mm']:.3f} mm, cost "
        f"{row['mean_cost']:.4f}, {wall:.0f} s ({row['cpu_per_step_ms']:.2f} ms CPU/step)",
        flush=True,
    )
    return row


def gradient_check(case: str) -> float:
    """Autograd against the hand-derived gradient (float64, perturbed initial weights,
    k_T = 1e3, soft min tau = 0.1): max over weight arrays of max |diff| / max |numpy|."""
    from rtla.rtm.amortised.autodiff import TorchStepper

    spec, training, reach = CASES[case]
    arm = rtla.arm_from_spec(spec)
    settings = AmortisedSettings(batch=256, validation_goals=0, **training)
    model = AmortisedRTM(arm, rtla.ReachSettings(**reach), settings)
    rng = np.random.default_rng(7)
    sizes = [model.n_inputs, *[settings.hidden] * settings.layers, model.n_outputs]
    weights = [
        w.astype(float) + 0.02 * rng.normal(size=w.shape)
        for w in MLP.initialise(sizes, rng, 0.5).weights
    ]
    sampler = TaskSampler(arm, rng)
    goals = sampler.goals(settings.batch, rng)
    if settings.start_mode == "varying":
        starts = sampler.starts(settings.batch, settings.start_range, rng)
    else:
        starts = np.broadcast_to(model.fixed_start, (settings.batch, arm.n_joints)).copy()
    model.net = MLP([w.copy() for w in weights])
    reference = training_gradient(model, goals, starts, 1e3, 0.1)
    model.net = MLP([w.copy() for w in weights])
    ours = TorchStepper(model).gradient(goals, starts, 1e3, 0.1)
    return max(
        float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-30))
        for a, b in zip(ours, reference, strict=True)
    )


def summarise(rows: list[dict]) -> list[dict]:
    """Per case: torch / numpy time ratios and the differences in results."""
    out = []
    for case in dict.fromkeys(r["case"] for r in rows):
        pair = {r["trainer"]: r for r in rows if r["case"] == case}
        if set(pair) != set(TRAINERS):
            continue
        numpy_row, torch_row = pair["numpy"], pair["torch"]
        out.append(
            {
                "case": case,
                "cpu_ratio": torch_row["cpu_per_step_ms"] / numpy_row["cpu_per_step_ms"],
                "wall_ratio": torch_row["per_step_ms"] / numpy_row["per_step_ms"],
                "one_shot_difference": torch_row["one_shot_success"]
                - numpy_row["one_shot_success"],
                "query_ratio": torch_row["query_single_ms"] / numpy_row["query_single_ms"],
            }
        )
    return out


def markdown(report: dict) -> str:
    """The results table, the ratios and the gradient check."""
    meta = report["meta"]
    lines = [
        "# The amortised model's trainers: numpy (hand-derived) against torch (autograd)",
        "",
        f"Every case and trainer: {meta['steps_note']}, batch 1024, 8 heads, posture output, "
        f"seed {meta['seed']}; {meta['test_goals']} held-out goals; numpy inference for both. "
        f"One thread per training (torch {meta['torch']}, numpy {meta['numpy']}); "
        f"{meta['machine']}, {meta['jobs']} training(s) at once, shared with other jobs "
        f"(load average {meta['load_before']} before, {meta['load_after']} after this run; "
        f"{meta['reused']} trainings reused from an interrupted run of the same command, "
        "results/autodiff/rows.jsonl: wall times indicative, CPU time per step is the "
        "steadier measure). "
        f"Run: `{meta['command']}`.",
        "",
        "| case | arm | trainer | one-shot within R_c | within 5 mm | median err mm | mean cost "
        "| train s (wall) | ms/step (wall) | ms/step (CPU) | query ms | goals/s batched |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in report["rows"]:
        lines.append(
            f"| {r['case']} | {r['arm']} | {r['trainer']} | {r['one_shot_success']:.1%} "
            f"| {r['within_5mm']:.1%} | {r['median_error_mm']:.3f} | {r['mean_cost']:.4f} "
            f"| {r['training_s']:.0f} | {r['per_step_ms']:.1f} | {r['cpu_per_step_ms']:.1f} "
            f"| {r['query_single_ms']:.3f} | {r['query_goals_per_s']:,.0f} |"
        )
    lines += [
        "",
        "Torch / numpy (CPU time per step, wall time per step, single-goal query time) and "
        "the difference in one-shot success (torch - numpy):",
        "",
        "| case | CPU ratio | wall ratio | query ratio | one-shot difference |",
        "|---|---|---|---|---|",
    ]
    for s in report["summary"]:
        lines.append(
            f"| {s['case']} | {s['cpu_ratio']:.2f} | {s['wall_ratio']:.2f} "
            f"| {s['query_ratio']:.2f} | {100 * s['one_shot_difference']:+.1f} pt |"
        )
    judged_rows = [r for r in report["rows"] if "limits_judged" in r]
    if judged_rows:
        lines += [
            "",
            "panda-kinetic: the cost charges the velocity, acceleration and jerk limits "
            "(only torch trains on them). Mean limit term of the task at the nominal "
            "duration, and bench_limits' judgement of the first "
            f"{meta['judge']} reaches (time-scaled by "
            "--duration auto, every limit checked at 1 kHz):",
            "",
            "| trainer | mean limit term | within R_c | every limit holds | median T s "
            "| vs ruckig (rest) |",
            "|---|---|---|---|---|---|",
        ]
        for r in judged_rows:
            j = r["limits_judged"]
            lines.append(
                f"| {r['trainer']} | {r['mean_limit_term']:.3g} | {j['within_rc']:.1%} "
                f"| {j['every_limit_holds']:.1%} | {j['median_duration_s']:.3f} "
                f"| {j['ratio_to_ruckig_rest_median']:.2f} |"
            )
    lines += [
        "",
        "Gradient check (float64, perturbed initial weights, k_T = 1e3, tau = 0.1, 256 "
        "tasks): max over weight arrays of max |autograd - hand-derived| / max |hand-derived|:",
        "",
        "| case | relative difference |",
        "|---|---|",
    ]
    lines += [f"| {case} | {value:.1e} |" for case, value in report["gradient_checks"].items()]
    verdict = report["verdict"]
    lines += [
        "",
        f"Criteria of issue 13.6: training time torch <= {TARGET_RATIO}x numpy (CPU): "
        f"{'met' if verdict['time'] else 'not met'}; query time unchanged (numpy inference "
        f"for both; ratios above are noise): {'met' if verdict['query'] else 'not met'}; "
        "npz + JSON round trip predicts identically: "
        f"{'yes' if verdict['round_trip'] else 'no'}.",
    ]
    return "\n".join(lines) + "\n"


def load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    parser.add_argument("--steps", type=int, default=None, help="per planar training (6000)")
    parser.add_argument("--spatial-steps", type=int, default=None, help="per spatial one")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=1, help="trainings at once")
    parser.add_argument("--judge", type=int, default=200, help="panda-kinetic reaches judged")
    parser.add_argument("--quick", action="store_true", help="smoke run (not comparable)")
    args = parser.parse_args()
    if importlib.util.find_spec("torch") is None:
        print("bench_autodiff: torch is not installed (pip install 'rtla[autodiff]'); skipped")
        return
    if args.quick:
        args.steps, args.spatial_steps, args.judge = 30, 30, 10
    args.test_goals = 200 if args.quick else 1000
    if importlib.util.find_spec("mujoco") is None or importlib.util.find_spec("ruckig") is None:
        args.judge = 0
    before = load()
    # not panda-kinetic: the numpy cost has no kinetic-limit term to compare with
    checks = {case: gradient_check(case) for case in args.cases if not CASES[case][2]}
    # every finished training is kept (rows.jsonl); a rerun of the same command reuses them
    partial = RESULTS / ("autodiff_quick" if args.quick else "autodiff") / "rows.jsonl"
    partial.parent.mkdir(parents=True, exist_ok=True)
    key = {"steps": args.steps, "spatial_steps": args.spatial_steps, "seed": args.seed}
    done = {}
    if partial.exists():
        for line in partial.read_text().splitlines():
            entry = json.loads(line)
            if entry["key"] == key:
                done[(entry["row"]["case"], entry["row"]["trainer"])] = entry["row"]
    jobs = [(c, t) for c in args.cases for t in TRAINERS if (c, t) not in done]
    reused = len(args.cases) * len(TRAINERS) - len(jobs)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run, case, trainer, args) for case, trainer in jobs]
        for future in as_completed(futures):
            row = future.result()
            done[(row["case"], row["trainer"])] = row
            with partial.open("a") as file:
                file.write(json.dumps({"key": key, "row": row}) + "\n")
    rows = [done[(c, t)] for c in args.cases for t in TRAINERS]
    import torch

    summary = summarise(rows)
    command = "python benchmarks/bench_autodiff.py" + "".join(f" {flag}" for flag in sys.argv[1:])
    default = AmortisedSettings().steps
    steps = args.steps or default
    spatial = args.spatial_steps or default
    report = {
        "meta": {
            "machine": machine_description(),
            "torch": torch.__version__,
            "numpy": np.__version__,
            "threads": 1,
            "jobs": args.jobs,
            "steps": steps,
            "spatial_steps": spatial,
            "steps_note": f"{steps} steps (planar), {spatial} (spatial)"
            + (
                f" (the default is {default}; the same budget for both trainers)"
                if default not in (steps, spatial) or steps != spatial
                else ""
            ),
            "seed": args.seed,
            "test_goals": args.test_goals,
            "judge": args.judge,
            "reused": reused,
            "load_before": before,
            "load_after": load(),
            "command": command,
        },
        "rows": rows,
        "summary": summary,
        "gradient_checks": checks,
        "verdict": {
            "time": all(s["cpu_ratio"] <= TARGET_RATIO for s in summary),
            "query": all(0.5 <= s["query_ratio"] <= 2.0 for s in summary),
            "round_trip": all(r["npz_round_trip_identical"] for r in rows),
        },
    }
    text = markdown(report)
    write_report("autodiff_quick" if args.quick else "autodiff", report, text)
    print(text)


if __name__ == "__main__":
    sys.exit(main())

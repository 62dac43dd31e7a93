"""bench_peers part (c): scaling curves, and the solve-overhead row of issue 11 item 4.

Cost evaluations per second against joints (planar arms of N equal links, 1 m in all),
basis functions (human arm) and batch size; solve time against joints (one goal, 100
updates, rtla.solve and the minimal PI^BB yardstick); babbling goals per second against
workers (serial, local 1 and 2, Ray on 2 CPUs when installed); nearest-neighbour model
fitting time and one-shot success against the number of babbled goals.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import rtla
from _peers_optim import make_task, minimal_pibb, minimal_pibb_inline
from rtla.sampling import sample_goals

JOINTS = (2, 5, 10, 20, 50, 100)
BASES = (3, 5, 10, 20, 30)
BATCHES = (1, 10, 100, 1_000, 10_000, 100_000)


def planar(n: int) -> rtla.PlanarArm:
    return rtla.arm_from_spec("planar:" + ",".join([f"{1.0 / n:.6g}"] * n))


def best_of(function: Callable[[], object], repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - started)
    return best


def evaluations_per_s(task: rtla.ReachTask, samples: int, repeats: int = 3) -> float:
    thetas = np.random.default_rng(0).normal(0.0, 3.0, (samples, *task.theta_shape))
    task.cost(thetas[:2])
    return samples / best_of(lambda: task.cost(thetas), repeats)


def cost_scaling(samples: int) -> dict:
    human = rtla.arm_from_spec("human")
    return {
        "joints": {n: evaluations_per_s(make_task(planar(n), (0.3, 0.3)), samples) for n in JOINTS},
        "basis": {
            b: evaluations_per_s(rtla.ReachTask(human, (0.3, 0.3), n_basis=b), samples)
            for b in BASES
        },
        "batch": {
            s: evaluations_per_s(make_task(human, (0.3, 0.3)), s, repeats=5 if s < 1e4 else 3)
            for s in BATCHES
            if s <= max(samples, 1000) * 10
        },
    }


def solve_overhead(n_goals: int, repeats: int) -> dict:
    """Issue 11 item 4: rtla.solve (100 updates, human arm) against the minimal PI^BB on
    the same goals in the same process, calls interleaved, fastest of ``repeats`` each."""
    arm = rtla.arm_from_spec("human")
    goals = sample_goals(arm, n_goals, np.random.default_rng(5))
    tasks = [make_task(arm, g) for g in goals]
    methods = {
        "rtla.solve": lambda i: rtla.solve(tasks[i], seed=i),
        "minimal PI^BB on task.cost": lambda i: minimal_pibb(tasks[i], seed=i),
        "minimal PI^BB, inline cost": lambda i: minimal_pibb_inline(tasks[i], seed=i),
    }
    for method in methods.values():
        method(0)
    best = {name: np.full(n_goals, np.inf) for name in methods}
    cpu = {name: np.full(n_goals, np.inf) for name in methods}  # this thread's CPU time
    for _ in range(repeats):
        for i in range(n_goals):
            for name, method in methods.items():
                started, cpu_started = time.perf_counter(), time.thread_time()
                method(i)
                cpu[name][i] = min(cpu[name][i], time.thread_time() - cpu_started)
                best[name][i] = min(best[name][i], time.perf_counter() - started)
    success = {
        "rtla.solve": float(np.mean([rtla.solve(t, seed=i).success for i, t in enumerate(tasks)])),
        "minimal PI^BB on task.cost": float(
            np.mean([t.success(minimal_pibb(t, seed=i)) for i, t in enumerate(tasks)])
        ),
        "minimal PI^BB, inline cost": float(
            np.mean([t.success(minimal_pibb_inline(t, seed=i)) for i, t in enumerate(tasks)])
        ),
    }
    median = {name: float(np.median(times)) for name, times in best.items()}
    median_cpu = {name: float(np.median(times)) for name, times in cpu.items()}
    return {
        "goals": n_goals,
        "repeats": repeats,
        "median_s": median,
        "median_cpu_s": median_cpu,
        "cpu_ratio_to_inline_yardstick": median_cpu["rtla.solve"]
        / median_cpu["minimal PI^BB, inline cost"],
        "success_rate": success,
        "ratio_to_task_cost_yardstick": median["rtla.solve"] / median["minimal PI^BB on task.cost"],
        "ratio_to_inline_yardstick": median["rtla.solve"] / median["minimal PI^BB, inline cost"],
    }


def solve_scaling(repeats: int) -> dict:
    rows = {}
    for n in JOINTS:
        arm = planar(n)
        task = make_task(arm, sample_goals(arm, 1, np.random.default_rng(n))[0])
        rtla.solve(task, seed=0, updates=2)
        rows[n] = {
            "rtla_solve_s": best_of(lambda t=task: rtla.solve(t, seed=0), repeats),
            "minimal_pibb_s": best_of(lambda t=task: minimal_pibb(t, seed=0), repeats),
        }
    return rows


def babbling(goals: int, sizes: tuple[int, ...], n_eval: int, ray: bool) -> dict:
    """Babbling goals/s against workers, and the NN model against babbled goals."""
    from rtla.babbling import BabbleConfig, examples_from_store, fit_nearest, run_babble
    from rtla.evaluate import heldout_goals
    from rtla.rtm import load_model
    from rtla.store import BabbleStore

    config = BabbleConfig(arm="planar:0.5,0.3,0.2", goals=goals)
    out: dict = {"goals": goals, "arm": config.arm, "workers": {}}
    runs = [
        ("serial", "serial", None),
        ("local, 1 worker", "local", 1),
        ("local, 2 workers", "local", 2),
    ]
    if ray:
        runs.append(("Ray, 2 workers (start-up excluded)", "ray", 2))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for label, backend, workers in runs:
            target = folder / label.split(",")[0].split(" ")[0] / str(workers)
            try:
                ray_backend = None
                if backend == "ray":
                    from rtla.parallel import RayBackend

                    ray_backend = RayBackend(workers=2)  # start the cluster, not timed
                started = time.perf_counter()
                run_babble(config, target, backend=backend, workers=workers, model_kind="nearest")
                seconds = time.perf_counter() - started
                if ray_backend is not None:
                    ray_backend.close()
                out["workers"][label] = {"wall_s": seconds, "goals_per_s": goals / seconds}
            except Exception as error:
                out["workers"][label] = {"error": f"{type(error).__name__}: {error}"[:300]}
            if backend == "serial":
                model_dir = target
        full = load_model(model_dir)
        held, starts = heldout_goals(full, n_eval, seed=0)
        curve = []
        with BabbleStore.open(model_dir / "babble.sqlite") as store:
            chunk = store.run["chunk_size"]
            for size in sizes:
                examples = examples_from_store(store, before_chunk=int(np.ceil(size / chunk)))
                started = time.perf_counter()
                model = fit_nearest(full.arm, full.settings, examples)
                fit_s = time.perf_counter() - started
                task = model.task(held, starts, allow_unreachable=True)
                success = task.success(model.predict(held, starts))
                curve.append(
                    {
                        "babbled_goals": int(examples["n_tasks"]),
                        "fit_s": fit_s,
                        "one_shot_success_rate": float(np.mean(success)),
                    }
                )
        out["learning_curve"] = curve
        shutil.rmtree(folder, ignore_errors=True)
    return out

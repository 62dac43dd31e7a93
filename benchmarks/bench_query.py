"""Query time of the reach task models: one goal per call, and batched.

Run from the repository root (needs the ``mujoco`` and, for the Panda, ``robots`` extras)::

    .venv/bin/python benchmarks/bench_query.py [--quick] [--arms 3dof,human,panda]

It pins numpy's thread pools to one thread and writes ``benchmarks/results/query.json``
and ``query.md``. For each arm of bench_dynamic (planar 3-DOF (0.5, 0.3, 0.2) and human
at T = 0.5 s, the Panda at T = 1 s), from the default start: the default amortised model
(128 x 4 hidden, 8 heads) and the servo-corrected model on it (its correction fitted on
MuJoCo roll-outs), each with the default 2 aim corrections and with none:

* single: ``model.predict(goal)`` for 500 held-out goals, one call each (after 20
  warm-up calls): median and mean wall time, median CPU time of the process;
* batched: goals/s of one ``model.predict`` call on 1,000 goals, the fastest of 5.

Training budgets are small: a query's work does not depend on them (the same network
shapes, the same aim passes), only its precision, which bench_dynamic and bench_peers
measure. The 1-minute load average is noted at the start and the end of each arm.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402

import numpy as np  # noqa: E402

import rtla  # noqa: E402
from _report import machine_description, write_report  # noqa: E402
from rtla.rollout.mujoco import MujocoRollout  # noqa: E402
from rtla.rtm import AmortisedRTM, ServoCorrectedRTM  # noqa: E402
from rtla.sampling import sample_goals  # noqa: E402

ARMS = {"3dof": ("planar:0.5,0.3,0.2", 0.5), "human": ("human", 0.5), "panda": ("panda", 1.0)}
#: Aim corrections timed: the default, and the network's answer alone.
AIMS = (rtla.rtm.AmortisedSettings().aim_corrections, 0)


def _timings(model, goals: np.ndarray, starts: np.ndarray, singles: int) -> dict:
    """Single-goal (wall and CPU) and batched timings of ``model.predict``."""
    for goal in goals[:20]:
        model.predict(goal)
    wall, cpu = [], []
    for goal in goals[:singles]:
        t0, c0 = time.perf_counter(), time.process_time()
        model.predict(goal)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    batched = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        model.predict(goals, starts)
        batched = min(batched, time.perf_counter() - t0)
    return {
        "single_median_ms": 1e3 * float(np.median(wall)),
        "single_mean_ms": 1e3 * float(np.mean(wall)),
        "single_cpu_median_ms": 1e3 * float(np.median(cpu)),
        "batched_goals_per_s": len(goals) / batched,
    }


def benchmark_arm(label: str, steps: int, samples: int, n_goals: int, singles: int) -> dict:
    spec, duration = ARMS[label]
    arm = rtla.arm_from_spec(spec)
    settings = rtla.ReachSettings(duration=duration)
    load_start = os.getloadavg()[0]
    base = AmortisedRTM(arm, settings, steps=steps, batch=256, validation_goals=0).fit(seed=0)
    simulator = MujocoRollout.for_arm(arm, settings.basis())
    servo = ServoCorrectedRTM(arm, settings, base=base, rounds=1, samples=samples, steps=steps)
    servo.fit(simulator, seed=1)
    goals = sample_goals(arm, n_goals, np.random.default_rng(12345))
    starts = np.broadcast_to(arm.default_start(), (n_goals, arm.n_joints))
    row: dict = {"arm": spec, "duration_s": duration, "load_average_start": load_start}
    for aim in AIMS:
        base.training = replace(base.training, aim_corrections=aim)
        row[f"amortised_aim_{aim}"] = _timings(base, goals, starts, singles)
        row[f"servo_corrected_aim_{aim}"] = _timings(servo, goals, starts, singles)
    row["load_average_end"] = os.getloadavg()[0]
    print(label, {k: v for k, v in row.items() if k.endswith("_2")}, flush=True)
    return row


def markdown(report: dict) -> str:
    lines = [
        "# Query time of the reach task models",
        "",
        f"`benchmarks/bench_query.py` on {report['machine']}, BLAS on one thread: from the "
        f"default start, {report['singles']} held-out goals one call each (median / mean "
        "wall time, median CPU time) and one call on "
        f"{report['n_goals']:,} goals (goals/s, the fastest of 5). Amortised: the default "
        "model (128 x 4 hidden, 8 heads); servo-corrected: the same plus its learnt servo "
        "lag (`rtla.rtm.ServoCorrectedRTM`, as in bench_dynamic). Aim 2: the default query "
        "(two aim corrections); aim 0: the network's answer alone. Load: 1-minute load "
        "average at the start / end of the arm (2 cores, shared).",
        "",
        "| arm | T | model | aim | single median / mean | single CPU | batched goals/s | load |",
        "|---|---|---|---:|---:|---:|---:|---|",
    ]
    for arm in report["arms"]:
        for kind, name in (("amortised", "amortised"), ("servo_corrected", "servo-corrected")):
            for aim in AIMS:
                t = arm[f"{kind}_aim_{aim}"]
                lines.append(
                    f"| {arm['arm']} | {arm['duration_s']:g} s | {name} | {aim} "
                    f"| {t['single_median_ms']:.3f} / {t['single_mean_ms']:.3f} ms "
                    f"| {t['single_cpu_median_ms']:.3f} ms | {t['batched_goals_per_s']:,.0f} "
                    f"| {arm['load_average_start']:.1f} / {arm['load_average_end']:.1f} |"
                )
    lines += [
        "",
        "Target (issue 9): open-loop query <= 0.5 ms for a single goal.",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer goals, tiny training")
    parser.add_argument("--arms", default=",".join(ARMS))
    arguments = parser.parse_args()
    quick = arguments.quick
    steps, samples = (20, 50) if quick else (300, 500)
    n_goals, singles = (100, 50) if quick else (1000, 500)
    arms = [
        benchmark_arm(label, steps, samples, n_goals, singles)
        for label in arguments.arms.split(",")
    ]
    report = {
        "machine": machine_description(),
        "n_goals": n_goals,
        "singles": singles,
        "training": {"base_steps": steps, "correction_samples": samples, "rounds": 1},
        "arms": arms,
    }
    write_report("query", report, markdown(report))


if __name__ == "__main__":
    main()

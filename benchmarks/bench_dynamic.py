"""Reach task models on the servo-driven arm in MuJoCo: nominal, refined, perturbed.

Run from the repository root (needs the ``mujoco`` and, for the Panda, ``robots`` extras)::

    .venv/bin/python benchmarks/bench_dynamic.py [--quick] [--arms 3dof,human,panda]

It pins numpy's thread pools to one thread and writes ``benchmarks/results/dynamic.json``
and ``dynamic.md``. For each arm (planar 3-DOF (0.5, 0.3, 0.2) and human at T = 0.5 s,
the Panda at T = 1 s), from the default start, on 500 held-out area-uniform goals
(R_c = 1 % of the reach), executed by MuJoCo's PD servos with the default gains:

(a) the default amortised model (trained on the kinematic closed form) one-shot;
(b) the servo-corrected model (the amortised model plus the servo lag learnt from
    simulated roll-outs, :class:`rtla.rtm.ServoCorrectedRTM`) one-shot, and after 10
    theta-space refinement updates in MuJoCo;
(c) both on perturbed arms (``MujocoRollout(perturbation=SEED)``: masses and inertias
    x U(0.8, 1.2), damping x U(0.5, 2), servo gains x U(0.8, 1.2), per goal).

Training time (base + correction), query time (single and batched).
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import rtla  # noqa: E402
from _report import machine_description, merged_arm_rows, success_cell, write_report  # noqa: E402
from rtla.rollout.mujoco import MujocoRollout  # noqa: E402
from rtla.rtm import AmortisedRTM, ServoCorrectedRTM, refine  # noqa: E402
from rtla.sampling import sample_goals  # noqa: E402

ARMS = {"3dof": ("planar:0.5,0.3,0.2", 0.5), "human": ("human", 0.5), "panda": ("panda", 1.0)}


def metrics(distance: np.ndarray, radius: float) -> dict[str, float]:
    return {
        "success_rate": float(np.mean(distance < radius)),
        "median_distance_m": float(np.median(distance)),
        "p95_distance_m": float(np.percentile(distance, 95)),
    }


def benchmark_arm(label: str, n_goals: int, steps: int, samples: int) -> dict:
    spec, duration = ARMS[label]
    arm = rtla.arm_from_spec(spec)
    settings = rtla.ReachSettings(duration=duration)
    simulator = MujocoRollout.for_arm(arm, settings.basis())
    started = time.perf_counter()
    base = AmortisedRTM(arm, settings, steps=steps).fit(seed=0)
    base_time = time.perf_counter() - started
    started = time.perf_counter()
    model = ServoCorrectedRTM(arm, settings, base=base, samples=samples).fit(simulator, seed=1)
    correction_time = time.perf_counter() - started
    goals = sample_goals(arm, n_goals, np.random.default_rng(12345))
    starts = np.broadcast_to(arm.default_start(), (n_goals, arm.n_joints))
    nominal = rtla.ReachTask(arm, goals, starts, settings=settings, rollout=simulator)
    perturbed_rollout = MujocoRollout.for_arm(arm, settings.basis(), perturbation=7)
    perturbed = rtla.ReachTask(arm, goals, starts, settings=settings, rollout=perturbed_rollout)
    kinematic = rtla.ReachTask(arm, goals, starts, settings=settings)
    radius = nominal.radius
    out: dict = {"arm": spec, "duration_s": duration, "n_goals": n_goals}
    base_thetas = base.predict(goals, starts)
    thetas = model.predict(goals, starts)
    out["kinematic_model_kinematic"] = metrics(kinematic.distance(base_thetas), radius)
    out["kinematic_model_in_mujoco"] = metrics(nominal.distance(base_thetas), radius)
    out["servo_model_in_mujoco"] = metrics(nominal.distance(thetas), radius)
    started = time.perf_counter()
    refined = refine(thetas, nominal, 10, seed=3, space="theta")
    refine_time = time.perf_counter() - started
    out["servo_model_refined_10"] = metrics(nominal.distance(refined.theta), radius)
    out["refine_s_per_goal"] = refine_time / n_goals
    out["kinematic_model_perturbed"] = metrics(perturbed.distance(base_thetas), radius)
    out["servo_model_perturbed"] = metrics(perturbed.distance(thetas), radius)
    started = time.perf_counter()
    for goal in goals[:50]:
        model.predict(goal[None])
    out["query_single_ms"] = 1000 * (time.perf_counter() - started) / 50
    started = time.perf_counter()
    model.predict(goals, starts)
    out["query_batched_ms_per_goal"] = 1000 * (time.perf_counter() - started) / n_goals
    out["training_time_s"] = {"base": base_time, "correction": correction_time}
    out["correction_history"] = model.history
    print(label, out["servo_model_in_mujoco"], flush=True)
    return out


def markdown(report: dict) -> str:
    lines = [
        "# Reach task models on the servo-driven arm (MuJoCo)",
        "",
        f"`benchmarks/bench_dynamic.py` on {report['machine']}: {report['n_goals']} held-out "
        "area-uniform goals per arm, default start, R_c = 1 % of the reach, PD servos with "
        "the default gains. Kinematic = the default amortised model (trained on the closed "
        "form); servo-corrected = the same plus the servo lag learnt from "
        f"{report['samples']} x 3 simulated roll-outs (`rtla.rtm.ServoCorrectedRTM`). "
        "Perturbed: every goal on its own copy of the model (masses and inertias x "
        "U(0.8, 1.2), damping x U(0.5, 2), servo gains x U(0.8, 1.2)).",
        "",
        "| arm | T | kinematic model in MuJoCo | servo-corrected one-shot | + 10 updates in "
        "MuJoCo | kinematic, perturbed | servo-corrected, perturbed | training (base + "
        "correction) | query single / batched |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    cell = success_cell

    for arm in report["arms"]:
        t = arm["training_time_s"]
        lines.append(
            f"| {arm['arm']} | {arm['duration_s']:g} s | {cell(arm['kinematic_model_in_mujoco'])} "
            f"| {cell(arm['servo_model_in_mujoco'])} | {cell(arm['servo_model_refined_10'])} "
            f"| {cell(arm['kinematic_model_perturbed'])} | {cell(arm['servo_model_perturbed'])} "
            f"| {t['base']:.0f} + {t['correction']:.0f} s "
            f"| {arm['query_single_ms']:.2f} ms / {arm['query_batched_ms_per_goal']:.3f} ms |"
        )
    lines += [
        "",
        "Cells: success within R_c (median / p95 distance). Targets (issue 9): one-shot "
        ">= 99 % nominal, 100 % with <= 10 refinement updates, >= 95 % perturbed open loop, "
        ">= 99 % perturbed with closed-loop correction (not built yet), training <= 30 min, "
        "query <= 0.5 ms.",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100 goals, short training")
    parser.add_argument("--arms", default="3dof,human,panda")
    arguments = parser.parse_args()
    n_goals = 100 if arguments.quick else 500
    steps = 1500 if arguments.quick else rtla.rtm.AmortisedSettings().steps
    samples = 1500 if arguments.quick else 4000
    measured = [benchmark_arm(a, n_goals, steps, samples) for a in arguments.arms.split(",")]
    order = [ARMS[label][0] for label in ARMS]
    arms = measured if arguments.quick else merged_arm_rows("dynamic", measured, n_goals, order)
    report = {
        "machine": machine_description(),
        "n_goals": n_goals,
        "samples": samples,
        "arms": arms,
    }
    write_report("dynamic", report, markdown(report))


if __name__ == "__main__":
    main()

"""Spatial-arm benchmark: forward kinematics and learnt reaches of real robot arms.

Run from the repository root (needs the ``robots`` extra)::

    .venv/bin/python benchmarks/bench_spatial.py [--quick]

It pins numpy's thread pools to ONE thread (before numpy is imported) and writes
``benchmarks/results/spatial.json`` and ``benchmarks/results/spatial.md``, for the
packaged ``panda``, ``ur5`` and ``iiwa``:

(a) forward kinematics: rtla's batched numpy chain on 100,000 configurations against
    pinocchio called once per configuration (its usual use), and the largest
    difference of the two (m);
(b) cost evaluation (reach, comfort, acceleration and joint-limit terms) in
    roll-outs per second, 100,000 thetas;
(c) learning reaches from scratch with rtla's default PI^BB settings, to goals that
    are the forward kinematics of configurations drawn uniformly within the joint
    limits (so every goal is reachable): success within R_c (1 % of the reach bound),
    within 5 mm (the usual threshold of learned-IK work), median distance, median
    updates, the fraction of reaches that stay within the joint limits over the whole
    movement, and the time per goal when all goals are solved as one batch; once with
    the default restarts (9 per goal on these arms, ``PIBBSettings.restarts``) and once
    from the single start (``restarts=0``). ``--reaches`` runs only this section and
    keeps the others' numbers in the results files.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

import rtla  # noqa: E402
from _report import machine_description, write_report  # noqa: E402
from rtla.arms.robots import ROBOT_PRESETS, robot_urdf  # noqa: E402


def _median_time(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        times.append(time.perf_counter() - started)
    return float(np.median(times))


def forward_kinematics(name: str, samples: int, pin_calls: int) -> dict:
    arm = rtla.arm_from_spec(name)
    preset = ROBOT_PRESETS[name]
    rng = np.random.default_rng(0)
    q = rng.uniform(*arm.sampling_range().T, (samples, arm.n_joints))
    arm.forward(q[:10])
    ours = _median_time(lambda: arm.forward(q), 5)
    model = pin.buildModelFromUrdf(str(robot_urdf(name)))
    data = model.createData()
    tip, base = model.getFrameId(preset.tip_link), model.getFrameId(preset.base_link)
    full = np.tile(pin.neutral(model), (pin_calls, 1))
    for n, joint_name in enumerate(arm.joint_names):
        full[:, model.joints[model.getJointId(joint_name)].idx_q] = q[:pin_calls, n]

    def pinocchio_loop() -> np.ndarray:
        out = np.empty((pin_calls, 3))
        for i in range(pin_calls):
            pin.framesForwardKinematics(model, data, full[i])
            out[i] = data.oMf[base].actInv(data.oMf[tip]).translation
        return out

    reference = pinocchio_loop()
    theirs = _median_time(pinocchio_loop, 3)
    difference = float(np.max(np.abs(arm.forward(q[:pin_calls]) - reference)))
    return {
        "rtla_batched_per_s": samples / ours,
        "rtla_batched_us": 1e6 * ours / samples,
        "pinocchio_loop_per_s": pin_calls / theirs,
        "pinocchio_loop_us": 1e6 * theirs / pin_calls,
        "max_difference_m": difference,
    }


def cost_evaluation(name: str, samples: int) -> dict:
    arm = rtla.arm_from_spec(name)
    task = rtla.ReachTask(arm, arm.forward(arm.default_start()) + 0.05)
    thetas = np.random.default_rng(1).normal(0.0, 3.0, (samples, task.n_basis, arm.n_joints))
    task.evaluate(thetas[:100])
    seconds = _median_time(lambda: task.evaluate(thetas), 5)
    return {"rollouts_per_s": samples / seconds}


def reaches(name: str, n_goals: int, seed: int, restarts: int | None = None) -> dict:
    """(c) PI^BB from scratch; ``restarts`` as :class:`rtla.PIBBSettings` (None: default)."""
    arm = rtla.arm_from_spec(name)
    rng = np.random.default_rng(seed)
    goals = arm.forward(rng.uniform(*arm.sampling_range().T, (n_goals, arm.n_joints)))
    task = rtla.ReachTask(arm, goals, allow_unreachable=True)  # the bound is approximate
    started = time.perf_counter()
    result = rtla.solve(task, seed=rng, restarts=restarts)
    seconds = time.perf_counter() - started
    q = task.rollout.trajectory(result.theta, task.start).q
    distance = result.final_distance
    return {
        "n_goals": n_goals,
        "convergence_radius_m": task.radius,
        "success_rate": float(np.mean(distance < task.radius)),
        "within_5mm": float(np.mean(distance < 0.005)),
        "median_distance_m": float(np.median(distance)),
        "p95_distance_m": float(np.percentile(distance, 95)),
        "median_updates": float(np.median(result.updates)),
        "within_joint_limits": float(np.mean(np.all(arm.within_limits(q), axis=-1))),
        "time_per_goal_ms": 1000 * seconds / n_goals,
        "restarts": rtla.PIBBSettings(restarts=restarts).restarts_for(
            position_limits=task.limits is not None, from_scratch=True
        ),
        "rollouts_per_goal": float(np.nanmax(result.history["rollouts"], axis=0).mean()),
        "load_average": os.getloadavg()[0],
    }


def reach_task_model(name: str, steps: int, n_goals: int) -> dict:
    """(d) The amortised reach task model on held-out goals, one-shot and refined."""
    from rtla.evaluate import evaluate_model
    from rtla.rtm.amortised import AmortisedRTM

    arm = rtla.arm_from_spec(name)
    started = time.perf_counter()
    model = AmortisedRTM(arm, steps=steps).fit(seed=0)
    training = time.perf_counter() - started
    rng = np.random.default_rng(1)
    goals = arm.forward(rng.uniform(*arm.sampling_range().T, (n_goals, arm.n_joints)))
    starts = np.broadcast_to(arm.default_start(), (n_goals, arm.n_joints))
    report = evaluate_model(model, goals, starts, refine_updates=10, seed=2, scratch=False)
    one_shot, refined = report["one_shot"], report["refined"]
    return {
        "steps": steps,
        "training_time_s": training,
        "n_goals": n_goals,
        "one_shot_success_rate": one_shot["success_rate"],
        "one_shot_median_distance_m": one_shot["median_distance_m"],
        "one_shot_within_5mm": float(np.mean(report["distance_one_shot"] < 0.005)),
        "refined_success_rate": refined["success_rate"],
        "refined_median_distance_m": refined["median_distance_m"],
        "refined_max_distance_m": refined["max_distance_m"],
        "query_time_per_goal_s": report["query_time_per_goal_s"],
    }


def markdown(report: dict) -> str:
    lines = [
        "# Spatial-arm benchmark",
        "",
        f"Machine: {report['machine']}, numpy {report['numpy']}, pinocchio {report['pinocchio']}, "
        f"1 BLAS thread, rtla {report['rtla']}. Written by `benchmarks/bench_spatial.py`.",
        "",
        "## Forward kinematics and cost evaluation",
        "",
        "| robot | joints | rtla FK, batched | pinocchio FK, one call per configuration | "
        "largest difference | cost evaluation |",
        "|---|---|---|---|---|---|",
    ]
    for name, row in report["robots"].items():
        fk, cost = row["forward_kinematics"], row["cost"]
        lines.append(
            f"| {name} | {row['n_joints']} | {fk['rtla_batched_per_s'] / 1e6:.2f} M/s "
            f"({fk['rtla_batched_us']:.2f} us) | {fk['pinocchio_loop_per_s'] / 1e3:.0f} k/s "
            f"({fk['pinocchio_loop_us']:.2f} us) | {fk['max_difference_m']:.1e} m | "
            f"{cost['rollouts_per_s'] / 1e6:.2f} M roll-outs/s |"
        )
    lines += [
        "",
        "## Reaches learnt from scratch (default PI^BB settings, h = 30, 2 I, K = 20, 100 updates)",
        "",
        "Goals: forward kinematics of configurations uniform within the joint limits; "
        "all goals of a robot solved as one batch.",
        "",
        "| robot | restarts | goals | R_c | within R_c | within 5 mm | median distance | "
        "95th percentile | median updates | within joint limits | roll-outs per goal | "
        "time per goal (load average) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, row in report["robots"].items():
        for r in (row.get("reaches_single_start"), row["reaches"]):
            if r is None:
                continue
            rollouts = r.get("rollouts_per_goal", float("nan"))
            lines.append(
                f"| {name} | {r.get('restarts', 0)} | {r['n_goals']} | "
                f"{1000 * r['convergence_radius_m']:.1f} mm | "
                f"{100 * r['success_rate']:.1f} % | {100 * r['within_5mm']:.1f} % | "
                f"{1000 * r['median_distance_m']:.2f} mm | {1000 * r['p95_distance_m']:.1f} mm | "
                f"{r['median_updates']:.0f} | {100 * r['within_joint_limits']:.1f} % | "
                f"{rollouts:.0f} | {r['time_per_goal_ms']:.2f} ms "
                f"({r.get('load_average', float('nan')):.1f}) |"
            )
    if any("rtm" in row for row in report["robots"].values()):
        lines += [
            "",
            "## Amortised reach task model (trained on the task cost, 8 heads, fixed start)",
            "",
            "Held-out goals: forward kinematics of configurations uniform within the limits.",
            "",
            "| robot | training | goals | one-shot within R_c | within 5 mm | median | "
            "10 posture updates: within R_c | median | largest | query |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for name, row in report["robots"].items():
            if "rtm" not in row:
                continue
            m = row["rtm"]
            lines.append(
                f"| {name} | {m['steps']} steps, {m['training_time_s']:.0f} s | "
                f"{m['n_goals']} | "
                f"{100 * m['one_shot_success_rate']:.1f} % | "
                f"{100 * m['one_shot_within_5mm']:.1f} % | "
                f"{1000 * m['one_shot_median_distance_m']:.2f} mm | "
                f"{100 * m['refined_success_rate']:.1f} % | "
                f"{1000 * m['refined_median_distance_m']:.2f} mm | "
                f"{1000 * m['refined_max_distance_m']:.1f} mm | "
                f"{1e6 * m['query_time_per_goal_s']:.0f} us |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke test: smaller sizes")
    parser.add_argument(
        "--reaches",
        action="store_true",
        help="run only section (c) and merge it into the existing results",
    )
    args = parser.parse_args()
    samples, pin_calls, n_goals = (10_000, 1_000, 50) if args.quick else (100_000, 10_000, 500)
    if args.reaches:
        from _report import RESULTS

        report = json.loads((RESULTS / "spatial.json").read_text())
        for name in ROBOT_PRESETS:
            row = report["robots"][name]
            row["reaches_single_start"] = reaches(name, n_goals, seed=0, restarts=0)
            row["reaches"] = reaches(name, n_goals, seed=0)
            print(name, json.dumps(row["reaches"]), flush=True)
        write_report("spatial", report, markdown(report))
        return
    report = {
        "machine": machine_description(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "rtla": rtla.__version__,
        "quick": args.quick,
        "robots": {},
    }
    for name in ROBOT_PRESETS:
        arm = rtla.arm_from_spec(name)
        row = {
            "n_joints": arm.n_joints,
            "forward_kinematics": forward_kinematics(name, samples, pin_calls),
            "cost": cost_evaluation(name, samples),
            "reaches_single_start": reaches(name, n_goals, seed=0, restarts=0),
            "reaches": reaches(name, n_goals, seed=0),
            "rtm": reach_task_model(name, 500 if args.quick else 6000, 100 if args.quick else 1000),
        }
        report["robots"][name] = row
        print(name, json.dumps(row), flush=True)
    write_report("spatial", report, markdown(report))


if __name__ == "__main__":
    main()

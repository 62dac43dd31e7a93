"""MuJoCo benchmark: dynamic roll-outs, servo tracking, and reaches learnt in simulation.

Run from the repository root (needs the ``mujoco`` and ``robots`` extras)::

    .venv/bin/python benchmarks/bench_mujoco.py [--quick]

Writes ``benchmarks/results/mujoco.json`` and ``benchmarks/results/mujoco.md``, for the
planar human arm and the Panda:

(a) dynamic roll-outs per second (batches of 200, all cores), against the closed form;
(b) servo tracking: median and largest |q_sim(T) - q_plan(T)| over 200 random policies
    for servo bandwidths of 5-100 Hz;
(c) transfer: reaches learnt on the kinematic model, executed in MuJoCo (how far the
    simulated arm ends from the goal), the same refined by 20 theta-space PI^BB updates
    in MuJoCo, and reaches learnt in MuJoCo from scratch: success within R_c, median
    distance, time per goal;
(d) computed torque (``--computed-torque`` runs only this section and keeps the others'
    numbers in the results files): reaches learnt kinematically (PI^BB from scratch,
    the default amortised reach task model one-shot, and each of the two refined by 10
    posture-space PI^BB updates on the kinematic model) on 500 held-out goals uniform
    over the reachable set (human arm at T = 0.5 s, Panda at T = 1 s), executed in
    MuJoCo with the servos and with computed torque: success within R_c, median and
    p95 distance to the goal, median and p95 distance of the simulated hand from the
    planned one, share of reaches with a joint torque clipped at its effort limit, and
    for the plans whose feed-forward torque exceeds the limits, the shortest duration
    (T -> sT, theta -> theta / s^2: the same path) at which it fits; roll-outs per
    second of each controller.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import rtla  # noqa: E402
from _report import machine_description, write_report  # noqa: E402
from rtla.evaluate import heldout_goals  # noqa: E402
from rtla.rollout.mujoco import CONTROLLERS, MujocoRollout  # noqa: E402
from rtla.rtm.amortised import AmortisedRTM  # noqa: E402
from rtla.rtm.refinement import refine  # noqa: E402
from rtla.sampling import sample_goals  # noqa: E402

ARMS = ("human", "panda")
#: Duration of the computed-torque section's reaches per arm (s).
TORQUE_DURATION = {"human": 0.5, "panda": 1.0}
#: Time scalings tried for plans whose feed-forward torque exceeds the effort limits.
SCALINGS = (1.1, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 4.0)
#: Posture-space refinement updates of the "amortised_refined" reaches of section (d).
REFINE_UPDATES = 10


def _goals(arm, n: int, rng: np.random.Generator) -> np.ndarray:
    if arm.dim == 2:
        return sample_goals(arm, n, rng, margin=0.02 * arm.reach)
    return arm.forward(rng.uniform(*arm.sampling_range().T, (n, arm.n_joints)))


def throughput(name: str) -> dict:
    arm = rtla.arm_from_spec(name)
    basis = rtla.ReachSettings().basis()
    rollout = MujocoRollout.for_arm(arm, basis)
    thetas = np.random.default_rng(0).normal(0.0, 2.0, (200, basis.n_basis, arm.n_joints))
    start = arm.default_start()
    rollout.final_configuration(thetas[:2], start)  # builds the model
    times = []
    for _ in range(3):
        started = time.perf_counter()
        rollout.final_configuration(thetas, start)
        times.append(time.perf_counter() - started)
    seconds = float(np.median(times))
    steps = basis.n_steps * rollout.substeps
    return {
        "rollouts_per_s": 200 / seconds,
        "physics_steps_per_rollout": steps,
        "physics_steps_per_s": 200 * steps / seconds,
        "threads": rollout.threads,
    }


def tracking(name: str) -> list[dict]:
    arm = rtla.arm_from_spec(name)
    basis = rtla.ReachSettings().basis()
    thetas = np.random.default_rng(1).normal(0.0, 2.0, (200, basis.n_basis, arm.n_joints))
    start = arm.default_start()
    planned = rtla.ClosedFormRollout(basis).final_configuration(thetas, start)
    rows = []
    for frequency in (5.0, 10.0, 25.0, 50.0, 100.0):
        rollout = MujocoRollout.for_arm(arm, basis, servo_frequency=frequency, substeps=20)
        error = np.abs(rollout.final_configuration(thetas, start) - planned)
        rows.append(
            {
                "servo_frequency_hz": frequency,
                "median_error_rad": float(np.median(error)),
                "max_error_rad": float(np.max(error)),
            }
        )
    return rows


def learning(name: str, n_goals: int) -> dict:
    arm = rtla.arm_from_spec(name)
    rng = np.random.default_rng(2)
    goals = _goals(arm, n_goals, rng)
    kinematic = rtla.ReachTask(arm, goals, allow_unreachable=True)
    learnt = rtla.solve(kinematic, seed=3)
    rollout = MujocoRollout.for_arm(arm, kinematic.basis)
    dynamic = rtla.ReachTask(arm, goals, rollout=rollout, allow_unreachable=True)
    executed = dynamic.evaluate(learnt.theta)["distance"]
    started = time.perf_counter()
    refined = refine(learnt.theta, dynamic, 20, space="theta", seed=4)
    refine_seconds = time.perf_counter() - started
    started = time.perf_counter()
    in_simulation = rtla.solve(dynamic, seed=3)
    seconds = time.perf_counter() - started
    radius = kinematic.radius
    return {
        "n_goals": n_goals,
        "convergence_radius_m": radius,
        "kinematic_success_rate": float(np.mean(learnt.final_distance < radius)),
        "kinematic_median_distance_m": float(np.median(learnt.final_distance)),
        "transfer_success_rate": float(np.mean(executed < radius)),
        "transfer_median_distance_m": float(np.median(executed)),
        "refined_success_rate": float(np.mean(refined.final_distance < radius)),
        "refined_median_distance_m": float(np.median(refined.final_distance)),
        "refine_time_per_goal_s": refine_seconds / n_goals,
        "mujoco_success_rate": float(np.mean(in_simulation.final_distance < radius)),
        "mujoco_median_distance_m": float(np.median(in_simulation.final_distance)),
        "mujoco_time_per_goal_s": seconds / n_goals,
    }


def controller_rates(arm, settings: rtla.ReachSettings) -> dict:
    """Roll-outs per second of each controller (batches of 200 random policies)."""
    basis = settings.basis()
    thetas = np.random.default_rng(0).normal(0.0, 2.0, (200, basis.n_basis, arm.n_joints))
    start = arm.default_start()
    rates = {}
    for controller in CONTROLLERS:
        rollout = MujocoRollout.for_arm(arm, basis, controller=controller)
        rollout.final_configuration(thetas[:2], start)
        times = []
        for _ in range(5):
            started = time.perf_counter()
            rollout.final_configuration(thetas, start)
            times.append(time.perf_counter() - started)
        rates[controller] = 200 / float(np.min(times))
    rates["load_average"] = os.getloadavg()[0]  # the machine's other work, 1 min
    return rates


def _fitting_duration(arm, settings, theta, start) -> float | None:
    """The shortest tried duration sT at which the plan theta / s^2 (the same path)
    needs no more torque than the effort limits; None if none of SCALINGS does."""
    for scale in SCALINGS:
        scaled = rtla.ReachSettings(duration=settings.duration * scale, dt=settings.dt * scale)
        rollout = MujocoRollout.for_arm(arm, scaled.basis(), controller="computed-torque")
        peak = np.abs(rollout.feedforward_torque(theta / scale**2, start)).max(axis=0)
        if np.all(peak <= arm.limits.effort):
            return settings.duration * scale
    return None


def _execution(arm, task, thetas, controller) -> tuple[dict, object]:
    rollout = MujocoRollout.for_arm(arm, task.basis, controller=controller)
    executed = rtla.ReachTask(arm, task.goal, task.start, settings=task.settings, rollout=rollout)
    final_q = rollout.final_configuration(thetas, task.start)
    distance = executed.evaluate(thetas)["distance"]
    planned = arm.forward(task.rollout.final_configuration(thetas, task.start))
    tracking = np.linalg.norm(arm.forward(final_q) - planned, axis=-1)
    usage = rollout.effort_usage(thetas, task.start)
    row = {
        "success_rate": float(np.mean(distance < task.radius)),
        "median_distance_m": float(np.median(distance)),
        "p95_distance_m": float(np.percentile(distance, 95)),
        "median_tracking_m": float(np.median(tracking)),
        "p95_tracking_m": float(np.percentile(tracking, 95)),
        "effort_clipped_share": float(np.mean(usage.at_limit)),
    }
    return row, usage


def torque_transfer(name: str, n_goals: int, seed: int = 0, steps: int | None = None) -> dict:
    """Section (d): kinematically learnt reaches executed with servos and computed torque
    (``steps``: gradient steps of the amortised model, its default when None)."""
    arm = rtla.arm_from_spec(name)
    settings = rtla.ReachSettings(duration=TORQUE_DURATION[name], allow_unreachable=True)
    started = time.perf_counter()
    model = AmortisedRTM(arm, settings, **({} if steps is None else {"steps": steps}))
    model.fit(seed=seed)
    training_s = time.perf_counter() - started
    goals, starts = heldout_goals(model, n_goals, seed)
    task = rtla.ReachTask(arm, goals, starts, settings=settings)
    predicted = model.predict(goals, starts)
    pibb = rtla.solve(task, seed=seed).theta
    learnt = {
        "pibb": pibb,
        # PI^BB's own kinematic precision is ~5 mm on the Panda: the same 10 updates
        # as below from its answer show the controller's part apart from the plan's
        "pibb_refined": refine(pibb, task, REFINE_UPDATES, seed=seed + 1).theta,
        "amortised": predicted,
        # the kinematic model's own precision: 10 posture-space PI^BB updates
        # (``rtla evaluate --refine 10``), still learnt on the kinematic model only
        "amortised_refined": refine(predicted, task, REFINE_UPDATES, seed=seed + 1).theta,
    }
    out = {
        "n_goals": n_goals,
        "duration_s": settings.duration,
        "convergence_radius_m": task.radius,
        "amortised_training_s": training_s,
        "rollouts_per_s": controller_rates(arm, settings),
        "methods": {},
    }
    for method, thetas in learnt.items():
        distance = task.distance(thetas)
        row = {
            "kinematic": {
                "success_rate": float(np.mean(distance < task.radius)),
                "median_distance_m": float(np.median(distance)),
                "p95_distance_m": float(np.percentile(distance, 95)),
            }
        }
        for controller in CONTROLLERS:
            row[controller], usage = _execution(arm, task, thetas, controller)
        within = usage.feedforward_within_limits  # of the computed-torque run
        bound = np.flatnonzero(~within)
        durations = [_fitting_duration(arm, settings, thetas[i], starts[i]) for i in bound]
        fitted = [d for d in durations if d is not None]
        row["effort_bound"] = {
            "share": float(np.mean(~within)),
            "count": int(bound.size),
            "fitting_duration_median_s": float(np.median(fitted)) if fitted else None,
            "fitting_duration_max_s": float(np.max(fitted)) if fitted else None,
            "not_fitting_by_4x": int(sum(d is None for d in durations)),
        }
        out["methods"][method] = row
    return out


def torque_markdown(section: dict) -> list[str]:
    """The computed-torque table."""
    lines = [
        "",
        "## Computed torque: kinematically learnt reaches executed in MuJoCo",
        "",
        "Held-out goals uniform over the reachable set, one start (the arm's default). "
        "Distance: simulated hand to goal; tracking: simulated hand to planned hand at T; "
        "clipped: share of reaches with a joint torque at its effort limit.",
        "",
        "| arm, T | reaches | kinematic: within R_c / median | executed by | within R_c | "
        "median / p95 distance | median / p95 tracking | clipped |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, arm_row in section.items():
        for method, row in arm_row["methods"].items():
            k = row["kinematic"]
            for controller in CONTROLLERS:
                r = row[controller]
                lines.append(
                    f"| {name}, {arm_row['duration_s']:g} s | {method}, {arm_row['n_goals']} | "
                    f"{100 * k['success_rate']:.1f} % / {1000 * k['median_distance_m']:.3f} mm | "
                    f"{controller} | {100 * r['success_rate']:.1f} % | "
                    f"{1000 * r['median_distance_m']:.3f} / {1000 * r['p95_distance_m']:.2f} mm | "
                    f"{1000 * r['median_tracking_m']:.3f} / {1000 * r['p95_tracking_m']:.3f} mm | "
                    f"{100 * r['effort_clipped_share']:.1f} % |"
                )
    lines += [
        "",
        "| arm, T | reaches | plans needing more than the effort limits | they fit at "
        "(median / longest) | roll-outs/s: servo / computed torque (load average) |",
        "|---|---|---|---|---|",
    ]
    for name, arm_row in section.items():
        rates = arm_row["rollouts_per_s"]
        for method, row in arm_row["methods"].items():
            b = row["effort_bound"]
            fit = (
                "-"
                if b["fitting_duration_median_s"] is None
                else f"{b['fitting_duration_median_s']:.2f} / {b['fitting_duration_max_s']:.2f} s"
            )
            lines.append(
                f"| {name}, {arm_row['duration_s']:g} s | {method} | {b['count']} "
                f"({100 * b['share']:.1f} %) | {fit} | "
                f"{rates['servo']:.0f} / {rates['computed-torque']:.0f} "
                f"({rates.get('load_average', float('nan')):.1f}) |"
            )
    return lines


def markdown(report: dict) -> str:
    lines = [
        "# MuJoCo benchmark",
        "",
        f"Machine: {report['machine']}, numpy {report['numpy']}, MuJoCo {report['mujoco']}, "
        f"rtla {report['rtla']}. Written by `benchmarks/bench_mujoco.py`.",
        "",
        "## Dynamic roll-outs (T = 0.5 s, dt = 20 ms, 10 physics steps of 2 ms each)",
        "",
        "| arm | roll-outs/s | physics steps/s | threads |",
        "|---|---|---|---|",
    ]
    for name, row in report["arms"].items():
        t = row["throughput"]
        lines.append(
            f"| {name} | {t['rollouts_per_s']:.0f} | {t['physics_steps_per_s'] / 1e3:.0f} k | "
            f"{t['threads']} |"
        )
    lines += [
        "",
        "## Servo tracking: |q_sim(T) - q_plan(T)| over 200 random policies (20 substeps)",
        "",
        "| arm | servo bandwidth | median | largest |",
        "|---|---|---|---|",
    ]
    for name, row in report["arms"].items():
        for t in row["tracking"]:
            lines.append(
                f"| {name} | {t['servo_frequency_hz']:g} Hz | {1000 * t['median_error_rad']:.2f} "
                f"mrad | {1000 * t['max_error_rad']:.1f} mrad |"
            )
    lines += [
        "",
        "## Reaches: learnt kinematically and executed in MuJoCo, or learnt in MuJoCo",
        "",
        "| arm | goals | R_c | kinematic: within R_c / median | executed in MuJoCo: within "
        "R_c / median | + 20 updates in MuJoCo: within R_c / median, time per goal | "
        "learnt in MuJoCo: within R_c / median, time per goal |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, row in report["arms"].items():
        r = row["learning"]
        lines.append(
            f"| {name} | {r['n_goals']} | {1000 * r['convergence_radius_m']:.1f} mm | "
            f"{100 * r['kinematic_success_rate']:.0f} % / "
            f"{1000 * r['kinematic_median_distance_m']:.2f} mm | "
            f"{100 * r['transfer_success_rate']:.0f} % / "
            f"{1000 * r['transfer_median_distance_m']:.2f} mm | "
            f"{100 * r['refined_success_rate']:.0f} % / "
            f"{1000 * r['refined_median_distance_m']:.2f} mm, "
            f"{r['refine_time_per_goal_s']:.2f} s | "
            f"{100 * r['mujoco_success_rate']:.0f} % / "
            f"{1000 * r['mujoco_median_distance_m']:.2f} mm, "
            f"{r['mujoco_time_per_goal_s']:.2f} s |"
        )
    if "computed_torque" in report:
        lines += torque_markdown(report["computed_torque"])
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke test: 4 goals per arm")
    parser.add_argument(
        "--computed-torque",
        action="store_true",
        help="run only section (d) and merge it into the existing results",
    )
    parser.add_argument(
        "--arms",
        default=",".join(ARMS),
        help="with --computed-torque: the arms to re-run (their rows replaced, the others kept)",
    )
    args = parser.parse_args()
    n_goals = 4 if args.quick else 20
    if args.computed_torque:
        from _report import RESULTS

        report = json.loads((RESULTS / "mujoco.json").read_text())
        report.setdefault("computed_torque", {})
        for name in args.arms.split(","):
            if name not in ARMS:
                parser.error(f"--arms: unknown arm {name!r} (known: {', '.join(ARMS)})")
            row = torque_transfer(name, 20 if args.quick else 500)
            report["computed_torque"][name] = row
            print(name, json.dumps(row), flush=True)
        write_report("mujoco", report, markdown(report))
        return
    report = {
        "machine": machine_description(),
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "rtla": rtla.__version__,
        "quick": args.quick,
        "arms": {},
    }
    for name in ARMS:
        row = {
            "throughput": throughput(name),
            "tracking": tracking(name),
            "learning": learning(name, n_goals),
        }
        report["arms"][name] = row
        print(name, json.dumps(row), flush=True)
    report["computed_torque"] = {
        name: torque_transfer(name, 20 if args.quick else 500) for name in ARMS
    }
    write_report("mujoco", report, markdown(report))


if __name__ == "__main__":
    main()

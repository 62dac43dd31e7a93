"""Robot limits benchmark: learnt reaches made executable, against ruckig's time-optimal motion.

Run from the repository root (needs the ``robots``, ``mujoco`` and ``bench`` extras)::

    .venv/bin/python benchmarks/bench_limits.py [--quick] [--goals 1000] [--arms panda,ur5,iiwa]
        [--pibb-only]

``--pibb-only`` re-runs PI^BB alone and merges its rows into the existing results (the
models' rows do not depend on PI^BB). It pins numpy's thread pools to one thread and
writes ``benchmarks/results/limits.json`` and ``limits.md``. For each packaged robot,
from its default start, on goals that are the forward kinematics of configurations
drawn uniformly within the joint limits (every goal reachable):

(a) PI^BB from scratch (rtla's defaults, one batched solve: with position limits that
    includes 4 restarts per goal in the same batch, ``PIBBSettings.restarts``), the
    default amortised reach task model one-shot (trained on the task cost), and the
    same refined by 10 posture-space PI^BB updates (``rtla evaluate --refine 10``);
(b) each learnt reach time-scaled by ``--duration auto`` (:func:`rtla.execute.executable_reach`:
    the shortest duration at which every velocity, acceleration, jerk and effort limit
    holds, torques by MuJoCo inverse dynamics), resampled at 1 kHz and checked against
    every published limit: the share that meets each kind, the share still within R_c;
(c) ruckig's time-optimal, jerk-limited point-to-point motion between the same start and
    final configuration under the same velocity, acceleration and jerk limits (ruckig
    knows no effort limit), from rest to rest and to the reach's own final velocity (the
    policy of the specification need not end at rest): the ratio of the durations.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import rtla  # noqa: E402
from _report import machine_description, write_report  # noqa: E402
from rtla.arms.base import LIMIT_KINDS  # noqa: E402
from rtla.execute import executable_reach  # noqa: E402
from rtla.execute.dynamics import InverseDynamics  # noqa: E402
from rtla.rtm.amortised import AmortisedSettings  # noqa: E402
from rtla.rtm.refinement import refine  # noqa: E402

#: Posture-space PI^BB updates of the "RTM + refine" learner (``rtla evaluate --refine``).
REFINE_UPDATES = 10
LEARNERS = {
    "pibb": "PI^BB",
    "rtm": "RTM one-shot",
    "rtm_refined": f"RTM + refine {REFINE_UPDATES}",
}


def ruckig_duration(arm, start, final, final_velocity=None) -> float:
    """Duration of ruckig's time-optimal motion start -> final (at rest, or ending at
    ``final_velocity`` clipped to the velocity limits)."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    n = arm.n_joints
    parameters = InputParameter(n)
    parameters.current_position = list(map(float, start))
    parameters.current_velocity = [0.0] * n
    parameters.current_acceleration = [0.0] * n
    parameters.target_position = list(map(float, final))
    target = np.zeros(n) if final_velocity is None else np.asarray(final_velocity)
    target = np.clip(target, -arm.limits.velocity, arm.limits.velocity)
    parameters.target_velocity = list(map(float, target))
    parameters.target_acceleration = [0.0] * n
    parameters.max_velocity = list(map(float, arm.limits.velocity))
    parameters.max_acceleration = list(map(float, arm.limits.acceleration))
    parameters.max_jerk = list(map(float, arm.limits.jerk))
    trajectory = Trajectory(n)
    result = Ruckig(n).calculate(parameters, trajectory)
    return float(trajectory.duration) if result in (Result.Working, Result.Finished) else np.nan


def judge(arm, settings, starts, thetas, finals, distances, radius) -> dict:
    """(b) and (c) for a batch of learnt reaches."""
    dynamics = InverseDynamics(arm)
    started = time.perf_counter()
    executables = [
        executable_reach(arm, settings, starts[i], thetas[i], duration="auto", dynamics=dynamics)
        for i in range(len(thetas))
    ]
    seconds = time.perf_counter() - started
    holds = {kind: [] for kind in LIMIT_KINDS}
    for executable in executables:
        for kind in LIMIT_KINDS:
            holds[kind].append(executable.limits.kinds[kind].holds)
    every = np.array([executable.limits.holds for executable in executables])
    durations = np.array([executable.duration_s for executable in executables])
    rest = np.array([ruckig_duration(arm, starts[i], finals[i]) for i in range(len(thetas))])
    moving = np.array(
        [
            ruckig_duration(arm, starts[i], finals[i], executables[i].trajectory.qd[-1])
            for i in range(len(thetas))
        ]
    )
    within = distances < radius
    binding = [max(e.factor_per_kind, key=e.factor_per_kind.get) for e in executables]
    return {
        "n_reaches": len(thetas),
        "within_rc": float(np.mean(within)),
        "within_5mm": float(np.mean(distances < 0.005)),
        "every_limit_holds": float(np.mean(every)),
        "every_limit_holds_and_within_rc": float(np.mean(every & within)),
        "holds_per_kind": {kind: float(np.mean(values)) for kind, values in holds.items()},
        "median_duration_s": float(np.median(durations)),
        "ratio_to_ruckig_rest_median": float(np.nanmedian(durations / rest)),
        "ratio_to_ruckig_rest_p90": float(np.nanpercentile(durations / rest, 90)),
        "ratio_to_ruckig_same_end_velocity_median": float(np.nanmedian(durations / moving)),
        "binding_limit_share": {k: binding.count(k) / len(binding) for k in set(binding)},
        "median_final_speed_rad_s": float(
            np.median([np.abs(e.trajectory.qd[-1]).max() for e in executables])
        ),
        "auto_duration_ms_per_reach": 1000 * seconds / len(thetas),
    }


def benchmark_arm(
    name: str, n_goals: int, train_steps: int, pibb_only: bool = False, rtm_only: bool = False
) -> dict:
    """(a)-(c) on one robot; ``pibb_only``: PI^BB alone (no model trained); ``rtm_only``:
    the reach task model's rows alone (no PI^BB)."""
    arm = rtla.arm_from_spec(name)
    rng = np.random.default_rng(0)
    goals = arm.forward(rng.uniform(*arm.sampling_range().T, (n_goals, arm.n_joints)))
    starts = np.broadcast_to(arm.default_start(), (n_goals, arm.n_joints))
    task = rtla.ReachTask(arm, goals, starts, allow_unreachable=True)  # reach bound approximate
    out: dict = {"arm": name, "limits": arm.limits.to_dict()}
    if not rtm_only:
        out["pibb"] = pibb_rows(arm, task, starts, n_goals)
        print(f"{name}: PI^BB {out['pibb']['every_limit_holds']:.1%} meet every limit", flush=True)
    if pibb_only:
        return out
    return rtm_rows(out, arm, task, goals, starts, train_steps)


def pibb_rows(arm, task, starts: np.ndarray, n_goals: int) -> dict:
    """PI^BB from scratch on every goal, judged."""
    started = time.perf_counter()
    solved = rtla.solve(task, seed=1)
    pibb_seconds = time.perf_counter() - started
    return {
        **judge(
            arm,
            task.settings,
            starts,
            solved.theta,
            solved.final_configuration,
            solved.final_distance,
            task.radius,
        ),
        "solve_ms_per_goal": 1000 * pibb_seconds / n_goals,
        "rollouts_per_goal": float(np.nanmax(solved.history["rollouts"], axis=0).mean()),
        "restarts": rtla.PIBBSettings().restarts_for(
            position_limits=task.limits is not None, from_scratch=True
        ),
        "load_average": os.getloadavg()[0],
    }


def rtm_rows(out: dict, arm, task, goals: np.ndarray, starts: np.ndarray, train_steps: int) -> dict:
    """The amortised model trained for ``train_steps``, one-shot and refined, judged."""
    from rtla.rtm.amortised import AmortisedRTM

    name = out["arm"]
    started = time.perf_counter()
    model = AmortisedRTM(arm, steps=train_steps).fit(seed=0)
    training = time.perf_counter() - started
    thetas = model.predict(goals, starts)
    outcome = task.evaluate(thetas)
    out["rtm"] = {
        **judge(
            arm,
            task.settings,
            starts,
            thetas,
            outcome["final_configuration"],
            outcome["distance"],
            task.radius,
        ),
        "train_steps": train_steps,
        "training_time_s": training,
    }
    print(f"{name}: RTM {out['rtm']['every_limit_holds']:.1%} meet every limit", flush=True)
    started = time.perf_counter()
    refined = refine(thetas, task, REFINE_UPDATES, seed=2, space="posture")
    refine_seconds = time.perf_counter() - started
    out["rtm_refined"] = {
        **judge(
            arm,
            task.settings,
            starts,
            refined.theta,
            refined.final_configuration,
            refined.final_distance,
            task.radius,
        ),
        "refine_updates": REFINE_UPDATES,
        "refine_ms_per_goal": 1000 * refine_seconds / len(goals),
    }
    print(f"{name}: RTM + refine {out['rtm_refined']['within_rc']:.1%} within R_c", flush=True)
    return out


def check_speed(repeats: int = 9) -> dict:
    """``rtla check``'s work on a 1 kHz, 2 s trajectory of the Panda (parse the CSV, every
    limit, exact self-collision), best and median of ``repeats``."""
    from rtla.collision.terms import path_report
    from rtla.execute import check_limits
    from rtla.execute.formats import read_trajectory_text, to_csv_text

    arm = rtla.arm_from_spec("panda")
    task = rtla.ReachTask(arm, goal=(0.5, 0.2, 0.4), duration=2.0)
    result = rtla.solve(task, seed=0)
    reach = executable_reach(arm, task.settings, task.start, result.theta, control_rate_hz=1000)
    text = to_csv_text(reach.trajectory)
    path_report(arm, reach.trajectory.t, reach.trajectory.q)  # geometry loaded once
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        loaded = read_trajectory_text(text, "trajectory_1000hz.csv")
        check_limits(loaded, arm.limits)
        path_report(arm, loaded.t, loaded.q)
        times.append(time.perf_counter() - started)
    return {
        "samples": int(reach.trajectory.t.size),
        "best_ms": 1000 * min(times),
        "median_ms": 1000 * float(np.median(times)),
    }


def markdown(report: dict) -> str:
    lines = [
        "# Robot limits: learnt reaches at the shortest safe duration",
        "",
        f"`benchmarks/bench_limits.py` on {report['machine']}, {report['n_goals']} reachable "
        "goals per robot (FK of configurations uniform within the limits), default start. "
        "Every learnt reach time-scaled by `--duration auto` and checked at 1 kHz against "
        "the published position, velocity, acceleration, jerk and effort limits "
        "(docs/spatial.md). Ratios: rtla's duration over ruckig's time-optimal "
        "jerk-limited motion between the same start and final configuration.",
        "",
        "| robot | learner | within R_c | within 5 mm | every limit holds | holds and within R_c "
        "| position / velocity / acceleration / jerk / effort | median T | vs ruckig (rest) "
        "median / p90 | vs ruckig (same end velocity) | binding limit | auto ms/reach |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for arm in report["arms"]:
        for learner in LEARNERS:
            if learner not in arm:
                continue
            r = arm[learner]
            per = " / ".join(f"{100 * r['holds_per_kind'][k]:.1f}" for k in LIMIT_KINDS)
            binding = ", ".join(
                f"{k} {100 * v:.0f} %" for k, v in sorted(r["binding_limit_share"].items())
            )
            steps = arm.get("rtm", {}).get("train_steps")
            trained = f" ({steps} steps)" if learner != "pibb" and steps else ""
            lines.append(
                f"| {arm['arm']} | {LEARNERS[learner]}{trained} "
                f"| {100 * r['within_rc']:.1f} % | {100 * r['within_5mm']:.1f} % "
                f"| {100 * r['every_limit_holds']:.1f} % "
                f"| {100 * r['every_limit_holds_and_within_rc']:.1f} % | {per} "
                f"| {r['median_duration_s']:.3f} s "
                f"| {r['ratio_to_ruckig_rest_median']:.2f} / {r['ratio_to_ruckig_rest_p90']:.2f} "
                f"| {r['ratio_to_ruckig_same_end_velocity_median']:.2f} | {binding} "
                f"| {r['auto_duration_ms_per_reach']:.1f} |"
            )
    lines += [
        "",
        "| robot | PI^BB restarts | roll-outs per goal | solve ms per goal (load average) |",
    ]
    lines += ["|---|---|---|---|"]
    for arm in report["arms"]:
        r = arm["pibb"]
        lines.append(
            f"| {arm['arm']} | {r.get('restarts', 0)} "
            f"| {r.get('rollouts_per_goal', float('nan')):.0f} | {r['solve_ms_per_goal']:.1f} "
            f"({r.get('load_average', float('nan')):.1f}) |"
        )
    speed = report.get("check")
    if speed:
        lines += [
            "",
            f"`rtla check` of a 1 kHz, 2 s Panda trajectory ({speed['samples']} samples: parse "
            "the CSV, every limit, exact self-collision): median "
            f"{speed['median_ms']:.1f} ms, best {speed['best_ms']:.1f} ms (target 50 ms).",
        ]
    lines += [
        "",
        "Targets (issue 10): 100 % meet every limit, >= 99.5 % within R_c, median duration "
        "<= 1.5x ruckig's. The reaches of the specification's policy end moving (no term "
        "asks for rest at T; `--rest-weight` adds one): ruckig's rest-to-rest motion "
        "must also stop, so the second ratio gives ruckig the reach's own final velocity.",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100 goals, short training")
    parser.add_argument("--goals", type=int, default=None)
    parser.add_argument("--arms", default="panda,ur5,iiwa")
    parser.add_argument(
        "--pibb-only",
        action="store_true",
        help="re-run PI^BB alone and merge its rows into the existing results",
    )
    parser.add_argument(
        "--rtm-only",
        action="store_true",
        help="re-run the reach task model's rows alone and merge them into the results",
    )
    parser.add_argument("--train-steps", type=int, default=None, help="training steps of the model")
    arguments = parser.parse_args()
    n_goals = arguments.goals or (100 if arguments.quick else 1000)
    steps = 1500 if arguments.quick else AmortisedSettings().steps
    steps = arguments.train_steps or steps
    if arguments.rtm_only:
        from _report import RESULTS

        report = json.loads((RESULTS / "limits.json").read_text())
        rows = {row["arm"]: row for row in report["arms"]}
        for name in arguments.arms.split(","):
            rows[name].update(benchmark_arm(name, n_goals, steps, rtm_only=True))
            rows[name]["limits"] = rtla.arm_from_spec(name).limits.to_dict()
        write_report("limits", report, markdown(report))
        return
    if arguments.pibb_only:
        from _report import RESULTS

        report = json.loads((RESULTS / "limits.json").read_text())
        if report["n_goals"] != n_goals:
            raise SystemExit(f"the results hold {report['n_goals']} goals per robot")
        rows = {row["arm"]: row for row in report["arms"]}
        for name in arguments.arms.split(","):
            rows[name]["pibb"] = benchmark_arm(name, n_goals, steps, pibb_only=True)["pibb"]
        write_report("limits", report, markdown(report))
        return
    report = {
        "machine": machine_description(),
        "n_goals": n_goals,
        "check": check_speed(),
        "arms": [benchmark_arm(name, n_goals, steps) for name in arguments.arms.split(",")],
    }
    write_report("limits", report, markdown(report))


if __name__ == "__main__":
    main()

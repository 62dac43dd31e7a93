"""Self-collision benchmark: the exact checker, the capsule proxy and learnt Panda reaches.

Run from the repository root (needs the ``robots`` extra)::

    .venv/bin/python benchmarks/bench_collision.py [--quick]

It pins numpy's thread pools to ONE thread (before numpy is imported) and writes
``benchmarks/results/collision.json`` and ``benchmarks/results/collision.md``:

(a) proxy against exact, on 20,000 configurations uniform within the joint limits of
    the Panda, the UR5 and the iiwa: the exact checker's collisions the capsule proxy
    misses (distance > 0 although the meshes touch), its false alarms, at margin 0
    and at the learning margin; the speed of both (configurations per second);
(b) Panda reaches from the ready pose to 1,000 held-out goals
    (:func:`rtla.sampling.sample_goals`): PI^BB with default settings (``rtla.solve``
    on one batched ReachTask), the amortised reach task model's one-shot
    predictions (default training; without the self-collision term, and with it
    charged when the model picks a head, ``collision_weight`` = k_S), and PI^BB with
    the self-collision term
    (:func:`rtla.collision.collision_cost_term`, added to the task cost by a
    ReachTask subclass here; the library wiring is the task's): the share of reaches
    whose path self-collides per the exact checker, at the policy's 50 Hz steps and
    at 1 kHz (q linearly interpolated), the proxy's verdict, and success within R_c;
(c) the time of :func:`rtla.collision.path_report` on a 2 s, 1 kHz path.

``--reaches model`` (or ``pibb``, ``pibb-collision``, comma-separated) measures only
those reach rows and merges them into the published results, keeping the rest.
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
from rtla.collision import CapsuleModel, SelfCollisionChecker, path_report  # noqa: E402
from rtla.collision.capsules import DEFAULT_MARGIN  # noqa: E402
from rtla.collision.terms import DEFAULT_WEIGHT, collision_cost_term  # noqa: E402
from rtla.sampling import sample_goals  # noqa: E402

CONTROL_RATE = 1000.0


class CollisionAwareTask(rtla.ReachTask):
    """A ReachTask whose cost adds the self-collision term of its roll-outs' paths."""

    def evaluate(self, thetas):
        result = super().evaluate(thetas)
        thetas = self._check_thetas(thetas)
        q = self.rollout.trajectory(thetas, self._expand(self.start, thetas)).q
        collision = self.collision_term(q)
        result["collision"] = collision
        result["cost"] = result["cost"] + collision
        return result


def proxy_against_exact(name: str, samples: int) -> dict:
    arm = rtla.arm_from_spec(name)
    checker = SelfCollisionChecker.for_arm(arm)
    started = time.perf_counter()
    proxy = CapsuleModel(arm)
    fit_seconds = time.perf_counter() - started
    q = np.random.default_rng(0).uniform(*arm.sampling_range().T, (samples, arm.n_joints))
    started = time.perf_counter()
    exact = checker.collides(q)
    exact_seconds = time.perf_counter() - started
    started = time.perf_counter()
    distance = proxy.signed_distances(q)
    proxy_seconds = time.perf_counter() - started
    clearance = distance.min(axis=-1)
    row = {
        "samples": samples,
        "excepted": checker.excepted,
        "geometry_pairs": checker.n_pairs,
        "capsules": proxy.n_capsules,
        "capsule_pairs": proxy.n_pairs,
        "fit_s": fit_seconds,
        "exact_collision_share": float(exact.mean()),
        "exact_per_s": samples / exact_seconds,
        "proxy_per_s": samples / proxy_seconds,
        "margins": {},
    }
    for margin in (0.0, DEFAULT_MARGIN):
        flagged = clearance < margin
        row["margins"][f"{margin:g}"] = {
            "proxy_flag_share": float(flagged.mean()),
            "missed": int(np.sum(exact & ~flagged)),
            "false_alarm_share": float(np.mean(flagged & ~exact)),
        }
    return row


def _paths(task: rtla.ReachTask, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    trajectory = task.rollout.trajectory(theta, task.start)
    return np.asarray(trajectory.t), trajectory.q


def _interpolated(t: np.ndarray, q: np.ndarray, rate: float) -> np.ndarray:
    """Every path ``(G, K, N)`` linearly interpolated at ``rate`` Hz, ``(G, K', N)``."""
    grid = np.append(np.arange(0.0, t[-1], 1.0 / rate), t[-1])
    index = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 2)
    weight = ((grid - t[index]) / (t[index + 1] - t[index]))[None, :, None]
    return (1 - weight) * q[:, index] + weight * q[:, index + 1]


def judge(name: str, task: rtla.ReachTask, theta: np.ndarray, seconds: float) -> dict:
    arm, checker, proxy = (
        task.arm,
        SelfCollisionChecker.for_arm(task.arm),
        CapsuleModel.for_arm(task.arm),
    )
    t, q = _paths(task, theta)
    fine = _interpolated(t, q, CONTROL_RATE)
    at_steps = checker.first_collision_index(q) >= 0
    # the exact check at 1 kHz, only where the proxy cannot prove the path clear
    fine_clearance = proxy.signed_distances(fine).min(axis=-1)  # (G, K')
    step_clearance = proxy.signed_distances(q).min(axis=-1)  # (G, M + 1)
    clear = fine_clearance > 0.0
    assert not proxy.blind_pairs  # else the proxy cannot prove a path clear
    suspects = np.flatnonzero(~np.all(clear, axis=-1))
    at_rate = np.zeros(len(q), dtype=bool)
    if len(suspects):
        at_rate[suspects] = checker.first_collision_index(fine[suspects]) >= 0
    pairs: dict[str, int] = {}
    for g in np.flatnonzero(at_rate):
        hit = checker.first_collision(fine[g])
        key = " - ".join(hit.links[0])
        pairs[key] = pairs.get(key, 0) + 1
    distance = np.linalg.norm(arm.forward(q[:, -1]) - task.goal, axis=-1)
    return {
        "method": name,
        "n_goals": len(q),
        "success_rate": float(np.mean(distance < task.radius)),
        "median_distance_m": float(np.median(distance)),
        "within_joint_limits": float(np.mean(np.all(arm.within_limits(q), axis=-1))),
        "collide_at_steps": float(at_steps.mean()),
        "collide_at_1khz": float(at_rate.mean()),
        "proxy_margin_violated": float(np.mean(np.any(step_clearance < DEFAULT_MARGIN, axis=-1))),
        # how much lower the proxy clearance gets between the steps than at them (m)
        "largest_drop_between_steps_m": float(
            np.max(step_clearance.min(axis=-1) - fine_clearance.min(axis=-1))
        ),
        "first_pairs": dict(sorted(pairs.items(), key=lambda item: -item[1])),
        "time_s": seconds,
    }


#: The reach rows, in the order of the table (``--reaches`` names them by key).
REACH_METHODS = {
    "pibb": ("PI^BB",),
    "model": ("reach task model, one-shot", "reach task model, one-shot + collision term"),
    "pibb-collision": ("PI^BB + collision term",),
}


def _timed_row(name: str, task: rtla.ReachTask, theta: np.ndarray, started: tuple) -> dict:
    wall, cpu = time.perf_counter() - started[0], time.process_time() - started[1]
    row = judge(name, task, theta, wall)
    row.update(cpu_s=cpu, load_average=os.getloadavg()[0])
    print(json.dumps(row), flush=True)
    return row


def _clock() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def model_reaches(arm, task: rtla.ReachTask, goals: np.ndarray, rtm_steps: int) -> list[dict]:
    """The default amortised model's one-shot reaches, without and with the task's
    self-collision term charged at query time (the same trained network)."""
    from rtla.rtm.amortised import AmortisedRTM

    started = _clock()
    model = AmortisedRTM(arm, steps=rtm_steps).fit(seed=0)
    training = time.perf_counter() - started[0], time.process_time() - started[1]
    starts = np.broadcast_to(arm.default_start(), (len(goals), arm.n_joints))
    rows = []
    for name, weight in zip(REACH_METHODS["model"], (0.0, DEFAULT_WEIGHT), strict=True):
        fields = {**model.settings.to_dict(), "collision_weight": weight}
        model.settings = rtla.ReachSettings(**fields)
        started = _clock()
        theta = model.predict(goals, starts)
        predict_s = time.perf_counter() - started[0]
        # the time column counts the training, as for PI^BB the whole search
        row = _timed_row(name, task, theta, (started[0] - training[0], started[1] - training[1]))
        row.update(training_s=training[0], predict_s=predict_s, collision_weight=weight)
        rows.append(row)
    return rows


def panda_reaches(n_goals: int, rtm_steps: int, methods: tuple[str, ...]) -> list[dict]:
    arm = rtla.arm_from_spec("panda")
    goals = sample_goals(arm, n_goals, np.random.default_rng(12345))  # held out
    rows = []
    task = rtla.ReachTask(arm, goals)
    if "pibb" in methods:
        started = _clock()
        result = rtla.solve(task, seed=0)
        rows.append(_timed_row("PI^BB", task, result.theta, started))
    if "model" in methods and rtm_steps:
        rows += model_reaches(arm, task, goals, rtm_steps)
    if "pibb-collision" in methods:
        aware = CollisionAwareTask(arm, goals)
        aware.collision_term = collision_cost_term(arm)
        started = _clock()
        result = rtla.solve(aware, seed=0)
        rows.append(_timed_row("PI^BB + collision term", task, result.theta, started))
    return rows


def merged_reaches(previous: list[dict], measured: list[dict]) -> list[dict]:
    """The published reach rows with those just ``measured`` replaced, in table order."""
    order = [name for names in REACH_METHODS.values() for name in names]
    fresh = {row["method"] for row in measured}
    rows = [row for row in previous if row["method"] not in fresh] + measured
    return sorted(rows, key=lambda r: order.index(r["method"]) if r["method"] in order else 99)


def report_time(repeats: int = 5) -> dict:
    arm = rtla.arm_from_spec("panda")
    t = np.linspace(0.0, 2.0, 2001)
    goal_q = arm.default_start() + np.array([0.8, 0.4, -0.5, 0.6, 0.3, -0.4, 0.5])
    q = arm.default_start() + (goal_q - arm.default_start()) * (t / 2.0)[:, None]
    path_report(arm, t, q)
    times = {}
    for prefilter in (True, False):
        started = time.perf_counter()
        for _ in range(repeats):
            verdict = path_report(arm, t, q, prefilter=prefilter)
        times["prefilter" if prefilter else "exact_only"] = (
            time.perf_counter() - started
        ) / repeats
    return {"samples": len(t), "free": verdict["self_collision_free"], "seconds": times}


def markdown(report: dict) -> str:
    lines = [
        "# Self-collision benchmark",
        "",
        f"Machine: {report['machine']}, numpy {report['numpy']}, pinocchio {report['pinocchio']}, "
        f"1 BLAS thread, rtla {report['rtla']}. Written by `benchmarks/bench_collision.py`.",
        "",
        "## Capsule proxy against the exact check (configurations uniform within the limits)",
        "",
        f"Margin m: the proxy flags a configuration when some capsule pair is closer than m "
        f"(learning uses m = {DEFAULT_MARGIN:g} m).",
        "",
        "| robot | pairs excepted by | geometry pairs | capsules (pairs) | exact: colliding | "
        "missed, m = 0 | false alarms, m = 0 | missed, m = 0.02 | false alarms, m = 0.02 | "
        "exact check | proxy |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, row in report["proxy"].items():
        zero, learn = row["margins"]["0"], row["margins"][f"{DEFAULT_MARGIN:g}"]
        lines.append(
            f"| {name} | {row['excepted']} | {row['geometry_pairs']} | "
            f"{row['capsules']} ({row['capsule_pairs']}) | "
            f"{100 * row['exact_collision_share']:.2f} % | {zero['missed']} | "
            f"{100 * zero['false_alarm_share']:.1f} % | {learn['missed']} | "
            f"{100 * learn['false_alarm_share']:.1f} % | {row['exact_per_s'] / 1e3:.1f} k/s | "
            f"{row['proxy_per_s'] / 1e3:.0f} k/s |"
        )
    lines += [
        "",
        f"## Panda reaches from the ready pose ({report['reaches'][0]['n_goals']} held-out goals)",
        "",
        "Collision: the path self-collides per the exact check, at the policy's 50 Hz steps or "
        "at 1 kHz (q linearly interpolated between them).",
        "",
        "Proxy margin violated: some capsule pair closer than the margin at some step; "
        "largest drop: how much lower the smallest capsule distance gets at 1 kHz than at "
        "the steps (what the margin must cover).",
        "",
        "| method | within R_c | median distance | within joint limits | collide (50 Hz) | "
        "collide (1 kHz) | proxy margin violated | largest drop | first pairs | time |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in report["reaches"]:
        pairs = ", ".join(f"{k} ({v})" for k, v in list(row["first_pairs"].items())[:3]) or "-"
        lines.append(
            f"| {row['method']} | {100 * row['success_rate']:.1f} % | "
            f"{1000 * row['median_distance_m']:.2f} mm | "
            f"{100 * row['within_joint_limits']:.1f} % | "
            f"{100 * row['collide_at_steps']:.1f} % | {100 * row['collide_at_1khz']:.1f} % | "
            f"{100 * row['proxy_margin_violated']:.1f} % | "
            f"{1000 * row['largest_drop_between_steps_m']:.1f} mm | {pairs} | "
            f"{row['time_s']:.0f} s |"
        )
    timing = report["path_report"]
    lines += [
        "",
        f"`path_report` on a {timing['samples']}-sample (2 s at 1 kHz) Panda path: "
        f"{1000 * timing['seconds']['prefilter']:.0f} ms with the proxy prefilter, "
        f"{1000 * timing['seconds']['exact_only']:.0f} ms exact check of every sample. "
        f"Collision term weight k_S = {DEFAULT_WEIGHT:g}, margin {DEFAULT_MARGIN:g} m.",
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke test: smaller sizes")
    parser.add_argument(
        "--reaches",
        default=None,
        help=f"comma-separated reach rows to run ({', '.join(REACH_METHODS)}); only those "
        "are measured and merged into the published results (the rest kept)",
    )
    args = parser.parse_args()
    samples, n_goals, rtm_steps = (2_000, 50, 300) if args.quick else (20_000, 1_000, 6_000)
    if args.reaches is not None:
        from _report import RESULTS

        methods = tuple(part.strip() for part in args.reaches.split(",") if part.strip())
        unknown = sorted(set(methods) - set(REACH_METHODS))
        if unknown:
            parser.error(f"unknown --reaches {unknown}; known: {', '.join(REACH_METHODS)}")
        report = json.loads((RESULTS / "collision.json").read_text())
        if report["reaches"][0]["n_goals"] != n_goals:
            parser.error("the published results have another number of goals (--quick?)")
        measured = panda_reaches(n_goals, rtm_steps, methods)
        report["reaches"] = merged_reaches(report["reaches"], measured)
        report["rtla"] = rtla.__version__
        write_report("collision", report, markdown(report))
        return
    report = {
        "machine": machine_description(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "rtla": rtla.__version__,
        "quick": args.quick,
        "proxy": {},
    }
    for name in ("panda", "ur5", "iiwa"):
        report["proxy"][name] = proxy_against_exact(name, samples)
        print(name, json.dumps(report["proxy"][name]), flush=True)
    report["reaches"] = panda_reaches(n_goals, rtm_steps, tuple(REACH_METHODS))
    report["path_report"] = report_time()
    write_report("collision", report, markdown(report))


if __name__ == "__main__":
    main()

"""Closed-loop correction in MuJoCo: open loop vs re-planned every DT, nominal vs perturbed.

Run from the repository root (needs the ``mujoco`` and, for the Panda, ``robots`` extras)::

    .venv/bin/python benchmarks/bench_closed_loop.py [--quick] [--arms 3dof,human,panda]
        [--every 0.1] [--profile minimum_effort] [--origin predictive]

It pins numpy's thread pools to one thread and writes ``benchmarks/results/closed_loop.json``,
``closed_loop.md`` and the figure ``docs/figures/closed_loop_errors.png``. For each arm
(planar 3-DOF (0.5, 0.3, 0.2) and human at T = 0.5 s, the Panda at T = 1 s), from the
default start, on 500 held-out area-uniform goals (R_c = 1 % of the reach), executed by
MuJoCo's PD servos with the default gains:

1. train the default amortised model on the closed form, then the servo-corrected model
   (:class:`rtla.rtm.ServoCorrectedRTM`, ``--profile``) from nominal MuJoCo roll-outs,
   then, for ``--origin reference`` or ``state``, its closed-loop segments
   (:meth:`ServoCorrectedRTM.fit_segments`) from segments simulated on perturbed arms
   (seed 1000: other arms than the test's); ``predictive`` (the default) learns nothing
   more: it re-plans through the nominal simulator (:mod:`rtla.rollout.predictive`);
2. execute the one-shot reaches open loop and re-planned every ``--every`` s, on the
   nominal arm and on perturbed ones (seed 7, every goal on its own arm); the nominal
   one-shot reaches also after 10 theta-space refinement updates in MuJoCo;
3. time training, one open-loop query and one re-plan (single goal), with the load.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import rtla  # noqa: E402
from _report import machine_description, merged_arm_rows, success_cell, write_report  # noqa: E402
from rtla.evaluate_closed_loop import closed_loop_metrics, single_replan_time  # noqa: E402
from rtla.rollout.closed_loop import ORIGINS  # noqa: E402
from rtla.rollout.mujoco import MujocoRollout  # noqa: E402
from rtla.rtm import AmortisedRTM, ServoCorrectedRTM, refine  # noqa: E402
from rtla.sampling import sample_goals  # noqa: E402

ARMS = {"3dof": ("planar:0.5,0.3,0.2", 0.5), "human": ("human", 0.5), "panda": ("panda", 1.0)}
FIGURE = Path(__file__).resolve().parents[1] / "docs" / "figures" / "closed_loop_errors.png"


def metrics(distance: np.ndarray, radius: float) -> dict[str, float]:
    return {
        "success_rate": float(np.mean(distance < radius)),
        "median_distance_m": float(np.median(distance)),
        "p95_distance_m": float(np.percentile(distance, 95)),
    }


def load() -> float:
    return os.getloadavg()[0]


def physics_step_us(rollout: MujocoRollout, steps: int = 5000) -> float:
    """CPU time of one ``mj_step`` of the arm's model now (a yardstick for the re-plan
    times on a shared machine: a re-plan simulates up to 80 such steps)."""
    import mujoco

    data = mujoco.MjData(rollout.model)
    started = time.process_time()
    for _ in range(steps):
        mujoco.mj_step(rollout.model, data)
    return 1e6 * (time.process_time() - started) / steps


def benchmark_arm(label: str, arguments: argparse.Namespace, n_goals: int) -> dict:
    spec, duration = ARMS[label]
    arm = rtla.arm_from_spec(spec)
    settings = rtla.ReachSettings(duration=duration)
    basis = settings.basis()
    nominal = MujocoRollout.for_arm(arm, basis)
    training_arms = MujocoRollout.for_arm(arm, basis, perturbation=1000)
    times = {}
    started = time.perf_counter()
    base = AmortisedRTM(arm, settings, steps=arguments.base_steps).fit(seed=0)
    times["base"] = time.perf_counter() - started
    started = time.perf_counter()
    model = ServoCorrectedRTM(
        arm, settings, base=base, samples=arguments.samples, profile=arguments.profile
    ).fit(nominal, seed=1)
    times["correction"] = time.perf_counter() - started
    started = time.perf_counter()
    if arguments.origin != "predictive":
        model.fit_segments(
            training_arms, arguments.every, origin=arguments.origin,
            samples=arguments.samples // 2, seed=2,
        )  # fmt: skip
    times["segments"] = time.perf_counter() - started
    goals = sample_goals(arm, n_goals, np.random.default_rng(12345))
    starts = np.broadcast_to(arm.default_start(), (n_goals, arm.n_joints)).copy()
    radius = 0.01 * arm.reach
    out: dict = {
        "arm": spec,
        "duration_s": duration,
        "n_goals": n_goals,
        "profile": arguments.profile,
        "origin": arguments.origin,
        "replan_every_s": arguments.every,
        "base_steps": arguments.base_steps,
        "samples": arguments.samples,
        "training_time_s": times,
        "load_during_training": load(),
    }
    thetas = model.predict(goals, starts)
    distances = {}
    for name, perturbation in (("nominal", None), ("perturbed", 7)):
        rollout = MujocoRollout.for_arm(arm, basis, perturbation=perturbation)
        task = rtla.ReachTask(arm, goals, starts, settings=settings, rollout=rollout)
        distances[f"{name}_open"] = task.distance(thetas)
        closed, distance, run = closed_loop_metrics(
            model, rollout, goals, starts, arguments.every, radius
        )
        if name == "perturbed":  # the same single re-plans in CPU time
            closed["single_replan_cpu_time_s"] = single_replan_time(
                model, run, goals, starts, rollout, clock=time.process_time
            )
        distances[f"{name}_closed"] = distance
        out[f"{name}_open_loop"] = metrics(distances[f"{name}_open"], radius)
        out[f"{name}_closed_loop"] = {**metrics(distance, radius), **closed}
        if name == "nominal" and arguments.refine:
            refined = refine(thetas, task, 10, seed=3, space="theta")
            out["nominal_refined_10"] = metrics(task.distance(refined.theta), radius)
    started = time.perf_counter()
    for goal in goals[:50]:
        model.predict(goal[None])
    out["query_single_ms"] = 1000 * (time.perf_counter() - started) / 50
    out["physics_step_us"] = physics_step_us(nominal)
    out["load_during_timing"] = load()
    out["segment_history"] = model.segments.history if model.segments else []
    out["distances_m"] = {k: v.tolist() for k, v in distances.items()}
    print(label, {k: out[k]["success_rate"] for k in out if k.endswith("loop")}, flush=True)
    return out


def figure(arms: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(arms), figsize=(4.2 * len(arms), 3.4), squeeze=False)
    for axis, arm in zip(axes[0], arms, strict=True):
        radius = 10.0 * rtla.arm_from_spec(arm["arm"]).reach  # mm
        bins = np.logspace(-2, 2.5, 40)
        for key, style in (
            ("nominal_open", "C0--"),
            ("nominal_closed", "C0-"),
            ("perturbed_open", "C3--"),
            ("perturbed_closed", "C3-"),
        ):
            values = 1000 * np.asarray(arm["distances_m"][key])
            counts, edges = np.histogram(np.clip(values, bins[0], bins[-1]), bins)
            axis.step(edges[:-1], counts, style, where="post", label=key.replace("_", ", "))
        axis.axvline(radius, color="k", lw=0.8)
        axis.set_xscale("log")
        axis.set_xlabel("final distance to the goal (mm)")
        axis.set_title(f"{arm['arm']}, T = {arm['duration_s']:g} s")
    axes[0][0].set_ylabel("goals")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    FIGURE.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIGURE, dpi=110)


def split_cell(closed: dict) -> str:
    """The perturbed closed loop's single re-plan: CPU time, then the wall time of its
    parts (rows measured before the split have none)."""
    if "single_replan_split_s" not in closed:
        return "-"
    split = closed["single_replan_split_s"]
    parts = " / ".join(f"{1e3 * split[k]:.2f}" for k in ("identification", "prediction", "plan"))
    return (
        f"{1e3 * closed['single_replan_cpu_time_s']:.2f} ms; {parts} ms; "
        f"+ {1e3 * split['observe']:.2f} ms"
    )


def markdown(report: dict) -> str:
    lines = [
        "# Closed-loop correction on the servo-driven arm (MuJoCo)",
        "",
        f"`benchmarks/bench_closed_loop.py` on {report['machine']}: {report['n_goals']} "
        "held-out area-uniform goals per arm, default start, R_c = 1 % of the reach, PD "
        "servos with the default gains. Servo-corrected model (plan profile per row), "
        "re-planned every DT s by the origin of the row (`predictive`: through a "
        "simulator of the arm identified online from its measured motion, nothing "
        "learnt; `reference`: offsets learnt from segments on perturbed arms). "
        "Perturbed: every goal on its own copy of the model (masses and inertias x "
        "U(0.8, 1.2), damping x U(0.5, 2), servo gains x U(0.8, 1.2); seed 7). Rows "
        "may come from several runs (`--arms` replaces its arms' rows).",
        "",
        "| arm | T | profile | origin, DT | nominal, open loop | nominal, closed loop | "
        "nominal + 10 updates | perturbed, open loop | perturbed, closed loop | training "
        "(base + correction + segments) | budget | query single | one re-plan single / "
        "batched per goal | single re-plan: CPU; identification / prediction / plan; + "
        "samples of the segment before | "
        "mj_step | load |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    cell = success_cell

    for arm in report["arms"]:
        t = arm["training_time_s"]
        closed = arm["nominal_closed_loop"]
        refined = cell(arm["nominal_refined_10"]) if "nominal_refined_10" in arm else "-"
        step = f"{arm['physics_step_us']:.1f} us" if "physics_step_us" in arm else "-"
        lines.append(
            f"| {arm['arm']} | {arm['duration_s']:g} s | {arm['profile']} "
            f"| {arm['origin']}, {arm['replan_every_s']:g} s | {cell(arm['nominal_open_loop'])} "
            f"| {cell(closed)} | {refined} "
            f"| {cell(arm['perturbed_open_loop'])} | {cell(arm['perturbed_closed_loop'])} "
            f"| {t['base']:.0f} + {t['correction']:.0f} + {t['segments']:.0f} s "
            f"| {arm.get('base_steps', '?')} steps, {arm.get('samples', '?')} / round "
            f"| {arm['query_single_ms']:.2f} ms "
            f"| {1e3 * closed['single_replan_time_s']:.2f} / "
            f"{1e3 * closed['replan_time_per_goal_s']:.3f} ms "
            f"| {split_cell(arm['perturbed_closed_loop'])} "
            f"| {step} "
            f"| {arm['load_during_training']:.1f} / {arm['load_during_timing']:.1f} |"
        )
    lines += [
        "",
        "Cells: success within R_c (median / p95 distance). Budget: gradient steps of "
        "the amortised base model and roll-outs per round of the servo correction (half "
        "as many reaches per round for the segments). Load: 1-minute load average "
        "at the end of training / of the timing (2 cores, shared). Single re-plan: the "
        "perturbed closed loop's first re-plan of one goal (median of 50), wall time in "
        "`one re-plan`, CPU time and the wall time of its identification (the factors "
        "solved for), prediction (simulations) and plan (segment, reference) in the next "
        "column, then the wall time of accumulating the samples measured in the segment "
        "before it (`observe`, done as they arrive, between re-plans; not in the re-plan's "
        "time); mj_step: CPU time of one physics step of the "
        "arm's model at the time of the timing (a prediction runs at most 80). "
        "Targets (issue 9): "
        "one-shot >= 99 % nominal, 100 % with <= 10 refinement updates (`--refine`; "
        "`bench_dynamic.py` measures it), >= 95 % perturbed "
        "open loop, >= 99 % perturbed closed loop, one re-plan <= 1 ms, query <= 0.5 ms, "
        "training <= 30 min.",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100 goals, short training")
    parser.add_argument("--arms", default="3dof,human,panda")
    parser.add_argument("--every", type=float, default=0.1)
    parser.add_argument("--profile", default="minimum_effort")
    parser.add_argument("--origin", default="predictive", choices=ORIGINS)
    parser.add_argument("--refine", action="store_true", help="also 10 refinement updates")
    parser.add_argument("--base-steps", type=int, default=None, help="amortised steps")
    parser.add_argument("--samples", type=int, default=None, help="roll-outs per round")
    arguments = parser.parse_args()
    n_goals = 100 if arguments.quick else 500
    if arguments.base_steps is None:
        arguments.base_steps = 1500 if arguments.quick else rtla.rtm.AmortisedSettings().steps
    if arguments.samples is None:
        arguments.samples = 1500 if arguments.quick else 4000
    measured = [benchmark_arm(a, arguments, n_goals) for a in arguments.arms.split(",")]
    order = [ARMS[label][0] for label in ARMS]
    arms = measured if arguments.quick else merged_arm_rows("closed_loop", measured, n_goals, order)
    report = {
        "machine": machine_description(),
        "n_goals": n_goals,
        "every": arguments.every,
        "profile": arguments.profile,
        "origin": arguments.origin,
        "base_steps": arguments.base_steps,
        "samples": arguments.samples,
        "arms": arms,
    }
    figure(arms)
    write_report("closed_loop", report, markdown(report))


if __name__ == "__main__":
    main()

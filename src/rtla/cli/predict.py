"""``rtla predict``: the reaches of goals with a trained reach task model."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable
from dataclasses import replace
from pathlib import Path
from typing import IO, Annotated, Any

import numpy as np
import typer

from rtla.cli.app import app
from rtla.cli.common import (
    ControllerOption,
    GoalOption,
    JsonFlag,
    PerturbOption,
    SimulatorOption,
    StartOption,
    check_output_directory,
    check_simulator_options,
    info,
    make_rollout,
    parse_floats,
    write_csv,
)
from rtla.cli.execution import (
    ControlRate,
    LimitsFile,
    arm_with_limits,
    control_rate,
    dynamics_for,
    parse_duration,
    write_trajectory_files,
)
from rtla.cli.goals_file import GoalsFile, chunk_seed
from rtla.cli.model_options import RefineSpace, RefineUpdates, check_refine, load_model_dir
from rtla.cli.outputs import JsonListStream
from rtla.cli.replan import ReplanEveryOption, check_replan, check_replan_for
from rtla.cli.settings_options import settings_option
from rtla.errors import ConfigurationError
from rtla.reach_settings import ReachSettings
from rtla.report import execution_report

#: ``--out`` animates the first this many goals (reach.gif, reach_0002.gif, ...).
MAX_ANIMATIONS = 8


@app.command()
def predict(
    model_dir: Annotated[Path, typer.Argument(help="Model directory written by rtla babble.")],
    goal: GoalOption = None,
    start: StartOption = None,
    goals: Annotated[
        Path | None, typer.Option("--goals", help="Goals CSV (x,y[,z][,q1..qN]).")
    ] = None,
    refine_updates: RefineUpdates = 0,
    refine_space: RefineSpace = "posture",
    seed: Annotated[int, typer.Option(help="Seed of the refinement.", min=0)] = 0,
    arm: Annotated[str | None, typer.Option(help="Check that the model is for this arm.")] = None,
    allow_unreachable: Annotated[
        bool, typer.Option("--allow-unreachable", help="Accept goals outside the reachable set.")
    ] = False,
    out: Annotated[
        Path | None, typer.Option(help="Directory for one trajectory CSV per goal.")
    ] = None,
    simulator: SimulatorOption = "kinematic",
    controller: ControllerOption = None,
    perturb: PerturbOption = None,
    duration: Annotated[
        str | None,
        typer.Option(
            "--duration",
            help="Execute at this duration in s, or 'auto': per goal the shortest at which "
            "every limit holds (exact time scaling). Default: the model's duration.",
            show_default=False,
        ),
    ] = None,
    limits: LimitsFile = None,
    control_rate_hz: ControlRate = None,
    replan_every: ReplanEveryOption = None,
    no_plots: Annotated[
        bool, typer.Option("--no-plots", help="Skip the animations (reach.gif) of --out.")
    ] = False,
    collision_weight: Annotated[
        float | None,
        settings_option(
            ReachSettings,
            "collision_weight",
            "--collision-weight",
            help="Default: the model's (0 unless it was made with one). The amortised "
            "model also charges it on every head's path when it picks one.",
            show_default=False,
        ),
    ] = None,
    as_json: JsonFlag = False,
) -> None:
    """Predict the reach of each goal with a trained model (optionally refined)."""
    from rtla.plots.animation import ANIMATION_FILE, save_reach_animation
    from rtla.predict import predict_reaches

    execute_duration: float | str | None = None
    if duration is not None:
        seconds, auto = parse_duration(duration)
        execute_duration = "auto" if auto else seconds
    rate = control_rate(control_rate_hz)
    check_simulator_options(simulator, controller, perturb)
    check_replan(replan_every, simulator, controller)
    check_output_directory(out)
    model = load_model_dir(model_dir, arm)
    if collision_weight is not None:  # a query setting: the model serves any k_S
        model.settings = replace(model.settings, collision_weight=collision_weight)
    check_replan_for(replan_every, model.settings.basis())
    execution_arm = arm_with_limits(model.arm, limits)
    check_refine(refine_updates, refine_space, simulator)
    rollout = make_rollout(model.arm, model.settings.basis(), simulator, controller, perturb)
    if (goal is None) == (goals is None):
        raise ConfigurationError("give either --goal X Y [--start Q..] or --goals FILE.csv")
    chunks: Callable[[], Iterable[tuple[np.ndarray, np.ndarray | None]]]
    if goals is not None:
        if start is not None:
            raise ConfigurationError(
                "--start goes with --goal; put starts in the goals file (q1..qN)"
            )
        goals_file = GoalsFile(goals, model.arm.dim, model.n_joints)
        for goal_values, starts in goals_file.chunks():  # every row checked before any work
            model.task(goal_values, starts, allow_unreachable=allow_unreachable)

        def chunks() -> Iterable[tuple[np.ndarray, np.ndarray | None]]:
            return goals_file.chunks(PREDICT_CHUNK)
    else:
        one = _single_goal(goal, start, model)

        def chunks() -> Iterable[tuple[np.ndarray, np.ndarray | None]]:
            return [one]

    head = {
        "model_dir": str(model_dir),
        "kind": model.kind,
        "arm": model.arm.spec,
        "refine_updates": refine_updates,
        "simulator": simulator,
        "controller": controller or ("servo" if simulator == "mujoco" else None),
        "perturbation": perturb,
        "replan_every_s": replan_every,
    }
    files: list[IO[str]] = []
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        files.append((out / "predictions.json").open("w"))
    stream = JsonListStream(files + ([sys.stdout] if as_json else []), head, "predictions")
    query_s, radius, done = 0.0, None, 0
    for index, (goal_values, starts) in enumerate(chunks()):
        result = predict_reaches(
            model,
            goal_values,
            starts,
            refine_updates=refine_updates,
            refine_space=refine_space,
            seed=chunk_seed(seed, index),
            rollout=rollout,
            allow_unreachable=allow_unreachable,
            replan_every=replan_every,
        )
        radius, query_s = result.task.radius, query_s + result.query_time_s
        predictions = result.per_goal()
        executables = result.executables(
            duration=execute_duration,
            control_rate_hz=rate,
            dynamics=dynamics_for(execution_arm),
            arm=execution_arm,
            self_collision=True,
        )
        for i, executable in enumerate(executables):
            predictions[i].update(execution_report(executable, rate))
            number = done + i + 1
            if out is not None:
                path = out / f"trajectory_{number:04d}.csv"
                write_csv(path, *result.trajectory_table(i))
                predictions[i]["trajectory_csv"] = str(path)
                if result.closed_loop is not None:
                    closed_path = out / f"closed_loop_{number:04d}.csv"
                    write_csv(closed_path, *result.closed_loop_table(i))
                    predictions[i]["closed_loop"]["trajectory_csv"] = str(closed_path)
                if number <= MAX_ANIMATIONS and not no_plots:  # reach.gif, reach_0002.gif ...
                    name = ANIMATION_FILE if number == 1 else f"reach_{number:04d}.gif"
                    gif = save_reach_animation(out / name, result.task.subset(i), result.thetas[i])
                    predictions[i]["animation_gif"] = str(gif)
                if control_rate_hz is not None:
                    predictions[i]["trajectory_files"] = write_trajectory_files(
                        out, executable, rate, prefix=f"{number:04d}_", arm=model.arm.spec
                    )
            stream.add(predictions[i])
            if not as_json:
                _report(predictions[i], replan_every)
        done += len(predictions)
    stream.close({"convergence_radius_m": radius, "query_time_s": query_s})
    for handle in files:
        handle.close()


#: Goals predicted and executed at a time from a goals file (each executable reach holds
#: its resampled trajectory, some 50 kB: a chunk stays near 50 MB).
PREDICT_CHUNK = 1024


def _single_goal(
    goal: str | None, start: str | None, model: Any
) -> tuple[np.ndarray, np.ndarray | None]:
    values = parse_floats(goal, "--goal")
    if values is None or values.size != model.arm.dim:
        got = 0 if values is None else values.size
        raise ConfigurationError(
            f"--goal needs {model.arm.dim} numbers for this {model.arm.dim}-D model "
            f"({model.arm.spec}), got {got}"
        )
    starts = parse_floats(start, "--start")
    if starts is not None:
        if starts.size != model.n_joints:
            raise ConfigurationError(
                f"--start needs {model.n_joints} angles (one per joint), got {starts.size}"
            )
        starts = starts[None]
    return values[None], starts


def _report(p: dict[str, Any], replan_every: float | None) -> None:
    verdict = "reached" if p["success"] else "NOT reached"
    info(
        f"goal {np.round(p['goal'], 4).tolist()}: {verdict}, final distance "
        f"{1000 * p['final_distance_m']:.2f} mm, final q "
        f"{np.round(p['final_q'], 4).tolist()}"
    )
    if "closed_loop" in p and replan_every is not None:
        closed = p["closed_loop"]
        info(
            f"  closed loop (re-planned every {replan_every:g} s): "
            f"{'reached' if closed['success'] else 'NOT reached'}, final distance "
            f"{1000 * closed['final_distance_m']:.2f} mm"
        )

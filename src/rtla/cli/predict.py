"""``rtla predict``: the reaches of goals with a trained reach task model."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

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
    check_simulator_options,
    info,
    make_rollout,
    parse_floats,
    print_json,
    read_goals_csv,
    to_jsonable,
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
from rtla.cli.model_options import RefineSpace, RefineUpdates, check_refine, load_model_dir
from rtla.cli.replan import ReplanEveryOption, check_replan, check_replan_for
from rtla.errors import ConfigurationError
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
    as_json: JsonFlag = False,
) -> None:
    """Predict the reach of each goal with a trained model (optionally refined)."""
    from rtla.predict import predict_reaches

    execute_duration: float | str | None = None
    if duration is not None:
        seconds, auto = parse_duration(duration)
        execute_duration = "auto" if auto else seconds
    rate = control_rate(control_rate_hz)
    check_simulator_options(simulator, controller, perturb)
    check_replan(replan_every, simulator, controller)
    model = load_model_dir(model_dir, arm)
    check_replan_for(replan_every, model.settings.basis())
    execution_arm = arm_with_limits(model.arm, limits)
    check_refine(refine_updates, refine_space, simulator)
    rollout = make_rollout(model.arm, model.settings.basis(), simulator, controller, perturb)
    if (goal is None) == (goals is None):
        raise ConfigurationError("give either --goal X Y [--start Q..] or --goals FILE.csv")
    if goals is not None:
        if start is not None:
            raise ConfigurationError(
                "--start goes with --goal; put starts in the goals file (q1..qN)"
            )
        goal_values, starts = read_goals_csv(goals, model.arm.dim, model.n_joints)
    else:
        values = parse_floats(goal, "--goal")
        if values is None or values.size != model.arm.dim:
            got = 0 if values is None else values.size
            raise ConfigurationError(
                f"--goal needs {model.arm.dim} numbers for this {model.arm.dim}-D model "
                f"({model.arm.spec}), got {got}"
            )
        goal_values = values[None]
        starts = parse_floats(start, "--start")
        if starts is not None:
            if starts.size != model.n_joints:
                raise ConfigurationError(
                    f"--start needs {model.n_joints} angles (one per joint), got {starts.size}"
                )
            starts = starts[None]
    result = predict_reaches(
        model,
        goal_values,
        starts,
        refine_updates=refine_updates,
        refine_space=refine_space,
        seed=seed,
        rollout=rollout,
        allow_unreachable=allow_unreachable,
        replan_every=replan_every,
    )
    task = result.task
    query_s = result.query_time_s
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
    if out is not None:
        for i in range(len(goal_values)):
            path = out / f"trajectory_{i + 1:04d}.csv"
            write_csv(path, *result.trajectory_table(i))
            predictions[i]["trajectory_csv"] = str(path)
            if result.closed_loop is not None:
                closed_path = out / f"closed_loop_{i + 1:04d}.csv"
                write_csv(closed_path, *result.closed_loop_table(i))
                predictions[i]["closed_loop"]["trajectory_csv"] = str(closed_path)
            if control_rate_hz is not None:
                predictions[i]["trajectory_files"] = write_trajectory_files(
                    out, executables[i], rate, prefix=f"{i + 1:04d}_", arm=model.arm.spec
                )
    payload = {
        "model_dir": str(model_dir),
        "kind": model.kind,
        "arm": model.arm.spec,
        "refine_updates": refine_updates,
        "simulator": simulator,
        "controller": controller or ("servo" if simulator == "mujoco" else None),
        "perturbation": perturb,
        "replan_every_s": replan_every,
        "convergence_radius_m": task.radius,
        "query_time_s": query_s,
        "predictions": predictions,
    }
    if out is not None:
        from rtla.plots.animation import ANIMATION_FILE, save_reach_animation

        # the motion of the first goal animated (reach.gif), each further one numbered
        for i in range(min(len(goal_values), MAX_ANIMATIONS)):
            name = ANIMATION_FILE if i == 0 else f"reach_{i + 1:04d}.gif"
            gif = save_reach_animation(out / name, task.subset(i), result.thetas[i])
            predictions[i]["animation_gif"] = str(gif)
        (out / "predictions.json").write_text(json.dumps(to_jsonable(payload), indent=2) + "\n")
    if as_json:
        print_json(payload)
    else:
        for p in predictions:
            verdict = "reached" if p["success"] else "NOT reached"
            info(
                f"goal {np.round(p['goal'], 4).tolist()}: {verdict}, final distance "
                f"{1000 * p['final_distance_m']:.2f} mm, final q "
                f"{np.round(p['final_q'], 4).tolist()}"
            )
            if "closed_loop" in p:
                closed = p["closed_loop"]
                info(
                    f"  closed loop (re-planned every {replan_every:g} s): "
                    f"{'reached' if closed['success'] else 'NOT reached'}, final distance "
                    f"{1000 * closed['final_distance_m']:.2f} mm"
                )

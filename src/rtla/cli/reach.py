"""``rtla reach``: learn one reach from scratch with PI^BB."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from rtla.arms import arm_from_spec
from rtla.cli.app import app
from rtla.cli.common import (
    ArmSpec,
    ControllerOption,
    GoalOption,
    JsonFlag,
    NoPlotsFlag,
    SimulatorOption,
    StartOption,
    check_output_directory,
    info,
    make_rollout,
    parse_floats,
    print_json,
    progress_bar,
    write_csv,
)
from rtla.cli.execution import (
    DURATION_DEFAULT,
    ControlRate,
    DurationChoice,
    LimitsFile,
    arm_with_limits,
    control_rate,
    dynamics_for,
    parse_duration,
    write_trajectory_files,
)
from rtla.cli.settings_options import (
    BasisOption,
    DtOption,
    ElitenessOption,
    InitialCovarianceOption,
    PresetOption,
    RadiusOption,
    RolloutsOption,
    UpdatesOption,
    given_on_command_line,
    settings_option,
)
from rtla.errors import ConfigurationError
from rtla.execute.plan import executable_reach
from rtla.execute.trajectory import check_sample_count
from rtla.pibb import PIBBSettings
from rtla.report import execution_report, history_table, reach_report
from rtla.solve import SolveResult, check_solve_sizes, solve
from rtla.task import ReachSettings, ReachTask


def trajectory_table(task: ReachTask, theta: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Header and rows (t, q1.., qd1.., qdd1..) of the roll-out of ``theta``."""
    return task.trajectory(theta).table()


@app.command()
def reach(
    ctx: typer.Context,
    arm: ArmSpec,
    goal: GoalOption = None,
    start: StartOption = None,
    updates: UpdatesOption = PIBBSettings.updates,
    rollouts: RolloutsOption = PIBBSettings.rollouts,
    seed: Annotated[int | None, typer.Option(help="Random seed (same seed, same result).")] = 0,
    radius: RadiusOption = ReachSettings.radius,
    eliteness: ElitenessOption = PIBBSettings.eliteness,
    initial_covariance: InitialCovarianceOption = PIBBSettings.initial_covariance,
    preset: PresetOption = "default",
    n_basis: BasisOption = ReachSettings.n_basis,
    duration: DurationChoice = DURATION_DEFAULT,
    dt: DtOption = ReachSettings.dt,
    limits: LimitsFile = None,
    control_rate_hz: ControlRate = None,
    rest_weight: Annotated[
        float, settings_option(ReachSettings, "rest_weight", "--rest-weight")
    ] = ReachSettings.rest_weight,
    collision_weight: Annotated[
        float, settings_option(ReachSettings, "collision_weight", "--collision-weight")
    ] = ReachSettings.collision_weight,
    limit_kinds: Annotated[
        str,
        settings_option(ReachSettings, "limit_kinds", "--limit-kinds", help="Comma-separated."),
    ] = ",".join(ReachSettings.limit_kinds),
    stop_on_success: Annotated[
        bool, settings_option(PIBBSettings, "stop_on_success", "--stop-on-success")
    ] = PIBBSettings.stop_on_success,
    allow_unreachable: Annotated[
        bool, settings_option(ReachSettings, "allow_unreachable", "--allow-unreachable")
    ] = ReachSettings.allow_unreachable,
    simulator: SimulatorOption = "kinematic",
    controller: ControllerOption = None,
    out: Annotated[
        Path | None, typer.Option(help="Directory for result, trajectory CSV and figures.")
    ] = None,
    as_json: JsonFlag = False,
    no_plots: NoPlotsFlag = False,
) -> None:
    """Learn a reach of ARM from START (at rest) to GOAL with PI^BB, from scratch."""
    started = time.perf_counter()
    if seed is not None and seed < 0:
        raise ConfigurationError(f"--seed must be a non-negative integer, got {seed}")
    check_output_directory(out)
    arm_model = arm_with_limits(arm_from_spec(arm), limits)
    learn_duration, auto_duration = parse_duration(duration)
    rate = control_rate(control_rate_hz)
    goal_values = parse_floats(goal, "--goal")
    if goal_values is None or goal_values.size == 0:
        raise ConfigurationError("--goal is required: give the goal position as --goal X Y")
    if goal_values.size != arm_model.dim:
        raise ConfigurationError(
            f"--goal needs {arm_model.dim} numbers for {arm_model.spec}, got {goal_values.size}"
        )
    start_values = parse_floats(start, "--start")
    if start_values is not None and start_values.size != arm_model.n_joints:
        raise ConfigurationError(
            f"--start needs {arm_model.n_joints} angles (one per joint), got {start_values.size}"
        )
    settings = ReachSettings.from_kwargs(  # it parses the comma-separated limit kinds
        n_basis=n_basis,
        duration=learn_duration,
        dt=dt,
        radius=radius,
        allow_unreachable=allow_unreachable,
        rest_weight=rest_weight,
        collision_weight=collision_weight,
        limit_kinds=limit_kinds,
    )
    rollout = make_rollout(arm_model, settings.basis(), simulator, controller)
    task = ReachTask(arm_model, goal_values, start_values, settings=settings, rollout=rollout)
    # the preset, and over it the PI^BB flags given on the command line
    pibb = PIBBSettings.preset(
        preset,
        **given_on_command_line(
            ctx, "updates", "rollouts", "eliteness", "initial_covariance", "stop_on_success"
        ),
    )
    check_solve_sizes(pibb, 1, task.theta_shape, task.basis.n_steps, arm_model.dim)
    if not auto_duration:  # the executed trajectory's samples, before the work
        check_sample_count(settings.duration, rate)
    with progress_bar("PI^BB updates", pibb.updates + 1, enabled=True) as advance:
        result = solve(task, seed=seed, settings=pibb, progress=lambda update, running: advance())
    executable = executable_reach(
        arm_model,
        settings,
        task.start,
        result.theta,
        duration="auto" if auto_duration else None,
        control_rate_hz=rate,
        dynamics=dynamics_for(arm_model),
        self_collision=True,
    )
    wall_time_s = time.perf_counter() - started
    payload = {**reach_report(task, result, wall_time_s), **execution_report(executable, rate)}
    if out is not None:
        write_outputs(out, task, result, payload, plots=not no_plots)
        if control_rate_hz is not None:
            payload["trajectory_files"] = write_trajectory_files(
                out, executable, rate, arm=arm_model.spec, goal=task.goal.tolist()
            )
    if as_json:
        print_json(payload)
    else:
        verdict = "reached" if result.success else "NOT reached"
        info(
            f"{verdict}: final distance {1000 * result.final_distance:.2f} mm "
            f"(R_c {1000 * task.radius:.1f} mm) after {result.updates} updates, "
            f"cost {result.cost:.4g}, {wall_time_s:.2f} s"
        )
        info(f"final q (rad): {np.round(result.final_configuration, 4).tolist()}")
        held = executable.limits
        info(
            f"duration {executable.duration_s:.3f} s"
            + (
                f" (auto, x{executable.factor:.3f} of {executable.nominal_duration_s:g} s)"
                if auto_duration
                else ""
            )
            + ": every limit holds"
            if held.holds
            else f"duration {executable.duration_s:.3f} s: limits violated: "
            + "; ".join(str(v) for v in held.violations[:3])
        )


def write_outputs(
    out: Path, task: ReachTask, result: SolveResult, payload: dict, plots: bool
) -> None:
    """Write result.json, theta.csv, trajectory.csv, history.csv, the figures and
    reach.gif (the motion animated)."""
    from rtla.cli.common import to_jsonable

    out.mkdir(parents=True, exist_ok=True)
    (out / "result.json").write_text(json.dumps(to_jsonable(payload), indent=2) + "\n")
    n = task.n_joints
    write_csv(out / "theta.csv", [f"joint{i + 1}" for i in range(n)], result.theta)
    write_csv(out / "trajectory.csv", *trajectory_table(task, result.theta))
    write_csv(out / "history.csv", *history_table(result))
    if plots:
        from rtla.plots.reach import save_reach_figures

        save_reach_figures(out, task, result)
        from rtla.plots.animation import ANIMATION_FILE, save_reach_animation

        save_reach_animation(out / ANIMATION_FILE, task, result.theta)

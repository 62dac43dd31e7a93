"""``rtla evaluate``: judge a reach task model on held-out goals."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from rtla.cli.app import app
from rtla.cli.common import (
    ControllerOption,
    JsonFlag,
    PerturbOption,
    SimulatorOption,
    check_simulator_options,
    info,
    make_rollout,
    print_json,
    progress_bar,
    read_goals_csv,
    to_jsonable,
    write_csv,
)
from rtla.cli.model_options import RefineSpace, RefineUpdates, check_refine, load_model_dir
from rtla.cli.replan import ReplanEveryOption, check_replan, check_replan_for
from rtla.errors import ConfigurationError


@app.command()
def evaluate(
    model_dir: Annotated[Path, typer.Argument(help="Model directory written by rtla babble.")],
    goals: Annotated[
        Path | None, typer.Option("--goals", help="Goals CSV (x,y[,z][,q1..qN]).")
    ] = None,
    n: Annotated[
        int, typer.Option("--n", help="Held-out goals uniform over the reachable set.")
    ] = 1000,
    refine_updates: RefineUpdates = 0,
    refine_space: RefineSpace = "posture",
    seed: Annotated[
        int, typer.Option(help="Seed of the held-out goals and PI^BB runs.", min=0)
    ] = 0,
    no_scratch: Annotated[
        bool, typer.Option("--no-scratch", help="Skip solving every goal from scratch.")
    ] = False,
    arm: Annotated[str | None, typer.Option(help="Check that the model is for this arm.")] = None,
    out: Annotated[
        Path | None, typer.Option(help="Directory for figures and per-goal CSV.")
    ] = None,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the error map.")] = False,
    simulator: SimulatorOption = "kinematic",
    controller: ControllerOption = None,
    perturb: PerturbOption = None,
    replan_every: ReplanEveryOption = None,
    as_json: JsonFlag = False,
) -> None:
    """Judge a model on held-out goals: success within R_c, errors, cost gap, query time."""
    from rtla.evaluate import evaluate_model, heldout_goals, training_summary

    check_simulator_options(simulator, controller, perturb)
    check_replan(replan_every, simulator, controller)
    model = load_model_dir(model_dir, arm)
    check_refine(refine_updates, refine_space, simulator)
    check_replan_for(replan_every, model.settings.basis())
    rollout = make_rollout(model.arm, model.settings.basis(), simulator, controller, perturb)
    if goals is not None:
        goal_values, starts = read_goals_csv(goals, model.arm.dim, model.n_joints)
        model.task(goal_values, starts)  # validates reachability
        if starts is None:
            starts = np.broadcast_to(model.arm.default_start(), (len(goal_values), model.n_joints))
        source = str(goals)
    else:
        if n < 1:
            raise ConfigurationError(f"--n must be >= 1, got {n}")
        goal_values, starts = heldout_goals(model, n, seed)
        source = "uniform over the reachable set"
    with progress_bar("evaluating", 1, enabled=not as_json) as advance:
        result = evaluate_model(
            model,
            goal_values,
            starts,
            refine_updates=refine_updates,
            refine_space=refine_space,
            seed=seed,
            scratch=not no_scratch,
            rollout=rollout,
            replan_every=replan_every,
        )
        advance()
    out_dir = out if out is not None else model_dir / "evaluation"
    per_goal = {"one-shot": result.pop("distance_one_shot")}
    if "distance_refined" in result:
        per_goal[f"refined ({refine_updates} updates)"] = result.pop("distance_refined")
    if "distance_closed_loop" in result:
        per_goal[f"closed_loop (every {replan_every:g} s)"] = result.pop("distance_closed_loop")
    payload = {
        "model_dir": str(model_dir),
        "kind": model.kind,
        "arm": model.arm.spec,
        "goals": source,
        "simulator": simulator,
        "controller": controller or ("servo" if simulator == "mujoco" else None),
        "perturbation": perturb,
        **result,
        "training_tasks": training_summary(model).get("n_tasks"),
    }
    write_csv(
        out_dir / "evaluation_goals.csv",
        [
            *["x", "y", "z"][: model.arm.dim],
            *[f"q{i + 1}" for i in range(model.n_joints)],
            *[f"distance_{k.split()[0]}_m" for k in per_goal],
        ],
        np.column_stack([goal_values, starts, *per_goal.values()]),
    )
    (out_dir / "evaluation.json").write_text(json.dumps(to_jsonable(payload), indent=2) + "\n")
    if not no_plots:
        from rtla.plots.babble import error_map_figure, save_figure
        from rtla.store import BabbleStore, store_started

        training = None
        store = model_dir / "babble.sqlite"
        if store_started(store):  # an empty file (a run killed at its start) has no tasks
            with BabbleStore.open(store, read_only=True) as opened:  # never changes it
                training = opened.tasks()["goal"]
        figure = error_map_figure(
            model.arm,
            goal_values,
            per_goal,
            result["convergence_radius_m"],
            training,
            title=f"{model.kind} RTM on {len(goal_values)} held-out goals, {model.arm.spec}",
        )
        payload["figures"] = [str(save_figure(figure, out_dir / "error_map.png"))]
    if as_json:
        print_json(payload)
    else:
        one = result["one_shot"]
        info(
            f"one-shot: {one['success_rate']:.1%} within R_c "
            f"({1000 * result['convergence_radius_m']:.1f} mm), median "
            f"{1000 * one['median_distance_m']:.2f} mm, p95 {1000 * one['p95_distance_m']:.2f} mm,"
            f" max {1000 * one['max_distance_m']:.2f} mm, mean cost {one['mean_cost']:.3f}"
        )
        if "refined" in result:
            ref = result["refined"]
            info(
                f"refined ({refine_updates} updates): {ref['success_rate']:.1%} within R_c, "
                f"median {1000 * ref['median_distance_m']:.2f} mm, mean cost {ref['mean_cost']:.3f}"
            )
        if "closed_loop" in result:
            closed = result["closed_loop"]
            info(
                f"closed loop (re-planned every {replan_every:g} s): "
                f"{closed['success_rate']:.1%} within R_c, median "
                f"{1000 * closed['median_distance_m']:.2f} mm, p95 "
                f"{1000 * closed['p95_distance_m']:.2f} mm; "
                f"{1e3 * closed['single_replan_time_s']:.3f} ms per single re-plan"
            )
        if "scratch" in result:
            info(
                f"from scratch: mean cost {result['scratch']['mean_cost']:.3f}; gap "
                + ", ".join(f"{k} {v:+.3f}" for k, v in result["cost_gap_to_scratch"].items())
            )
        info(
            f"query {1e6 * result['query_time_per_goal_s']:.2f} us/goal batched, "
            f"{1e3 * result['single_query_time_s']:.3f} ms single; written to {out_dir}"
        )

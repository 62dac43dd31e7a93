"""``rtla evaluate``: judge a reach task model on held-out goals."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from rtla.cli.app import app
from rtla.cli.common import (
    ControllerOption,
    JsonFlag,
    PerturbOption,
    SimulatorOption,
    check_output_directory,
    check_simulator_options,
    info,
    make_rollout,
    print_json,
    progress_bar,
    to_jsonable,
)
from rtla.cli.model_options import (
    RefineSpace,
    RefineUpdates,
    check_refine,
    load_model_dir,
    training_goals,
)
from rtla.cli.outputs import CsvStream
from rtla.cli.replan import ReplanEveryOption, check_replan, check_replan_for

#: Most goals drawn on the error map (the first ones of the file).
MAP_POINTS = 20000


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
    from rtla.cli.goals_file import CHUNK_ROWS, GoalsFile, chunk_seed
    from rtla.cli.sizes import check_goal_count
    from rtla.evaluate import evaluate_chunks, heldout_goals, training_summary

    check_simulator_options(simulator, controller, perturb)
    check_replan(replan_every, simulator, controller)
    check_output_directory(out)
    model = load_model_dir(model_dir, arm)
    check_refine(refine_updates, refine_space, simulator)
    check_replan_for(replan_every, model.settings.basis())
    rollout = make_rollout(model.arm, model.settings.basis(), simulator, controller, perturb)
    default_start = model.arm.default_start()

    def with_starts(goal_values: np.ndarray, starts: np.ndarray | None) -> tuple[Any, Any]:
        if starts is None:
            starts = np.broadcast_to(default_start, (len(goal_values), model.n_joints))
        return goal_values, starts

    chunks: Callable[[], Iterator[tuple[Any, Any]]]
    if goals is not None:
        goals_file = GoalsFile(goals, model.arm.dim, model.n_joints)
        for goal_values, starts in goals_file.chunks():  # every row checked before any work
            model.task(goal_values, starts)  # validates reachability

        def chunks() -> Iterator[tuple[Any, Any]]:
            for goal_values, starts in goals_file.chunks():
                yield with_starts(goal_values, starts)

        source = str(goals)
    else:
        check_goal_count("--n", n, model.arm.dim + model.n_joints)
        heldout, heldout_starts = heldout_goals(model, n, seed)

        def chunks() -> Iterator[tuple[Any, Any]]:
            for first in range(0, n, CHUNK_ROWS):
                yield (
                    heldout[first : first + CHUNK_ROWS],
                    heldout_starts[first : first + CHUNK_ROWS],
                )

        source = "uniform over the reachable set"
    out_dir = out if out is not None else model_dir / "evaluation"
    kinds = ["one_shot"] + (["refined"] if refine_updates > 0 else [])
    kinds += ["closed_loop"] if replan_every is not None else []
    columns = {
        "one_shot": "distance_one-shot_m",
        "refined": "distance_refined_m",
        "closed_loop": "distance_closed_loop_m",
    }
    header = [
        *["x", "y", "z"][: model.arm.dim],
        *[f"q{i + 1}" for i in range(model.n_joints)],
        *[columns[k] for k in kinds],
    ]
    plotted: list[np.ndarray] = []  # the goals of the error map (at most MAP_POINTS)
    with CsvStream(out_dir / "evaluation_goals.csv", header) as table:

        def on_chunk(goal_values: np.ndarray, starts: np.ndarray, part: dict[str, Any]) -> None:
            distances = [part[f"distance_{k}"] for k in kinds]
            table.write(np.column_stack([goal_values, starts, *distances]))
            if sum(len(p) for p in plotted) < MAP_POINTS:
                plotted.append(np.asarray(goal_values))

        with progress_bar("evaluating", 1, enabled=not as_json) as advance:
            result = evaluate_chunks(
                model,
                chunks(),
                refine_updates=refine_updates,
                refine_space=refine_space,
                seeds=lambda index: chunk_seed(seed, index),
                scratch=not no_scratch,
                rollout=rollout,
                on_chunk=on_chunk,
                replan_every=replan_every,
            )
            advance()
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
    (out_dir / "evaluation.json").write_text(json.dumps(to_jsonable(payload), indent=2) + "\n")
    if not no_plots:
        from rtla.plots.babble import error_map_figure, save_figure

        map_goals = np.concatenate(plotted)[:MAP_POINTS]
        n_goals = len(per_goal["one-shot"])
        figure = error_map_figure(
            model.arm,
            map_goals,
            {k: v[: len(map_goals)] for k, v in per_goal.items()},
            result["convergence_radius_m"],
            training_goals(model_dir / "babble.sqlite", model.arm.dim),
            title=f"{model.kind} RTM on {n_goals} held-out goals, {model.arm.spec}"
            + (f" (first {len(map_goals)} shown)" if len(map_goals) < n_goals else ""),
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

"""``rtla babble``: goal babbling over the reachable space, then a reach task model."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from rtla import interrupts
from rtla.babbling.config import DEFAULT_BABBLE_PIBB, BabbleConfig
from rtla.babbling.models import DEFAULT_MODEL
from rtla.babbling.simulator import SIMULATOR_HELP, SIMULATORS
from rtla.babbling.strategies import strategy_names
from rtla.cli.app import app
from rtla.cli.babble_interrupt import kept_on_failure
from rtla.cli.common import (
    ArmSpec,
    JsonFlag,
    info,
    print_json,
    progress_bar,
)
from rtla.cli.settings_options import settings_option
from rtla.cli.sizes import check_store_size
from rtla.errors import ConfigurationError
from rtla.parallel import BACKENDS
from rtla.pibb import PIBBSettings
from rtla.rtm.amortised.settings import TRAINERS, AmortisedSettings
from rtla.solve import check_solve_sizes
from rtla.store import STORE_NAME, StoreLock, store_started
from rtla.task import ReachSettings

#: Defaults of ``rtla babble``, read from the settings dataclasses they fill.
_BABBLE_PIBB = PIBBSettings.from_kwargs(**DEFAULT_BABBLE_PIBB)
_BABBLE_REACH = ReachSettings()


@app.command()
def babble(
    arm: ArmSpec,
    goals: Annotated[int, typer.Option("--goals", help="Number of babbling tasks M.")],
    out: Annotated[Path, typer.Option(help="Model directory (store, model files, figures).")],
    vary_start: Annotated[
        bool, typer.Option("--vary-start", help="A random start per task (else the default).")
    ] = BabbleConfig.vary_start,
    start_low: Annotated[
        float, typer.Option(help="Lowest start angle (rad).")
    ] = BabbleConfig.start_range[0],
    start_high: Annotated[
        float, typer.Option(help="Highest start angle (rad).")
    ] = BabbleConfig.start_range[1],
    strategy: Annotated[
        str, typer.Option(help=" | ".join(strategy_names()) + ".")
    ] = BabbleConfig.strategy,
    simulator: Annotated[str, typer.Option(help=SIMULATOR_HELP + ".")] = BabbleConfig.simulator,
    backend: Annotated[str, typer.Option(help=" | ".join(BACKENDS) + ".")] = "local",
    workers: Annotated[
        int | None, typer.Option(help="Worker processes / Ray CPUs (default: all cores).")
    ] = None,
    ray_address: Annotated[
        str | None, typer.Option(help="Ray cluster address (default: a local cluster).")
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed (same seed, same store).")] = BabbleConfig.seed,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the interrupted run in --out.")
    ] = False,
    chunk_size: Annotated[
        int, typer.Option(help="Tasks per batched PI^BB solve.")
    ] = BabbleConfig.chunk_size,
    hindsight: Annotated[
        int, typer.Option(help="Extra exploration roll-outs kept per task as examples.")
    ] = BabbleConfig.hindsight,
    updates: Annotated[
        int, typer.Option(help="Largest number of PI^BB updates per task.")
    ] = _BABBLE_PIBB.updates,
    rollouts: Annotated[int, typer.Option(help="Roll-outs K per update.")] = _BABBLE_PIBB.rollouts,
    plateau: Annotated[
        int, typer.Option(help="Stop a task after this many updates without improvement.")
    ] = _BABBLE_PIBB.plateau_updates,
    stop_on_success: Annotated[
        bool, typer.Option("--stop-on-success", help="Stop a task once within R_c.")
    ] = _BABBLE_PIBB.stop_on_success,
    n_basis: Annotated[
        int, typer.Option("--basis", help="Basis functions B per joint.")
    ] = _BABBLE_REACH.n_basis,
    duration: Annotated[
        float, typer.Option(help="Reach duration T in s.")
    ] = _BABBLE_REACH.duration,
    dt: Annotated[float, typer.Option(help="Integration step in s.")] = _BABBLE_REACH.dt,
    radius: Annotated[
        float | None, typer.Option(help="Convergence radius R_c in m (default 1 % of reach).")
    ] = _BABBLE_REACH.radius,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the figures.")] = False,
    model: Annotated[
        str,
        typer.Option(
            help="Reach task model to write: amortised (trains itself on freshly sampled "
            "goals through the closed-form cost and never reads the babbled tasks; they "
            "only validate it) | nearest | local_linear (fitted to the babbled examples)."
        ),
    ] = DEFAULT_MODEL,
    train_steps: Annotated[
        int | None,
        typer.Option(
            help="Gradient steps of the amortised model (default: its own, "
            "AmortisedSettings.steps, about 45 s)."
        ),
    ] = None,
    trainer: Annotated[
        str,
        settings_option(
            AmortisedSettings,
            "trainer",
            help=f"Of the amortised model: {' | '.join(TRAINERS)}.",
        ),
    ] = AmortisedSettings.trainer,
    as_json: JsonFlag = False,
) -> None:
    """Babble GOALS reach tasks over ARM's reachable space, store them, write an RTM.

    The default amortised model does not learn from the babbled tasks: it trains on
    freshly sampled goals through the closed-form cost, and the babbled tasks only
    validate it (model_success_on_babbled_goals). --model nearest or local_linear is
    fitted to the babbled examples. The learning curve is always that of a
    nearest-neighbour model of the examples. --simulator mujoco runs every roll-out on
    the servo-driven arm in MuJoCo (the store records the simulated outcomes).
    """
    from rtla.arms import arm_from_spec
    from rtla.babbling import model_kinds, run_babble

    models = model_kinds()
    arm_model = arm_from_spec(arm)
    if simulator not in SIMULATORS:
        raise ConfigurationError(
            f"--simulator must be one of {', '.join(SIMULATORS)}; got {simulator!r}"
        )
    if backend not in BACKENDS:
        raise ConfigurationError(f"--backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
    if goals < 1:
        raise ConfigurationError(f"--goals must be >= 1, got {goals}")
    check_store_size(  # one row of numbers per task and per hindsight roll-out
        "--goals",
        goals,
        8 * (1 + max(hindsight, 0)) * (n_basis * arm_model.n_joints + 3 * arm_model.n_joints + 8),
        out,
    )
    if model not in models:
        raise ConfigurationError(f"--model must be one of {', '.join(models)}; got {model!r}")
    if train_steps is not None and train_steps < 1:
        raise ConfigurationError(f"--train-steps must be >= 1, got {train_steps}")
    if trainer not in TRAINERS:
        raise ConfigurationError(f"--trainer must be one of {', '.join(TRAINERS)}; got {trainer!r}")
    train_options = {} if trainer == AmortisedSettings.trainer else {"trainer": trainer}
    if train_options:
        if model != "amortised":
            raise ConfigurationError(f"--trainer applies to the amortised model, not {model}")
        from rtla.rtm.amortised.training import require_trainer

        require_trainer(trainer)  # before any babbling: torch installed?
    config = BabbleConfig(
        arm=arm_model.spec,
        goals=goals,
        strategy=strategy,
        seed=seed,
        vary_start=vary_start,
        start_range=(start_low, start_high),
        chunk_size=chunk_size,
        hindsight=hindsight,
        simulator=simulator,
        reach_settings={"n_basis": n_basis, "duration": duration, "dt": dt, "radius": radius},
        pibb_settings={
            "updates": updates,
            "rollouts": rollouts,
            "plateau_updates": plateau,
            "stop_on_success": stop_on_success,
        },
    )
    reach_settings = config.reach()
    check_solve_sizes(
        config.pibb(),
        config.chunk_size,
        (reach_settings.n_basis, arm_model.n_joints),
        reach_settings.basis().n_steps,
        arm_model.dim,
    )
    if (out / STORE_NAME).exists():
        StoreLock(out / STORE_NAME).acquire().release()  # refused if a run is using it
    if not resume and store_started(out / STORE_NAME):
        raise ConfigurationError(
            f"{out} already holds a babbling run; add --resume to continue it "
            "or choose another --out"
        )
    with progress_bar("babbling tasks", goals) as advance, kept_on_failure(out, goals):
        state = {"done": 0}

        def progress(done: int, total: int) -> None:
            interrupts.check()
            advance(done - state["done"])
            state["done"] = done

        def train_progress(step: int, steps: int, record: dict[str, float]) -> None:
            interrupts.check()
            info(
                f"training the amortised model: step {step}/{steps}, validation "
                f"{record['success']:.1%} within R_c, median "
                f"{1000 * record['median_error_m']:.2f} mm"
            )

        summary = run_babble(
            config,
            out,
            backend=backend,
            workers=workers,
            address=ray_address,
            resume=resume,
            progress=progress,
            model_kind=model,
            train_steps=train_steps,
            train_progress=train_progress,
            train_options=train_options,
        )
    if not no_plots and summary["learning_curve"]:
        from rtla.plots.babble import learning_curve_figure, save_figure

        records = [
            {**r, "radius_m": config.reach().convergence_radius(arm_model)}
            for r in summary["learning_curve"]
        ]
        where = " in MuJoCo" if simulator == "mujoco" else ""
        title = f"nearest-neighbour RTM, {arm_model.spec}, {strategy} babbling{where} (probe goals)"
        summary["figures"] = [
            str(save_figure(learning_curve_figure(records, title), out / "learning_curve.png"))
        ]
    if as_json:
        print_json(summary)
    else:
        last = summary["learning_curve"][-1] if summary["learning_curve"] else {}
        info(
            f"babbled {summary['n_tasks']} tasks ({summary['babble_success_rate']:.1%} reached "
            f"their goal; {summary['solve_time_s']:.1f} s of solving on {summary['workers']} "
            f"{backend} worker(s)), {summary['n_examples']} examples; {model} model in {out} "
            f"({summary['wall_time_s']:.1f} s in all)"
        )
        if "model_success_on_babbled_goals" in summary:
            info(
                f"{model} model one-shot on the babbled goals: "
                f"{summary['model_success_on_babbled_goals']:.1%} within R_c"
            )
        if last:
            info(
                f"nearest-neighbour model of the examples, one-shot on probe goals: "
                f"{last['success_rate']:.1%} within R_c, "
                f"median {1000 * last['median_distance_m']:.1f} mm"
            )

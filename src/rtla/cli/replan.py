"""``--replan-every DT``: closed-loop execution for ``rtla evaluate`` and ``rtla predict``."""

from __future__ import annotations

from typing import Annotated, Any

import typer

from rtla.errors import ConfigurationError

#: ``--replan-every DT``: re-plan every DT s from the simulated state (closed loop).
ReplanEveryOption = Annotated[
    float | None,
    typer.Option(
        "--replan-every",
        help="With --simulator mujoco (servo controller): also execute each reach in closed "
        "loop, re-planning the rest of the movement every DT s (a multiple of the policy's "
        "dt, below T) from the simulated state (q, q') to the goal in the remaining time.",
        show_default=False,
    ),
]


def check_replan(every: float | None, simulator: str, controller: str | None) -> None:
    """Refuse ``--replan-every`` without MuJoCo's servo controller (before any work)."""
    if every is None:
        return
    if simulator != "mujoco":
        raise ConfigurationError("--replan-every needs --simulator mujoco")
    if controller not in (None, "servo"):
        raise ConfigurationError("--replan-every needs the servo controller")
    if not every > 0 or every == float("inf"):
        raise ConfigurationError(
            f"--replan-every must be a positive number of seconds, got {every}"
        )


def check_replan_for(every: float | None, basis: Any) -> None:
    """Refuse an interval that is no multiple of the model's ``dt`` or leaves no re-plan."""
    if every is not None:
        from rtla.rollout.closed_loop import replan_steps

        replan_steps(basis, every)


__all__ = ["ReplanEveryOption", "check_replan", "check_replan_for"]

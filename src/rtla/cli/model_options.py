"""Options and helpers shared by ``rtla evaluate`` and ``rtla predict``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from rtla.errors import ConfigurationError

#: Most PI^BB updates ``--refine`` runs from each prediction (a refinement is a few; a
#: from-scratch solve is 100).
MAX_REFINE_UPDATES = 100_000
#: ``--refine U``: PI^BB updates from each prediction.
RefineUpdates = Annotated[
    int, typer.Option("--refine", help="PI^BB updates from each prediction (0: one-shot).")
]
#: ``--refine-space``: where the refinement searches (see rtla.rtm.refine).
RefineSpace = Annotated[
    str,
    typer.Option(help="Refine by PI^BB over the final joint angles (posture, default) or theta."),
]


def check_refine(updates: int, space: str, simulator: str = "kinematic") -> None:
    from rtla.rtm.refinement import REFINE_SPACES

    if not 0 <= updates <= MAX_REFINE_UPDATES:
        raise ConfigurationError(
            f"--refine must be 0 to {MAX_REFINE_UPDATES} PI^BB updates, got {updates}"
        )
    if space not in REFINE_SPACES:
        raise ConfigurationError(
            f"--refine-space must be one of {', '.join(REFINE_SPACES)}, got {space!r}"
        )
    if updates > 0 and space == "posture" and simulator == "mujoco":
        raise ConfigurationError(
            "posture refinement needs the kinematic roll-out; with --simulator mujoco "
            "use --refine-space theta"
        )


def load_model_dir(model_dir: Path, arm: str | None):
    from rtla.rtm import load_model

    model = load_model(model_dir)
    if arm is not None:
        model.check_compatible(arm)
    return model


def training_goals(store: Path, dim: int) -> np.ndarray | None:
    """The babbled goals of a model's store (for the error map); None without a store.

    A store that is not a readable babbling store (bytes or types malformed) is a
    :class:`~rtla.errors.ConfigurationError` naming it.
    """
    import sqlite3

    from rtla.store import BabbleStore, store_started

    if not store.exists() or not store_started(store):  # an empty file: a run killed at
        return None  # its start, no tasks (and it is never turned into a database)
    try:
        with BabbleStore.open(store, read_only=True) as opened:  # never changes it
            goals = np.asarray(opened.tasks()["goal"], dtype=float)
    except ConfigurationError:
        raise
    except (sqlite3.Error, OSError, ValueError, TypeError, KeyError, IndexError) as error:
        raise ConfigurationError(
            f"{store} cannot be read as a babbling store ({type(error).__name__}: {error})"
        ) from None
    if goals.size and (goals.ndim != 2 or goals.shape[1] != dim):
        raise ConfigurationError(f"{store}: its goals have shape {goals.shape}, not (M, {dim})")
    return goals

"""Shared pieces of the command line: errors, JSON output, progress, goal files.

Conventions (DESIGN.md): with ``--json`` a command prints exactly one JSON object on
stdout and nothing else; progress and messages go to stderr. Bad input raises
:class:`rtla.errors.ConfigurationError`, which :func:`rtla.cli.main` turns into a
one-line message and exit code 2.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from rtla.errors import ConfigurationError

stderr_console = Console(stderr=True)

#: ``--json``: one JSON object on stdout, nothing else (progress and messages on stderr).
JsonFlag = Annotated[
    bool, typer.Option("--json", help="Print one JSON object on stdout (progress on stderr).")
]
#: ``--no-plots``: skip the figures of ``--out``.
NoPlotsFlag = Annotated[bool, typer.Option("--no-plots", help="Skip the figures.")]
#: ``--arm``: an arm spec (required).
ArmSpec = Annotated[
    str,
    typer.Option(
        help="Arm spec: planar:L1,...,LN | human | equidistant | inverted | "
        "urdf:PATH:BASE_LINK:TIP_LINK | panda | ur5 | iiwa."
    ),
]
#: ``--goal X Y [Z]``: one goal (the multi-value flag is joined by :func:`rtla.cli.main`).
GoalOption = Annotated[
    str | None,
    typer.Option(
        help="Goal position in metres: --goal X Y (planar) or X Y Z (spatial).",
        show_default=False,
    ),
]
#: ``--start Q1 .. QN``: one start configuration.
StartOption = Annotated[
    str | None,
    typer.Option(
        help="Start angles in rad, one per joint: --start Q1 .. QN (default: the arm's "
        "default start).",
        show_default=False,
    ),
]
#: ``--simulator``: how a policy is executed.
SimulatorOption = Annotated[
    str,
    typer.Option(
        help="kinematic (the exact closed form) | mujoco (a dynamic simulation: the plan "
        "tracked by joint servos; extra 'mujoco')."
    ),
]
SIMULATORS = ("kinematic", "mujoco")
#: ``--perturb SEED``: execute each goal on its own perturbed copy of the MuJoCo model.
PerturbOption = Annotated[
    int | None,
    typer.Option(
        "--perturb",
        help="With --simulator mujoco: execute each goal on a copy of the model whose link "
        "masses and inertias are scaled by U(0.8, 1.2), joint damping by U(0.5, 2) and servo "
        "gains by U(0.8, 1.2), drawn per goal from this seed (model error).",
        show_default=False,
    ),
]


def _controllers() -> tuple[str, ...]:
    # the module imports numpy and scipy only (MuJoCo is imported when a model is built)
    from rtla.rollout.controllers import CONTROLLERS

    return CONTROLLERS


#: ``--controller``: how the MuJoCo arm executes the plan (values from the library).
ControllerOption = Annotated[
    str | None,
    typer.Option(
        help=" | ".join(_controllers())
        + ": how the simulated arm executes the plan (with --simulator mujoco; "
        "default servo): PD servos on the plan, or its inverse-dynamics torque plus "
        "the same PD feedback, within the arm's effort limits.",
        show_default=False,
    ),
]


def make_rollout(
    arm: Any,
    basis: Any,
    simulator: str,
    controller: str | None = None,
    perturbation: int | None = None,
) -> Any:
    """The roll-out of ``--simulator`` (and ``--controller``, ``--perturb``): None (the
    task's closed form) or a MuJoCo one."""
    check_simulator_options(simulator, controller, perturbation)
    if simulator == "kinematic":
        return None
    from rtla.rollout.mujoco import MujocoRollout

    return MujocoRollout.for_arm(
        arm, basis, controller=controller or "servo", perturbation=perturbation
    )


def check_simulator_options(
    simulator: str, controller: str | None = None, perturbation: int | None = None
) -> None:
    """Refuse a bad combination of ``--simulator``, ``--controller`` and ``--perturb``
    (before any work is done)."""
    if simulator not in SIMULATORS:
        raise ConfigurationError(f"--simulator must be kinematic or mujoco, got {simulator!r}")
    if controller is not None and simulator != "mujoco":
        raise ConfigurationError("--controller needs --simulator mujoco")
    if perturbation is not None and simulator != "mujoco":
        raise ConfigurationError("--perturb needs --simulator mujoco")
    if perturbation is not None and perturbation < 0:
        raise ConfigurationError(f"--perturb must be a seed >= 0, got {perturbation}")
    controllers = _controllers()
    if controller is not None and controller not in controllers:
        raise ConfigurationError(
            f"--controller must be {' or '.join(controllers)}, got {controller!r}"
        )


def check_output_directory(out: Path | None) -> None:
    """Refuse an ``--out`` that cannot become a directory, before any work is done."""
    if out is None:
        return
    if str(out) == "":
        raise ConfigurationError("--out must name a directory, got ''")
    for path in (out, *out.parents):
        if path.exists():
            if not path.is_dir():
                raise ConfigurationError(f"--out {out}: {path} exists and is not a directory")
            break


def to_jsonable(value: Any) -> Any:
    """Convert numpy values (recursively) to plain JSON types; non-finite floats to None.

    The common types are told apart by ``type`` first (the records of ``rtla predict``
    are converted once per goal, millions of times for a large goals file); a numpy
    array of integers, or of floats that are all finite, is converted by one
    ``tolist``."""
    kind = type(value)
    if kind is float:
        return value if math.isfinite(value) else None
    if kind is str or kind is int or kind is bool or value is None:
        return value
    if kind is dict:
        return {k if type(k) is str else str(k): to_jsonable(v) for k, v in value.items()}
    if kind is list or kind is tuple:
        return [to_jsonable(v) for v in value]
    if kind is np.ndarray and (
        value.dtype.kind in "iub" or (value.dtype.kind == "f" and np.isfinite(value).all())
    ):
        return value.tolist()
    return _to_jsonable(value)


def _to_jsonable(value: Any) -> Any:
    """:func:`to_jsonable` of any other value (subclasses, non-finite arrays, ...)."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.bool_ | bool):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating | float):
        number = float(value)
        return number if math.isfinite(number) else None
    if isinstance(value, Path):
        return str(value)
    return value


def json_text(value: Any) -> str:
    """``json.dumps(to_jsonable(value))``, faster: the value is encoded as it is, numpy
    values converted as the encoder meets them (one ``tolist`` per array); only a value
    holding a non-finite float is converted by :func:`to_jsonable` first (to ``null``).
    Equal to ``json.dumps(to_jsonable(value))`` for every value whose dictionary keys
    are strings (those of every rtla report)."""
    try:
        return json.dumps(value, allow_nan=False, default=_plain)
    except ValueError:  # a non-finite float: to_jsonable turns it into null
        return json.dumps(to_jsonable(value))


def _plain(value: Any) -> Any:
    """What the JSON encoder cannot encode itself, as :func:`to_jsonable` has it."""
    converted = to_jsonable(value)
    if converted is value:  # not something to_jsonable converts: json's own refusal
        raise TypeError(f"Object of type {type(value).__name__} is not JSON serializable")
    return converted


def print_json(payload: dict[str, Any]) -> None:
    """Print one JSON object on stdout."""
    sys.stdout.write(json.dumps(to_jsonable(payload), allow_nan=False) + "\n")
    sys.stdout.flush()


def info(message: str, quiet: bool = False) -> None:
    """A human-readable line on stderr."""
    if not quiet:
        stderr_console.print(message, highlight=False, soft_wrap=True)


@contextmanager
def progress_bar(description: str, total: int, enabled: bool = True) -> Iterator[Any]:
    """A rich progress bar on stderr; yields ``advance(n=1)`` (a no-op when disabled)."""
    if not enabled or total <= 0:
        yield lambda n=1: None
        return
    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=stderr_console, transient=False) as bar:
        task_id = bar.add_task(description, total=total)

        def advance(n: int = 1) -> None:
            bar.advance(task_id, n)

        yield advance


def parse_floats(values: str | list[str] | None, name: str) -> np.ndarray | None:
    """Parse command-line numbers, rejecting text, NaN and inf with a clear message.

    ``values`` is a list of tokens or one string of numbers separated by commas or
    spaces (``--goal 0.4 0.5`` reaches the command as ``"0.4,0.5"``).
    """
    if values is None:
        return None
    if isinstance(values, str):
        values = values.replace(",", " ").split()
    try:
        array = np.array([float(v) for v in values])
    except ValueError:
        raise ConfigurationError(f"{name} must be numbers, got {' '.join(values)}") from None
    if not np.all(np.isfinite(array)):
        raise ConfigurationError(f"{name} must be finite numbers, got {' '.join(values)}")
    return array


def read_goals_csv(path: Path, dim: int, n_joints: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Read a whole goals file: header ``x,y`` (or ``x,y,z``), optional ``q1..qN``
    (see :class:`rtla.cli.goals_file.GoalsFile`, which streams it in chunks).

    Returns
    -------
    goals : numpy.ndarray
        ``(G, dim)``.
    starts : numpy.ndarray or None
        ``(G, N)`` in rad when the file has all start columns, else None.
    """
    from rtla.cli.goals_file import GoalsFile

    return GoalsFile(path, dim, n_joints).read_all()


def write_csv(path: Path, header: list[str], rows: np.ndarray) -> None:
    """Write a numeric table with a header row."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(np.asarray(rows).tolist())

"""Command-line options whose help comes from the settings dataclasses.

Each default lives once, in a settings dataclass (``ReachSettings``, ``PIBBSettings``,
...), and so does its description, in the class's numpy docstring. An option of the
CLI reads both: its default is the dataclass field (``= ReachSettings.n_basis``) and
its help is the docstring entry, through :func:`settings_option`::

    n_basis: Annotated[int, settings_option(ReachSettings, "n_basis", "--basis")] = (
        ReachSettings.n_basis
    )
"""

from __future__ import annotations

import dataclasses
import re
from functools import cache
from typing import Annotated, Any

import typer

from rtla.pibb import PIBBSettings
from rtla.pibb_settings import PRESETS
from rtla.reach_settings import ReachSettings

_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")


def _plain(text: str) -> str:
    """Docstring markup to plain text: ``x`` -> x, :class:`~a.B` -> B."""
    text = _ROLE.sub(lambda match: match.group(1).rsplit(".", 1)[-1], text)
    return " ".join(text.replace("``", "").split())


@cache
def parameter_descriptions(cls: type) -> dict[str, str]:
    """``{field: description}`` from the ``Parameters`` section of ``cls.__doc__``.

    An entry may name several fields (``min_eigenvalue, max_eigenvalue``); each
    gets the whole description.
    """
    lines = (cls.__doc__ or "").expandtabs().splitlines()
    descriptions: dict[str, str] = {}
    inside = False
    names: list[str] = []
    body: list[str] = []

    def flush() -> None:
        for name in names:
            descriptions[name] = _plain(" ".join(body))

    for index, line in enumerate(lines):
        stripped = line.strip()
        underline = index + 1 < len(lines) and set(lines[index + 1].strip()) == {"-"}
        if underline:  # a section heading
            if inside:
                break
            inside = stripped == "Parameters"
            continue
        if not inside or set(stripped) == {"-"}:
            continue
        indent = len(line) - len(line.lstrip())
        if stripped and indent <= 4:  # an entry: "name" or "a, b" (class docstrings indent 4)
            flush()
            names = [part.strip() for part in stripped.split(":")[0].split(",")]
            body = []
        elif stripped:
            body.append(stripped)
    flush()
    return descriptions


def parameter_help(cls: type, name: str) -> str:
    """The docstring description of field ``name`` of the settings class ``cls``."""
    known = {field.name for field in dataclasses.fields(cls)}
    if name not in known:
        raise KeyError(f"{cls.__name__} has no field {name!r}")
    description = parameter_descriptions(cls).get(name)
    if not description:
        raise KeyError(f"{cls.__name__}'s docstring does not describe {name!r}")
    return description


def settings_option(cls: type, name: str, *declarations: str, **options: Any) -> Any:
    """A ``typer.Option`` for field ``name`` of ``cls``, its help from the docstring.

    ``declarations`` are the flag names (default ``--field-name``); ``options`` go to
    :func:`typer.Option` (``help`` is appended to the docstring's text).
    """
    extra = options.pop("help", "")
    text = parameter_help(cls, name) + (f" {extra}" if extra else "")
    return typer.Option(*declarations, help=text, **options)


#: Options shared by the commands that solve reaches (defaults: ``= ReachSettings.<field>``
#: and ``= PIBBSettings.<field>`` in each signature).
BasisOption = Annotated[int, settings_option(ReachSettings, "n_basis", "--basis")]
DurationOption = Annotated[float, settings_option(ReachSettings, "duration")]
DtOption = Annotated[float, settings_option(ReachSettings, "dt")]
RadiusOption = Annotated[float | None, settings_option(ReachSettings, "radius")]
UpdatesOption = Annotated[int, settings_option(PIBBSettings, "updates")]
RolloutsOption = Annotated[int, settings_option(PIBBSettings, "rollouts")]
ElitenessOption = Annotated[float, settings_option(PIBBSettings, "eliteness")]
InitialCovarianceOption = Annotated[float, settings_option(PIBBSettings, "initial_covariance")]
PresetOption = Annotated[
    str,
    typer.Option(
        "--preset",
        help="PI^BB settings preset: "
        + " or ".join(PRESETS)
        + " (fast: K = 10 roll-outs per update for 200 updates, initial covariance 20 I "
        "with ceiling 40, no restarts: fewer roll-outs to R_c for a single reach); the "
        "PI^BB flags given on the command line override it.",
    ),
]


def given_on_command_line(ctx: typer.Context, *names: str) -> dict[str, Any]:
    """``{name: value}`` of the parameters ``names`` of ``ctx`` that the command line
    set (not left at their defaults), e.g. to override a preset with them."""
    # by name: typer may bring its own copy of click's ParameterSource enum
    defaults = {"DEFAULT", "DEFAULT_MAP"}
    return {
        name: ctx.params[name]
        for name in names
        if getattr(ctx.get_parameter_source(name), "name", "DEFAULT") not in defaults
    }


__all__ = [
    "BasisOption",
    "DtOption",
    "DurationOption",
    "ElitenessOption",
    "InitialCovarianceOption",
    "PresetOption",
    "RadiusOption",
    "RolloutsOption",
    "UpdatesOption",
    "given_on_command_line",
    "parameter_descriptions",
    "parameter_help",
    "settings_option",
]

"""The Typer application object every ``rtla`` sub-command registers on."""

from __future__ import annotations

from typing import Annotated, Any

import typer
from typer.core import TyperOption

_display_type_rich = TyperOption.display_type_rich


def _flag_type(self: TyperOption, ctx: Any) -> str | None:
    """A flag takes no value, so ``--help`` shows no ``<bool>`` for it."""
    return None if self.is_flag else _display_type_rich(self, ctx)


TyperOption.display_type_rich = _flag_type  # type: ignore[method-assign]

app = typer.Typer(
    name="rtla",
    help="Reach Task Learning Algorithm: learn to reach without inverse kinematics.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _print_version(value: bool) -> None:
    if value:
        from rtla import __version__

        typer.echo(f"rtla {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            help="Print the version and exit.",
            callback=_print_version,
            is_eager=True,
        ),
    ] = False,
) -> None:
    """Reach Task Learning Algorithm: learn to reach without inverse kinematics."""

"""The Typer application object every ``rtla`` sub-command registers on."""

from __future__ import annotations

import typer

app = typer.Typer(
    name="rtla",
    help="Reach Task Learning Algorithm: learn to reach without inverse kinematics.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


@app.callback()
def _root() -> None:
    """Reach Task Learning Algorithm: learn to reach without inverse kinematics."""

"""``rtla view``: the 3-D web viewer (viser; the ``view`` extra)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from rtla.cli.app import app
from rtla.cli.common import JsonFlag, info, print_json
from rtla.cli.settings_options import UpdatesOption, settings_option
from rtla.errors import ConfigurationError
from rtla.pibb import PIBBSettings
from rtla.view.settings import ViewSettings


def _model_in(directory: Path) -> bool:
    from rtla.rtm.io import MODEL_JSON

    return (directory / MODEL_JSON).is_file()


@app.command()
def view(
    arm: Annotated[
        str | None,
        typer.Option(
            help="Arm spec (as for rtla reach); default: the arm of --model or --babble.",
            show_default=False,
        ),
    ] = None,
    model: Annotated[
        Path | None,
        typer.Option(
            "--model",
            help="Model directory (rtla babble --out): moving the goal predicts the reach.",
            show_default=False,
        ),
    ] = None,
    babble: Annotated[
        Path | None,
        typer.Option(
            "--babble",
            help="A babbling run's directory: its solved goals and its model's error map.",
            show_default=False,
        ),
    ] = None,
    host: Annotated[str, settings_option(ViewSettings, "host")] = ViewSettings.host,
    port: Annotated[int, settings_option(ViewSettings, "port")] = ViewSettings.port,
    updates: UpdatesOption = PIBBSettings.updates,
    seed: Annotated[int, typer.Option(help="Seed of PI^BB and the refinement.", min=0)] = 0,
    speed: Annotated[float, settings_option(ViewSettings, "speed")] = ViewSettings.speed,
    export_dir: Annotated[
        str, settings_option(ViewSettings, "export_dir", "--export-dir")
    ] = ViewSettings.export_dir,
    no_meshes: Annotated[
        bool, typer.Option("--no-meshes", help="Draw a URDF robot as capsules.")
    ] = False,
    stop_after: Annotated[
        float,
        typer.Option(
            "--stop-after", help="Stop the server after this many seconds (0: at Ctrl-C)."
        ),
    ] = 0.0,
    as_json: JsonFlag = False,
) -> None:
    """Serve a 3-D view of ARM in the browser: drag the goal and watch the reach."""
    if not 0 <= port <= 65535:
        raise ConfigurationError(f"--port must be 0..65535, got {port}")
    if not speed > 0:
        raise ConfigurationError(f"--speed must be > 0, got {speed}")
    if stop_after < 0:
        raise ConfigurationError(f"--stop-after must be >= 0 s, got {stop_after}")
    for flag, directory in (("--model", model), ("--babble", babble)):
        if directory is not None and not directory.is_dir():
            raise ConfigurationError(f"{flag} {directory}: no such directory")
    if model is None and babble is not None and _model_in(babble):
        model = babble
    from rtla.view.app import ReachViewer, import_viser

    import_viser()  # a missing extra is one line, before any work
    from rtla.arms import arm_from_spec
    from rtla.cli.model_options import load_model_dir
    from rtla.view.session import ReachSession

    trained = load_model_dir(model, arm) if model is not None else None
    if trained is None and arm is None:
        raise ConfigurationError("give --arm SPEC (or --model DIR / --babble DIR)")
    arm_model = trained.arm if trained is not None else arm_from_spec(str(arm))
    settings = ViewSettings(
        host=host,
        port=port,
        speed=speed,
        export_dir=export_dir,
        meshes=not no_meshes,
    )
    session = ReachSession(arm_model, trained, pibb=PIBBSettings(updates=updates), seed=seed)
    viewer = ReachViewer(session, settings)
    if babble is not None:
        from rtla.view.babble import BabbleLayer

        BabbleLayer(viewer, babble, n_map=settings.error_map_goals, seed=seed)
    payload = {
        "url": viewer.url,
        "port": viewer.port,
        "arm": arm_model.spec,
        "model": str(model) if model is not None else None,
        "babble": str(babble) if babble is not None else None,
        "body": viewer.body.kind,
    }
    if as_json:
        print_json(payload)
    else:
        typer.echo(viewer.url)
    info(f"rtla view: {arm_model.spec} ({viewer.body.kind}) at {viewer.url}; Ctrl-C stops")
    try:
        started = time.monotonic()
        while stop_after == 0 or time.monotonic() - started < stop_after:
            time.sleep(0.2)
    finally:
        viewer.close()
